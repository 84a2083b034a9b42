//! Images and masks as flat row-major buffers.

use super::ShapeError;

/// A pixel position: `u` is the column, `v` the row, both from the top-left corner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Pixel {
    /// Column index, `0..width`.
    pub u: u32,
    /// Row index, `0..height`.
    pub v: u32,
}

impl Pixel {
    /// A pixel at column `u`, row `v`.
    pub const fn new(u: u32, v: u32) -> Self {
        Self { u, v }
    }
}

macro_rules! image_type {
    ($(#[$doc:meta])* $name:ident, $elem:ty, $channels:expr, $unit:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq)]
        pub struct $name {
            width: u32,
            height: u32,
            data: Vec<$elem>,
        }

        impl $name {
            #[doc = concat!("Channels per pixel (", stringify!($channels), ").")]
            pub const CHANNELS: usize = $channels;

            #[doc = concat!("Wraps a row-major buffer of `height × width × ", stringify!($channels), "` values (", $unit, ").")]
            pub fn from_raw(width: u32, height: u32, data: Vec<$elem>) -> Result<Self, ShapeError> {
                let expected = width as usize * height as usize * $channels;
                if width == 0 || height == 0 || data.len() != expected {
                    return Err(ShapeError::new(
                        stringify!($name),
                        format!("{height}×{width}×{} = {expected} values with width, height > 0", $channels),
                        format!("{} values", data.len()),
                    ));
                }
                Ok(Self { width, height, data })
            }

            /// An image of the given size filled with `value`.
            pub fn filled(width: u32, height: u32, value: $elem) -> Self {
                Self { width, height, data: vec![value; width as usize * height as usize * $channels] }
            }

            /// Width in pixels.
            pub fn width(&self) -> u32 { self.width }
            /// Height in pixels.
            pub fn height(&self) -> u32 { self.height }
            /// The flat row-major buffer.
            pub fn as_slice(&self) -> &[$elem] { &self.data }
            /// The flat row-major buffer, mutable.
            pub fn as_mut_slice(&mut self) -> &mut [$elem] { &mut self.data }
            /// Consumes the image and returns its buffer.
            pub fn into_raw(self) -> Vec<$elem> { self.data }
            /// Whether `p` lies inside the image.
            pub fn contains(&self, p: Pixel) -> bool { p.u < self.width && p.v < self.height }
            /// Index of the first channel of pixel `p` in the flat buffer.
            pub fn index(&self, p: Pixel) -> usize {
                (p.v as usize * self.width as usize + p.u as usize) * $channels
            }
        }
    };
}

image_type!(
    /// An 8-bit RGB image, `height × width × 3`.
    RgbImage, u8, 3, "sRGB bytes"
);
image_type!(
    /// A depth image in metres along the camera's optical axis; `0.0` means no measurement.
    DepthImage, f32, 1, "metres, 0 = no return"
);
image_type!(
    /// Per-pixel segmentation ids (`0` = background); the simulator encodes body and part.
    SegmentationImage, u16, 1, "segment ids"
);

impl RgbImage {
    /// The `[r, g, b]` bytes of pixel `p`.
    pub fn rgb(&self, p: Pixel) -> [u8; 3] {
        let i = self.index(p);
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }
}

impl DepthImage {
    /// The depth at `p` in metres, `None` for holes (0, NaN, infinite or negative values).
    pub fn depth(&self, p: Pixel) -> Option<f32> {
        let d = self.data[self.index(p)];
        (d.is_finite() && d > 0.0).then_some(d)
    }
}

impl SegmentationImage {
    /// The segment id at `p`.
    pub fn id(&self, p: Pixel) -> u16 {
        self.data[self.index(p)]
    }
}

/// A binary mask over an image: `true` marks pixels that belong to the objects of interest.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mask {
    width: u32,
    height: u32,
    data: Vec<bool>,
}

impl Mask {
    /// Wraps a row-major buffer of `height × width` flags.
    pub fn from_raw(width: u32, height: u32, data: Vec<bool>) -> Result<Self, ShapeError> {
        let expected = width as usize * height as usize;
        if width == 0 || height == 0 || data.len() != expected {
            return Err(ShapeError::new(
                "Mask",
                format!("{height}×{width} = {expected} flags with width, height > 0"),
                format!("{} flags", data.len()),
            ));
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// A mask that selects every pixel.
    pub fn full(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            data: vec![true; width as usize * height as usize],
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// The flat row-major flags.
    pub fn as_slice(&self) -> &[bool] {
        &self.data
    }
    /// Whether pixel `p` is inside the image and selected.
    pub fn get(&self, p: Pixel) -> bool {
        p.u < self.width
            && p.v < self.height
            && self.data[p.v as usize * self.width as usize + p.u as usize]
    }
    /// Number of selected pixels.
    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&b| b).count()
    }
    /// The selected pixels in row-major order.
    pub fn pixels(&self) -> impl Iterator<Item = Pixel> + '_ {
        let w = self.width as usize;
        self.data
            .iter()
            .enumerate()
            .filter(|(_, b)| **b)
            .map(move |(i, _)| Pixel::new((i % w) as u32, (i / w) as u32))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrong_buffer_length_names_both_shapes() {
        let err = RgbImage::from_raw(4, 2, vec![0; 23]).unwrap_err();
        assert_eq!(err.expected, "2×4×3 = 24 values with width, height > 0");
        assert_eq!(err.actual, "23 values");
    }

    #[test]
    fn depth_holes_are_none() {
        let d = DepthImage::from_raw(3, 1, vec![0.0, f32::NAN, 1.5]).unwrap();
        assert_eq!(d.depth(Pixel::new(0, 0)), None);
        assert_eq!(d.depth(Pixel::new(1, 0)), None);
        assert_eq!(d.depth(Pixel::new(2, 0)), Some(1.5));
    }

    #[test]
    fn mask_pixels_are_row_major() {
        let m = Mask::from_raw(2, 2, vec![false, true, true, false]).unwrap();
        let px: Vec<_> = m.pixels().collect();
        assert_eq!(px, vec![Pixel::new(1, 0), Pixel::new(0, 1)]);
        assert_eq!(m.count(), 2);
        assert!(!m.get(Pixel::new(5, 0)));
    }
}
