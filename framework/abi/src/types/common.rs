//! The types every plugin kind shares: status and parameter-kind codes, strings, the
//! plugin-owned `f32` and pixel buffers, the error of a call, and parameters with their docs.

#[cfg(doc)]
use super::PluginDeclaration;

abi_code! {
    /// Result code of every vtable call. Anything but [`AbiStatus::OK`] comes with an
    /// [`AbiError`] filled in by the plugin.
    pub struct AbiStatus {
        /// Success; the output arguments are filled in.
        const OK = 0;
        /// The plugin returned an error.
        const FAILED = 1;
        /// A parameter was invalid; [`AbiError::key`] names it.
        const INVALID_PARAM = 2;
        /// The input the host passed was malformed (wrong buffer length, null pointer...).
        const INVALID_INPUT = 3;
        /// The plugin panicked; the panic was caught at the boundary.
        const PANICKED = 4;
    }
}

abi_code! {
    /// Type tag of an [`AbiParam`].
    pub struct AbiParamKind {
        /// [`AbiParam::boolean`] holds the value (0 or 1).
        const BOOL = 0;
        /// [`AbiParam::integer`] holds the value.
        const INTEGER = 1;
        /// [`AbiParam::float`] holds the value.
        const FLOAT = 2;
        /// [`AbiParam::text`] holds the string.
        const STRING = 3;
        /// An array, table or date: [`AbiParam::text`] holds its TOML text (e.g. `[1, 2]`).
        const OTHER = 4;
    }
}

abi_struct! {
    /// A string lent by its owner: `len` bytes of UTF-8 at `ptr` (`ptr` may be null when `len`
    /// is 0). Strings of the declaration and vtables are `'static` in the plugin; strings the
    /// host passes in a call are valid for that call only.
    #[derive(Clone, Copy, Debug)]
    pub struct AbiStr {
        /// First byte.
        pub ptr: *const u8,
        /// Length in bytes.
        pub len: usize,
    }
}

abi_struct! {
    /// A string allocated by the plugin (error messages, backbone names); the host copies it and
    /// hands it back to [`PluginDeclaration::free_string`]. Null when empty.
    #[derive(Debug)]
    pub struct AbiString {
        /// First byte (from a `Box<[u8]>` of the plugin).
        pub ptr: *mut u8,
        /// Length in bytes.
        pub len: usize,
    }
}

abi_struct! {
    /// A buffer of `f32` allocated by the plugin, freed by [`PluginDeclaration::free_f32`].
    #[derive(Debug)]
    pub struct AbiF32Buf {
        /// First element (from a `Box<[f32]>` of the plugin); null when empty.
        pub ptr: *mut f32,
        /// Number of elements.
        pub len: usize,
    }
}

abi_struct! {
    /// A pixel position: column `u`, row `v`, from the top-left corner.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
    pub struct AbiPixel {
        /// Column, `0..width`.
        pub u: u32,
        /// Row, `0..height`.
        pub v: u32,
    }
}

abi_struct! {
    /// A buffer of pixels allocated by the plugin, freed by [`PluginDeclaration::free_pixels`].
    #[derive(Debug)]
    pub struct AbiPixelBuf {
        /// First element (from a `Box<[AbiPixel]>` of the plugin); null when empty.
        pub ptr: *mut AbiPixel,
        /// Number of elements.
        pub len: usize,
    }
}

abi_struct! {
    /// The error a plugin reports with a status other than [`AbiStatus::OK`]. The host passes
    /// it zeroed ([`AbiError::EMPTY`]); the plugin fills in strings it allocated.
    #[derive(Debug)]
    pub struct AbiError {
        /// What went wrong (for panics, the panic message).
        pub message: AbiString,
        /// For [`AbiStatus::INVALID_PARAM`], the parameter's key; empty otherwise.
        pub key: AbiString,
    }
}

abi_struct! {
    /// One parameter of a plugin's `params` table (top-level keys only; nested tables and
    /// arrays arrive as [`AbiParamKind::OTHER`] with their TOML text). Lent by the host.
    #[derive(Clone, Copy, Debug)]
    pub struct AbiParam {
        /// The key.
        pub key: AbiStr,
        /// Which of the value fields is meaningful.
        pub kind: AbiParamKind,
        /// Value of a [`AbiParamKind::BOOL`]: 0 or 1.
        pub boolean: u8,
        /// Value of an [`AbiParamKind::INTEGER`].
        pub integer: i64,
        /// Value of a [`AbiParamKind::FLOAT`].
        pub float: f64,
        /// Value of a [`AbiParamKind::STRING`], or TOML text of an [`AbiParamKind::OTHER`].
        pub text: AbiStr,
    }
}

abi_struct! {
    /// A plugin's parameters, lent by the host for the `create` call: the flat entries, and the
    /// whole table as TOML text for plugins that parse it themselves.
    #[derive(Clone, Copy, Debug)]
    pub struct AbiParams {
        /// First entry.
        pub entries: *const AbiParam,
        /// Number of entries.
        pub len: usize,
        /// The `params` table serialised as a TOML document.
        pub toml: AbiStr,
    }
}

abi_struct! {
    /// Documents one parameter (static data of the plugin).
    #[derive(Clone, Copy, Debug)]
    pub struct AbiParamDoc {
        /// Key inside the plugin's `params` table.
        pub name: AbiStr,
        /// TOML type and unit, e.g. `integer ≥ 1`.
        pub ty: AbiStr,
        /// Default as TOML text, or `required`.
        pub default: AbiStr,
        /// One line on what it does.
        pub doc: AbiStr,
    }
}

impl AbiStr {
    /// The empty string.
    pub const EMPTY: Self = Self {
        ptr: core::ptr::null(),
        len: 0,
    };

    /// Lends `s`; the caller keeps `s` alive while the `AbiStr` is used (`'static` for
    /// declaration data).
    pub const fn new(s: &str) -> Self {
        Self {
            ptr: s.as_ptr(),
            len: s.len(),
        }
    }

    /// The bytes.
    ///
    /// # Safety
    /// `ptr` must point at `len` readable bytes (or `len` be 0) that stay valid and unchanged
    /// for `'a`.
    pub unsafe fn as_bytes<'a>(&self) -> &'a [u8] {
        if self.len == 0 || self.ptr.is_null() {
            return &[];
        }
        // SAFETY: non-null and `len` readable bytes by this function's contract.
        unsafe { core::slice::from_raw_parts(self.ptr, self.len) }
    }

    /// The text, with invalid UTF-8 replaced.
    ///
    /// # Safety
    /// As for [`AbiStr::as_bytes`].
    pub unsafe fn to_string_lossy(&self) -> String {
        // SAFETY: forwarded contract.
        String::from_utf8_lossy(unsafe { self.as_bytes() }).into_owned()
    }
}

impl AbiString {
    /// The empty string (null pointer); freeing it is a no-op.
    pub const EMPTY: Self = Self {
        ptr: core::ptr::null_mut(),
        len: 0,
    };
}

impl AbiF32Buf {
    /// The empty buffer (null pointer); freeing it is a no-op.
    pub const EMPTY: Self = Self {
        ptr: core::ptr::null_mut(),
        len: 0,
    };
}

impl AbiPixelBuf {
    /// The empty buffer (null pointer); freeing it is a no-op.
    pub const EMPTY: Self = Self {
        ptr: core::ptr::null_mut(),
        len: 0,
    };
}

impl AbiError {
    /// No error: both strings empty. Hosts pass this in.
    pub const EMPTY: Self = Self {
        message: AbiString::EMPTY,
        key: AbiString::EMPTY,
    };
}

impl AbiPixel {
    /// The pixel at column `u`, row `v`.
    pub const fn new(u: u32, v: u32) -> Self {
        Self { u, v }
    }
}

impl AbiParamDoc {
    /// Documents parameter `name` of type `ty` with a `default` and a one-line `doc`.
    pub const fn new(
        name: &'static str,
        ty: &'static str,
        default: &'static str,
        doc: &'static str,
    ) -> Self {
        Self {
            name: AbiStr::new(name),
            ty: AbiStr::new(ty),
            default: AbiStr::new(default),
            doc: AbiStr::new(doc),
        }
    }
}
