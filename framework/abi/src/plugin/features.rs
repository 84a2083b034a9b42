//! Feature maps: the view the host lends a proposer ([`FeaturesRef`]) and the owned map an
//! extractor returns ([`FeatureBuf`]), both checked against their shape.

use super::error::{Error, lent_ref, lent_slice};
use crate::types::{AbiFeatureShape, AbiFeatureView};

fn check_shape(shape: &AbiFeatureShape, len: usize) -> Result<(), Error> {
    let s = shape;
    if s.grid_h == 0
        || s.grid_w == 0
        || s.dim == 0
        || s.image_width == 0
        || s.image_height == 0
        || s.values() != Some(len)
    {
        return Err(Error::invalid_input(format!(
            "feature map: expected {}×{}×{} values with every size > 0 over a non-empty image \
             ({}×{}), got {len}",
            s.grid_h, s.grid_w, s.dim, s.image_width, s.image_height
        )));
    }
    Ok(())
}

/// A feature map lent by the host (a proposer's input).
#[derive(Debug, Clone, Copy)]
pub struct FeaturesRef<'a> {
    shape: AbiFeatureShape,
    data: &'a [f32],
}

impl<'a> FeaturesRef<'a> {
    /// Wraps a row-major `grid_h × grid_w × dim` buffer of the given shape.
    pub fn new(shape: AbiFeatureShape, data: &'a [f32]) -> Result<Self, Error> {
        check_shape(&shape, data.len())?;
        Ok(Self { shape, data })
    }

    /// # Safety
    /// `view`, if non-null and aligned, must point at an [`AbiFeatureView`] whose buffer is
    /// valid for `'a`.
    pub(crate) unsafe fn from_abi(view: *const AbiFeatureView) -> Result<Self, Error> {
        // SAFETY: forwarded contract.
        let f = unsafe { lent_ref(view, "features") }?;
        // SAFETY: the host lends `len` values at `data` for the call.
        let data = unsafe { lent_slice(f.data, f.len, "features.data") }?;
        Self::new(f.shape, data)
    }

    /// The shape.
    pub fn shape(&self) -> AbiFeatureShape {
        self.shape
    }
    /// Feature dimension D.
    pub fn dim(&self) -> usize {
        self.shape.dim
    }
    /// The flat row-major values.
    pub fn data(&self) -> &'a [f32] {
        self.data
    }
    /// The feature vector of grid cell `(row, col)` (panics outside the grid).
    pub fn cell(&self, row: usize, col: usize) -> &'a [f32] {
        assert!(
            row < self.shape.grid_h && col < self.shape.grid_w,
            "cell outside the grid"
        );
        let i = (row * self.shape.grid_w + col) * self.shape.dim;
        &self.data[i..i + self.shape.dim]
    }
    /// The feature vector of the grid cell that covers image pixel `(u, v)` (nearest cell,
    /// clamped at the edges).
    pub fn cell_at_pixel(&self, u: u32, v: u32) -> &'a [f32] {
        let s = &self.shape;
        let row = ((v as f64 + 0.5) * s.grid_h as f64 / s.image_height as f64) as usize;
        let col = ((u as f64 + 0.5) * s.grid_w as f64 / s.image_width as f64) as usize;
        self.cell(row.min(s.grid_h - 1), col.min(s.grid_w - 1))
    }
}

/// A feature map a feature extractor returns.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureBuf {
    shape: AbiFeatureShape,
    data: Vec<f32>,
}

impl FeatureBuf {
    /// A row-major `grid_h × grid_w × dim` buffer of patches of `patch_size` pixels describing
    /// an image of `image_size = (width, height)`.
    pub fn new(
        grid_h: usize,
        grid_w: usize,
        dim: usize,
        patch_size: u32,
        image_size: (u32, u32),
        data: Vec<f32>,
    ) -> Result<Self, Error> {
        let shape = AbiFeatureShape {
            grid_h,
            grid_w,
            dim,
            patch_size,
            image_width: image_size.0,
            image_height: image_size.1,
        };
        check_shape(&shape, data.len()).map_err(|e| Error::new(e.message))?;
        Ok(Self { shape, data })
    }
    /// The shape.
    pub fn shape(&self) -> AbiFeatureShape {
        self.shape
    }
    /// The flat row-major values.
    pub fn data(&self) -> &[f32] {
        &self.data
    }
    /// A view of the map, e.g. to feed it to a proposer in a test.
    pub fn as_ref(&self) -> FeaturesRef<'_> {
        FeaturesRef {
            shape: self.shape,
            data: &self.data,
        }
    }
    pub(crate) fn into_parts(self) -> (AbiFeatureShape, Vec<f32>) {
        (self.shape, self.data)
    }
}
