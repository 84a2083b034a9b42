//! Cosine-similarity argmax matching without materialising the upsampled feature map.
//!
//! Notation: `f_c` the feature of grid cell `c`, `r̂_i = r_i / ‖r_i‖` the unit reference features,
//! and for image pixel `(u, v)` the upsampled feature `F(u, v) = Σ_k w_k f_{c_k}` over its four
//! neighbouring cells. Then
//!
//! - `⟨F, r̂_i⟩ = Σ_k w_k ⟨f_{c_k}, r̂_i⟩`: the bilinear interpolation of the `G × N` per-cell dot
//!   products (linearity), and
//! - `‖F‖² = Σ_k Σ_l w_k w_l ⟨f_{c_k}, f_{c_l}⟩`: a quadratic form in the Gram entries of the four
//!   neighbours (norms are *not* linear, so interpolating per-cell norms would be wrong).
//!
//! Both are exact. Bilinear weights factor into a row part and a column part, so the matcher
//! first interpolates along each grid row to every image column (`grid_h × W` entries) and then
//! combines two such rows per image row: the per-pixel cost is `O(N)` instead of `O(N · D)`, and
//! the largest buffer is `grid_h × N × W` floats instead of `H × W × D`.

use super::{AxisTap, KeypointError, Reference, axis_taps};
use skil_core::plugin::BackboneId;
use skil_core::types::{FeatureMap, Pixel, ShapeError};

/// The matched keypoints of one frame: the argmax pixel `(h_i, w_i)` of each reference's
/// similarity channel and the similarity vector `s_i = M[h_i, w_i, :]` there.
#[derive(Debug, Clone, PartialEq)]
pub struct Matches {
    pixels: Vec<Pixel>,
    similarity: Vec<f32>,
    image_size: (u32, u32),
}

impl Matches {
    /// Wraps N matched pixels of an image of `image_size = (width, height)` and their similarity
    /// vectors (row-major `N × N`, row `i` = `s_i`).
    pub fn from_parts(
        pixels: Vec<Pixel>,
        similarity: Vec<f32>,
        image_size: (u32, u32),
    ) -> Result<Self, ShapeError> {
        let n = pixels.len();
        if n == 0 || similarity.len() != n * n {
            return Err(ShapeError::new(
                "Matches similarity",
                format!("N × N = {n} × {n} = {} values with N ≥ 1", n * n),
                format!("{} values", similarity.len()),
            ));
        }
        if let Some(p) = pixels
            .iter()
            .find(|p| p.u >= image_size.0 || p.v >= image_size.1)
        {
            return Err(ShapeError::new(
                "Matches pixel",
                format!("inside the {}×{} image", image_size.0, image_size.1),
                format!("({}, {})", p.u, p.v),
            ));
        }
        Ok(Self {
            pixels,
            similarity,
            image_size,
        })
    }

    /// Number of keypoints N.
    pub fn count(&self) -> usize {
        self.pixels.len()
    }
    /// The matched pixel of each reference keypoint.
    pub fn pixels(&self) -> &[Pixel] {
        &self.pixels
    }
    /// `s_i`: cosine similarity of keypoint `i`'s matched feature to each reference feature.
    pub fn similarity(&self, i: usize) -> &[f32] {
        let n = self.count();
        &self.similarity[i * n..(i + 1) * n]
    }
    /// All similarity vectors, row-major `N × N`.
    pub fn similarity_matrix(&self) -> &[f32] {
        &self.similarity
    }
    /// Size `(width, height)` of the matched image.
    pub fn image_size(&self) -> (u32, u32) {
        self.image_size
    }
}

/// Dot product with eight independent accumulators, so the compiler can keep them in SIMD lanes
/// (a single running sum is a serial dependency chain).
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f32 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    acc.iter().sum::<f32>() + tail
}

/// Fast cosine-similarity matcher. Holds scratch buffers only (no per-episode state), so one
/// instance can be reused across frames, references and image sizes without reallocating.
#[derive(Debug, Clone, Default)]
pub struct Matcher {
    gh: usize,
    gw: usize,
    n: usize,
    width: usize,
    height: usize,
    /// `G × N`, cell-major: `⟨f_c, r̂_i⟩`.
    dots: Vec<f32>,
    /// `⟨f(y, x), f(y, x)⟩`.
    g_self: Vec<f32>,
    /// `⟨f(y, x), f(y, x + 1)⟩`.
    g_right: Vec<f32>,
    /// `⟨f(y, x), f(y + 1, x)⟩`.
    g_down: Vec<f32>,
    /// `⟨f(y, x), f(y + 1, x + 1)⟩`.
    g_down_right: Vec<f32>,
    /// `⟨f(y, x + 1), f(y + 1, x)⟩`.
    g_down_left: Vec<f32>,
    rows: Vec<AxisTap>,
    cols: Vec<AxisTap>,
    /// `grid_h × N × W`: grid row `y` interpolated to image column `u`, dotted with `r̂_i`.
    row_dots: Vec<f32>,
    /// `grid_h × W`: squared norm of grid row `y` interpolated to column `u`.
    row_norm: Vec<f32>,
    /// `grid_h × W`: dot product of rows `y` and `y + 1`, both interpolated to column `u`.
    row_cross: Vec<f32>,
    /// `W`: `1 / ‖F(u, v)‖` of the image row being scanned.
    inv_norm: Vec<f32>,
    /// `W`: one similarity channel of the image row being scanned.
    values: Vec<f32>,
}

impl Matcher {
    /// A matcher with empty scratch buffers (they grow on first use).
    pub fn new() -> Self {
        Self::default()
    }

    /// Matches the N reference keypoints in a frame's feature map, produced by `backbone`.
    ///
    /// Returns, for each reference, the first pixel in row-major order where its cosine
    /// similarity to the bilinearly upsampled feature map is largest, and the similarity vector
    /// there. Fails when the features come from another backbone or have another dimension.
    pub fn match_features(
        &mut self,
        features: &FeatureMap,
        backbone: &BackboneId,
        reference: &Reference,
    ) -> Result<Matches, KeypointError> {
        reference.check_features(backbone, features)?;
        self.prepare(features, reference);
        let n = self.n;
        let mut best = vec![f32::NEG_INFINITY; n];
        let mut best_px = vec![Pixel::default(); n];
        let mut values = std::mem::take(&mut self.values);
        for v in 0..self.height {
            let ty = self.rows[v];
            self.fill_inv_norm(ty);
            for (i, (best, best_px)) in best.iter_mut().zip(&mut best_px).enumerate() {
                let row_max = self.channel_row(ty, i, &mut values);
                if row_max > *best {
                    *best = row_max;
                    // The first column that attains the row's maximum, so ties resolve to the
                    // first pixel in row-major order (as a plain argmax over M would).
                    let u = values.iter().position(|&c| c == row_max).unwrap_or(0);
                    *best_px = Pixel::new(u as u32, v as u32);
                }
            }
        }
        self.values = values;
        if let Some(index) = best.iter().position(|b| !b.is_finite()) {
            return Err(KeypointError::NonFinite { index });
        }
        let mut similarity = vec![0.0f32; n * n];
        for (p, s) in best_px.iter().zip(similarity.chunks_exact_mut(n)) {
            self.similarity_at(*p, s);
        }
        Ok(Matches {
            pixels: best_px,
            similarity,
            image_size: features.image_size(),
        })
    }

    /// The full `H × W` cosine-similarity map `M^i` of reference `index` (row-major), for
    /// pictures and debugging; matching itself never builds it.
    pub fn similarity_map(
        &mut self,
        features: &FeatureMap,
        backbone: &BackboneId,
        reference: &Reference,
        index: usize,
    ) -> Result<Vec<f32>, KeypointError> {
        reference.check_features(backbone, features)?;
        if index >= reference.count() {
            return Err(ShapeError::new(
                "similarity map reference index",
                format!("< N = {}", reference.count()),
                index,
            )
            .into());
        }
        self.prepare(features, reference);
        let mut map = vec![0.0f32; self.width * self.height];
        let mut values = std::mem::take(&mut self.values);
        for (v, out) in map.chunks_exact_mut(self.width).enumerate() {
            let ty = self.rows[v];
            self.fill_inv_norm(ty);
            self.channel_row(ty, index, &mut values);
            out.copy_from_slice(&values);
        }
        self.values = values;
        Ok(map)
    }

    /// Computes the per-cell dot products and Gram entries, and their interpolation along each
    /// grid row to every image column.
    fn prepare(&mut self, features: &FeatureMap, reference: &Reference) {
        let (gh, gw, d, n) = (
            features.grid_h(),
            features.grid_w(),
            features.dim(),
            reference.count(),
        );
        let (w, h) = features.image_size();
        let (w, h) = (w as usize, h as usize);
        (self.gh, self.gw, self.n, self.width, self.height) = (gh, gw, n, w, h);
        (self.rows, self.cols) = axis_taps(features);

        let unit: Vec<f32> = reference
            .features()
            .chunks_exact(d)
            .flat_map(|r| {
                let norm = r.iter().map(|&x| x as f64 * x as f64).sum::<f64>().sqrt();
                r.iter().map(move |&x| (x as f64 / norm) as f32)
            })
            .collect();

        let cells = gh * gw;
        self.dots.clear();
        self.dots.resize(cells * n, 0.0);
        for (c, out) in self.dots.chunks_exact_mut(n).enumerate() {
            let f = &features.as_slice()[c * d..(c + 1) * d];
            for (o, r) in out.iter_mut().zip(unit.chunks_exact(d)) {
                *o = dot(f, r);
            }
        }

        for g in [
            &mut self.g_self,
            &mut self.g_right,
            &mut self.g_down,
            &mut self.g_down_right,
            &mut self.g_down_left,
        ] {
            g.clear();
            g.resize(cells, 0.0);
        }
        for y in 0..gh {
            for x in 0..gw {
                let c = y * gw + x;
                let f = features.cell(y, x);
                self.g_self[c] = dot(f, f);
                if x + 1 < gw {
                    self.g_right[c] = dot(f, features.cell(y, x + 1));
                }
                if y + 1 < gh {
                    self.g_down[c] = dot(f, features.cell(y + 1, x));
                    if x + 1 < gw {
                        self.g_down_right[c] = dot(f, features.cell(y + 1, x + 1));
                        self.g_down_left[c] = dot(features.cell(y, x + 1), features.cell(y + 1, x));
                    }
                }
            }
        }

        self.row_dots.clear();
        self.row_dots.resize(gh * n * w, 0.0);
        self.row_norm.clear();
        self.row_norm.resize(gh * w, 0.0);
        self.row_cross.clear();
        self.row_cross.resize(gh * w, 0.0);
        for y in 0..gh {
            for (u, t) in self.cols.iter().enumerate() {
                let (a, b) = (t.w0(), t.w1);
                let (c0, c1) = (y * gw + t.i0, y * gw + t.i1);
                for i in 0..n {
                    self.row_dots[(y * n + i) * w + u] =
                        a * self.dots[c0 * n + i] + b * self.dots[c1 * n + i];
                }
                self.row_norm[y * w + u] = a * a * self.g_self[c0]
                    + 2.0 * a * b * self.pair_same_row(y, t.i0, t.i1)
                    + b * b * self.g_self[c1];
                if y + 1 < gh {
                    self.row_cross[y * w + u] = a * a * self.pair_next_row(y, t.i0, t.i0)
                        + a * b * self.pair_next_row(y, t.i0, t.i1)
                        + b * a * self.pair_next_row(y, t.i1, t.i0)
                        + b * b * self.pair_next_row(y, t.i1, t.i1);
                }
            }
        }
    }

    /// `⟨f(y, xa), f(y, xb)⟩` for `|xa − xb| ≤ 1`.
    fn pair_same_row(&self, y: usize, xa: usize, xb: usize) -> f32 {
        let c = y * self.gw + xa.min(xb);
        if xa == xb {
            self.g_self[c]
        } else {
            self.g_right[c]
        }
    }

    /// `⟨f(y, xa), f(y + 1, xb)⟩` for `|xa − xb| ≤ 1`.
    fn pair_next_row(&self, y: usize, xa: usize, xb: usize) -> f32 {
        let row = y * self.gw;
        if xa == xb {
            self.g_down[row + xa]
        } else if xb == xa + 1 {
            self.g_down_right[row + xa]
        } else {
            self.g_down_left[row + xb]
        }
    }

    /// `‖F(u, v)‖²` from the two interpolated grid rows of image row tap `ty`.
    fn norm2(&self, ty: AxisTap, u: usize) -> f32 {
        let w = self.width;
        let (a, b) = (ty.w0(), ty.w1);
        let n0 = self.row_norm[ty.i0 * w + u];
        let n1 = self.row_norm[ty.i1 * w + u];
        let cross = if ty.i0 == ty.i1 {
            n0
        } else {
            self.row_cross[ty.i0 * w + u]
        };
        a * a * n0 + 2.0 * a * b * cross + b * b * n1
    }

    /// Fills `inv_norm` with `1 / ‖F(u, v)‖` for the image row of tap `ty` (0 for a zero feature,
    /// whose cosine similarity is taken as 0).
    fn fill_inv_norm(&mut self, ty: AxisTap) {
        let mut inv = std::mem::take(&mut self.inv_norm);
        inv.clear();
        inv.extend((0..self.width).map(|u| inv_sqrt(self.norm2(ty, u))));
        self.inv_norm = inv;
    }

    /// Writes channel `i` of the image row of tap `ty` into `values` (needs `fill_inv_norm(ty)`)
    /// and returns its maximum.
    fn channel_row(&self, ty: AxisTap, i: usize, values: &mut Vec<f32>) -> f32 {
        let w = self.width;
        let (a, b) = (ty.w0(), ty.w1);
        let r0 = &self.row_dots[(ty.i0 * self.n + i) * w..][..w];
        let r1 = &self.row_dots[(ty.i1 * self.n + i) * w..][..w];
        values.clear();
        values.resize(w, 0.0);
        let mut row_max = f32::NEG_INFINITY;
        for (((out, &x0), &x1), &inv) in values.iter_mut().zip(r0).zip(r1).zip(&self.inv_norm) {
            let c = (a * x0 + b * x1) * inv;
            *out = c;
            row_max = if c > row_max { c } else { row_max };
        }
        row_max
    }

    /// `M[v, u, :]` at pixel `p`, computed with exactly the expression of the row scan so that
    /// `s_i[i]` equals the maximum found for channel `i` bit for bit.
    fn similarity_at(&self, p: Pixel, out: &mut [f32]) {
        let (u, w) = (p.u as usize, self.width);
        let ty = self.rows[p.v as usize];
        let (a, b) = (ty.w0(), ty.w1);
        let inv = inv_sqrt(self.norm2(ty, u));
        for (j, o) in out.iter_mut().enumerate() {
            let x0 = self.row_dots[(ty.i0 * self.n + j) * w + u];
            let x1 = self.row_dots[(ty.i1 * self.n + j) * w + u];
            *o = (a * x0 + b * x1) * inv;
        }
    }
}

/// `1 / √x`, with 0 for `x ≤ 0` (a zero feature; tiny negative values are rounding of zero).
fn inv_sqrt(x: f32) -> f32 {
    if x > 0.0 { 1.0 / x.sqrt() } else { 0.0 }
}
