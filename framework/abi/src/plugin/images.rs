//! Views of the images and masks the host lends ([`ImageRef`], [`MaskRef`]) and the pixel
//! positions a proposer returns ([`Pixel`]).

use super::error::{Error, lent_ref, lent_slice};
use crate::types::{AbiImage, AbiMask, AbiPixel};

/// A pixel position (column `u`, row `v`), as proposers return them.
pub type Pixel = AbiPixel;

/// An RGB image lent by the host: `height × width × 3` bytes, row-major.
#[derive(Debug, Clone, Copy)]
pub struct ImageRef<'a> {
    width: u32,
    height: u32,
    data: &'a [u8],
}

impl<'a> ImageRef<'a> {
    /// Wraps `data`, which must hold `width × height × 3` bytes with both sizes > 0.
    pub fn new(width: u32, height: u32, data: &'a [u8]) -> Result<Self, Error> {
        let expected = (width as usize)
            .checked_mul(height as usize)
            .and_then(|n| n.checked_mul(3));
        if width == 0 || height == 0 || expected != Some(data.len()) {
            return Err(Error::invalid_input(format!(
                "image: expected {height}×{width}×3 bytes with width, height > 0, got {}",
                data.len()
            )));
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// # Safety
    /// `image`, if non-null and aligned, must point at an [`AbiImage`] whose buffer is valid
    /// for `'a`.
    pub(crate) unsafe fn from_abi(image: *const AbiImage) -> Result<Self, Error> {
        // SAFETY: forwarded contract.
        let i = unsafe { lent_ref(image, "image") }?;
        // SAFETY: the host lends `len` bytes at `data` for the call.
        let data = unsafe { lent_slice(i.data, i.len, "image.data") }?;
        Self::new(i.width, i.height, data)
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// The flat row-major bytes.
    pub fn data(&self) -> &'a [u8] {
        self.data
    }
    /// The `[r, g, b]` bytes at column `u`, row `v` (panics outside the image).
    pub fn rgb(&self, u: u32, v: u32) -> [u8; 3] {
        assert!(
            u < self.width && v < self.height,
            "pixel ({u}, {v}) outside the image"
        );
        let i = (v as usize * self.width as usize + u as usize) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }
}

/// A binary mask lent by the host: `height × width` flags, row-major.
#[derive(Debug, Clone, Copy)]
pub struct MaskRef<'a> {
    width: u32,
    height: u32,
    data: &'a [u8],
}

impl<'a> MaskRef<'a> {
    /// Wraps `data` (`width × height` bytes, non-zero = selected, both sizes > 0).
    pub fn new(width: u32, height: u32, data: &'a [u8]) -> Result<Self, Error> {
        let expected = (width as usize).checked_mul(height as usize);
        if width == 0 || height == 0 || expected != Some(data.len()) {
            return Err(Error::invalid_input(format!(
                "mask: expected {height}×{width} bytes with width, height > 0, got {}",
                data.len()
            )));
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// # Safety
    /// `mask`, if non-null and aligned, must point at an [`AbiMask`] whose buffer is valid for
    /// `'a`.
    pub(crate) unsafe fn from_abi(mask: *const AbiMask) -> Result<Self, Error> {
        // SAFETY: forwarded contract.
        let m = unsafe { lent_ref(mask, "mask") }?;
        // SAFETY: the host lends `len` bytes at `data` for the call.
        let data = unsafe { lent_slice(m.data, m.len, "mask.data") }?;
        Self::new(m.width, m.height, data)
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// Whether pixel `(u, v)` is inside the mask's image and selected.
    pub fn get(&self, u: u32, v: u32) -> bool {
        u < self.width
            && v < self.height
            && self.data[v as usize * self.width as usize + u as usize] != 0
    }
    /// Number of selected pixels.
    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&b| b != 0).count()
    }
    /// The selected pixels in row-major order.
    pub fn pixels(&self) -> impl Iterator<Item = Pixel> + 'a {
        let w = self.width as usize;
        self.data
            .iter()
            .enumerate()
            .filter(|(_, b)| **b != 0)
            .map(move |(i, _)| Pixel::new((i % w) as u32, (i / w) as u32))
    }
}
