//! Grey images, their Gaussian pyramids and gradients: what Lucas–Kanade works on.
//!
//! Written here rather than taken from a crate: `image`/`imageproc` have blurs and Sobel filters
//! but no sub-pixel (bilinear) sampling of float images or pyramids, and the tracker needs only
//! these few operations on `f32` buffers.

use skil_core::types::RgbImage;

/// A single-channel `f32` image, intensities in `[0, 1]`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Gray {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl Gray {
    /// A `width × height` image from row-major values; `None` when the sizes disagree or the
    /// image is empty.
    pub fn from_raw(width: usize, height: usize, data: Vec<f32>) -> Option<Self> {
        (width > 0 && height > 0 && data.len() == width * height).then_some(Self {
            width,
            height,
            data,
        })
    }

    /// The luma (ITU-R BT.601 weights) of an RGB image.
    pub fn from_rgb(image: &RgbImage) -> Self {
        let data = image
            .as_slice()
            .chunks_exact(3)
            .map(|p| {
                (0.299 * f32::from(p[0]) + 0.587 * f32::from(p[1]) + 0.114 * f32::from(p[2]))
                    / 255.0
            })
            .collect();
        Self {
            width: image.width() as usize,
            height: image.height() as usize,
            data,
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The value at integer `(x, y)`, the nearest border pixel outside the image.
    pub fn at(&self, x: isize, y: isize) -> f32 {
        let x = x.clamp(0, self.width as isize - 1) as usize;
        let y = y.clamp(0, self.height as isize - 1) as usize;
        self.data[y * self.width + x]
    }

    /// The value at sub-pixel `(x, y)` by bilinear interpolation (pixel centres at integers;
    /// borders extended).
    pub fn sample(&self, x: f32, y: f32) -> f32 {
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as isize, y0 as isize);
        let top = self.at(x0, y0) * (1.0 - fx) + self.at(x0 + 1, y0) * fx;
        let bottom = self.at(x0, y0 + 1) * (1.0 - fx) + self.at(x0 + 1, y0 + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }

    /// Whether sub-pixel `(x, y)` lies inside the image (within half a pixel of its border
    /// pixels' centres).
    pub fn contains(&self, x: f32, y: f32) -> bool {
        x >= -0.5 && y >= -0.5 && x < self.width as f32 - 0.5 && y < self.height as f32 - 0.5
    }

    /// Convolution with a separable 3- or 5-tap kernel along x then y (borders extended).
    fn separable(&self, kx: &[f32], ky: &[f32]) -> Self {
        let apply = |src: &Gray, k: &[f32], along_x: bool| {
            let r = (k.len() / 2) as isize;
            let mut out = vec![0.0; src.data.len()];
            for y in 0..src.height as isize {
                for x in 0..src.width as isize {
                    let mut acc = 0.0;
                    for (j, w) in k.iter().enumerate() {
                        let o = j as isize - r;
                        acc += w * if along_x {
                            src.at(x + o, y)
                        } else {
                            src.at(x, y + o)
                        };
                    }
                    out[y as usize * src.width + x as usize] = acc;
                }
            }
            Gray {
                width: src.width,
                height: src.height,
                data: out,
            }
        };
        apply(&apply(self, kx, true), ky, false)
    }

    /// The next pyramid level: blurred with the binomial kernel `[1 4 6 4 1] / 16` and every
    /// second pixel kept, so pixel `(x, y)` of the result is pixel `(2x, 2y)` of the blur.
    pub fn half(&self) -> Self {
        const BINOMIAL: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
        let blurred = self.separable(&BINOMIAL, &BINOMIAL);
        let (w, h) = (self.width.div_ceil(2), self.height.div_ceil(2));
        let mut data = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                data.push(blurred.data[2 * y * self.width + 2 * x]);
            }
        }
        Self {
            width: w,
            height: h,
            data,
        }
    }

    /// The derivatives along x and y by the Scharr operator, in intensity per pixel.
    pub fn gradients(&self) -> (Self, Self) {
        const SMOOTH: [f32; 3] = [3.0 / 16.0, 10.0 / 16.0, 3.0 / 16.0];
        const DIFF: [f32; 3] = [-0.5, 0.0, 0.5];
        (
            self.separable(&DIFF, &SMOOTH),
            self.separable(&SMOOTH, &DIFF),
        )
    }
}

/// One pyramid level: the image and its gradients.
#[derive(Debug, Clone)]
pub struct Level {
    /// The image at this level's scale.
    pub image: Gray,
    /// Its derivative along x.
    pub dx: Gray,
    /// Its derivative along y.
    pub dy: Gray,
}

/// A Gaussian pyramid, finest level first; level `l` is the image at scale `2^-l`.
#[derive(Debug, Clone)]
pub struct Pyramid {
    levels: Vec<Level>,
}

impl Pyramid {
    /// The pyramid of `image` with (at most) `levels` levels; a level is not made once the image
    /// is smaller than 8 pixels on a side.
    pub fn new(image: Gray, levels: usize) -> Self {
        let mut out = Vec::with_capacity(levels);
        let mut current = image;
        for l in 0..levels.max(1) {
            if l > 0 {
                let next = current.half();
                if next.width < 8 || next.height < 8 {
                    break;
                }
                current = next;
            }
            let (dx, dy) = current.gradients();
            out.push(Level {
                image: current.clone(),
                dx,
                dy,
            });
        }
        Self { levels: out }
    }

    /// The levels, finest first.
    pub fn levels(&self) -> &[Level] {
        &self.levels
    }

    /// The finest level's image.
    pub fn base(&self) -> &Gray {
        &self.levels[0].image
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(w: usize, h: usize) -> Gray {
        let data = (0..w * h)
            .map(|i| ((i % w) as f32 * 0.01) + (i / w) as f32 * 0.02)
            .collect();
        Gray::from_raw(w, h, data).unwrap()
    }

    #[test]
    fn bilinear_samples_a_linear_image_exactly() {
        let g = ramp(10, 8);
        for (x, y) in [(2.25f32, 3.5f32), (0.0, 0.0), (7.9, 6.1)] {
            let want = x * 0.01 + y * 0.02;
            assert!((g.sample(x, y) - want).abs() < 1e-6, "({x}, {y})");
        }
    }

    #[test]
    fn scharr_gradients_of_a_linear_image_are_its_slopes() {
        let (dx, dy) = ramp(12, 12).gradients();
        // Away from the borders, where extension flattens the ramp.
        for (x, y) in [(3isize, 4isize), (6, 6), (9, 2)] {
            assert!((dx.at(x, y) - 0.01).abs() < 1e-6);
            assert!((dy.at(x, y) - 0.02).abs() < 1e-6);
        }
    }

    #[test]
    fn half_keeps_a_constant_image_and_halves_the_size() {
        let g = Gray::from_raw(9, 6, vec![0.4; 54]).unwrap();
        let h = g.half();
        assert_eq!((h.width(), h.height()), (5, 3));
        assert!(h.data.iter().all(|v| (v - 0.4).abs() < 1e-6));
        let p = Pyramid::new(ramp(64, 40), 4);
        assert_eq!(p.levels().len(), 3, "40 → 20 → 10 → (5 is too small)");
        assert_eq!(p.levels()[2].image.width(), 16);
    }

    #[test]
    fn luma_weights_sum_to_one() {
        let img = RgbImage::filled(2, 2, 255);
        assert!(
            Gray::from_rgb(&img)
                .data
                .iter()
                .all(|v| (v - 1.0).abs() < 1e-5)
        );
        assert!(Gray::from_raw(2, 2, vec![0.0; 3]).is_none());
    }
}
