//! The layout hash: a fingerprint of every `#[repr(C)]` type of the ABI, computed at compile time
//! on both sides of the boundary and compared when a library is loaded.
//!
//! Each type declared with `abi_struct!` hashes its name, size and alignment and, for every field,
//! the field's name, the text of its type (whitespace removed, so compiler versions that print
//! types differently agree) and its offset. Reordering, renaming, retyping or resizing any field,
//! or changing any function-pointer signature in a vtable, changes the hash.

/// FNV-1a offset basis.
pub(crate) const SEED: u64 = 0xcbf2_9ce4_8422_2325;
const PRIME: u64 = 0x0000_0100_0000_01b3;

/// Mixes raw bytes into `h`.
pub(crate) const fn bytes(mut h: u64, data: &[u8]) -> u64 {
    let mut i = 0;
    while i < data.len() {
        h ^= data[i] as u64;
        h = h.wrapping_mul(PRIME);
        i += 1;
    }
    h
}

/// Mixes source text into `h`, skipping whitespace, then a separator byte.
pub(crate) const fn text(mut h: u64, s: &str) -> u64 {
    let data = s.as_bytes();
    let mut i = 0;
    while i < data.len() {
        if !data[i].is_ascii_whitespace() {
            h ^= data[i] as u64;
            h = h.wrapping_mul(PRIME);
        }
        i += 1;
    }
    bytes(h, &[0xff])
}

/// Mixes a number into `h`.
pub(crate) const fn num(h: u64, x: usize) -> u64 {
    bytes(h, &(x as u64).to_le_bytes())
}

/// Combines per-type hashes, in order.
pub(crate) const fn combine(parts: &[u64]) -> u64 {
    let mut h = SEED;
    let mut i = 0;
    while i < parts.len() {
        h = bytes(h, &parts[i].to_le_bytes());
        i += 1;
    }
    h
}

/// Declares a `#[repr(C)]` struct of the ABI and gives it a `LAYOUT` constant (see the module doc).
macro_rules! abi_struct {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        impl $name {
            /// Fingerprint of this type's layout and field types.
            pub(crate) const LAYOUT: u64 = {
                let mut h = $crate::layout::text($crate::layout::SEED, stringify!($name));
                h = $crate::layout::num(h, ::core::mem::size_of::<$name>());
                h = $crate::layout::num(h, ::core::mem::align_of::<$name>());
                $(
                    h = $crate::layout::text(h, stringify!($field));
                    h = $crate::layout::text(h, stringify!($ty));
                    h = $crate::layout::num(h, ::core::mem::offset_of!($name, $field));
                )*
                h
            };
        }
    };
}

/// Declares a `#[repr(transparent)]` `u32` code type of the ABI with named constants.
macro_rules! abi_code {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$cmeta:meta])* const $konst:ident = $value:expr; )*
        }
    ) => {
        $(#[$meta])*
        #[repr(transparent)]
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub struct $name(pub u32);

        impl $name {
            $( $(#[$cmeta])* pub const $konst: Self = Self($value); )*

            /// Fingerprint of this type: its name, size and every named code.
            pub(crate) const LAYOUT: u64 = {
                let mut h = $crate::layout::text($crate::layout::SEED, stringify!($name));
                h = $crate::layout::num(h, ::core::mem::size_of::<$name>());
                $(
                    h = $crate::layout::text(h, stringify!($konst));
                    h = $crate::layout::num(h, $value as usize);
                )*
                h
            };
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_hash_ignores_whitespace_only() {
        assert_eq!(text(SEED, "*mut u8"), text(SEED, "* mut  u8"));
        assert_ne!(text(SEED, "*mut u8"), text(SEED, "*mut u16"));
        // The separator keeps field boundaries apart.
        assert_ne!(text(text(SEED, "ab"), "c"), text(text(SEED, "a"), "bc"));
    }

    #[test]
    fn combine_is_order_sensitive() {
        assert_ne!(combine(&[1, 2]), combine(&[2, 1]));
    }
}
