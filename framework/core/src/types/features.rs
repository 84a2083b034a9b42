//! Dense feature maps produced by a backbone.

use super::ShapeError;

/// A grid of feature vectors, `grid_h × grid_w × dim`, row-major, each cell covering
/// `patch_size × patch_size` pixels of the (resized) network input.
///
/// `image_width × image_height` is the size of the camera image the map describes; matching code
/// maps image pixels to continuous grid coordinates with [`FeatureMap::grid_coords`].
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureMap {
    grid_h: usize,
    grid_w: usize,
    dim: usize,
    patch_size: u32,
    image_width: u32,
    image_height: u32,
    data: Vec<f32>,
}

impl FeatureMap {
    /// Wraps a row-major `grid_h × grid_w × dim` buffer describing an image of the given size.
    pub fn new(
        grid_h: usize,
        grid_w: usize,
        dim: usize,
        patch_size: u32,
        image_size: (u32, u32),
        data: Vec<f32>,
    ) -> Result<Self, ShapeError> {
        let expected = grid_h * grid_w * dim;
        if grid_h == 0 || grid_w == 0 || dim == 0 || data.len() != expected {
            return Err(ShapeError::new(
                "FeatureMap",
                format!("{grid_h}×{grid_w}×{dim} = {expected} values with every size > 0"),
                format!("{} values", data.len()),
            ));
        }
        if image_size.0 == 0 || image_size.1 == 0 {
            return Err(ShapeError::new(
                "FeatureMap image size",
                "width, height > 0",
                format!("{}×{}", image_size.0, image_size.1),
            ));
        }
        Ok(Self {
            grid_h,
            grid_w,
            dim,
            patch_size,
            image_width: image_size.0,
            image_height: image_size.1,
            data,
        })
    }

    /// Rows of the patch grid.
    pub fn grid_h(&self) -> usize {
        self.grid_h
    }
    /// Columns of the patch grid.
    pub fn grid_w(&self) -> usize {
        self.grid_w
    }
    /// Feature dimension D.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// Patch size of the backbone in input pixels (14 for DINOv2).
    pub fn patch_size(&self) -> u32 {
        self.patch_size
    }
    /// Size `(width, height)` of the camera image this map describes.
    pub fn image_size(&self) -> (u32, u32) {
        (self.image_width, self.image_height)
    }
    /// The flat row-major buffer.
    pub fn as_slice(&self) -> &[f32] {
        &self.data
    }
    /// The feature vector of grid cell `(row, col)`.
    pub fn cell(&self, row: usize, col: usize) -> &[f32] {
        let i = (row * self.grid_w + col) * self.dim;
        &self.data[i..i + self.dim]
    }

    /// Continuous grid coordinates `(row, col)` of image pixel `(u, v)`, as an `align_corners =
    /// false` bilinear upsampling of the grid to the image size would place them.
    pub fn grid_coords(&self, u: f64, v: f64) -> (f64, f64) {
        let sy = self.grid_h as f64 / self.image_height as f64;
        let sx = self.grid_w as f64 / self.image_width as f64;
        ((v + 0.5) * sy - 0.5, (u + 0.5) * sx - 0.5)
    }

    /// The feature at image pixel `(u, v)` by bilinear interpolation of the grid (edge cells are
    /// clamped), written into `out` (length [`FeatureMap::dim`]).
    pub fn sample_bilinear(&self, u: f64, v: f64, out: &mut [f32]) {
        let (gy, gx) = self.grid_coords(u, v);
        let clamp = |x: f64, n: usize| x.clamp(0.0, (n - 1) as f64);
        let (gy, gx) = (clamp(gy, self.grid_h), clamp(gx, self.grid_w));
        let (y0, x0) = (gy.floor() as usize, gx.floor() as usize);
        let (y1, x1) = ((y0 + 1).min(self.grid_h - 1), (x0 + 1).min(self.grid_w - 1));
        let (fy, fx) = ((gy - y0 as f64) as f32, (gx - x0 as f64) as f32);
        let weights = [
            ((1.0 - fy) * (1.0 - fx), self.cell(y0, x0)),
            ((1.0 - fy) * fx, self.cell(y0, x1)),
            (fy * (1.0 - fx), self.cell(y1, x0)),
            (fy * fx, self.cell(y1, x1)),
        ];
        out.fill(0.0);
        for (w, cell) in weights {
            for (o, c) in out.iter_mut().zip(cell) {
                *o += w * c;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_sample_matches_hand_computation() {
        // 2×2 grid, D = 1, over a 4×4 image: grid cell centres sit at pixel 0.5 and 2.5.
        let f = FeatureMap::new(2, 2, 1, 2, (4, 4), vec![0.0, 1.0, 2.0, 3.0]).unwrap();
        let mut out = [0.0f32];
        f.sample_bilinear(0.5, 0.5, &mut out);
        assert!((out[0] - 0.0).abs() < 1e-6);
        f.sample_bilinear(1.5, 1.5, &mut out); // halfway between all four cells
        assert!((out[0] - 1.5).abs() < 1e-6);
        f.sample_bilinear(2.5, 0.5, &mut out);
        assert!((out[0] - 1.0).abs() < 1e-6);
        f.sample_bilinear(3.0, 3.0, &mut out); // clamped at the far corner
        assert!((out[0] - 3.0).abs() < 1e-6);
    }

    #[test]
    fn wrong_length_is_an_error() {
        assert!(FeatureMap::new(2, 2, 3, 14, (28, 28), vec![0.0; 11]).is_err());
    }
}
