//! Image preprocessing shared by training and inference, so that the policy sees at run time
//! exactly what it was trained on: resize (squash) the camera's RGB image to `image_size²`
//! with a triangle filter, crop `crop_size²`, scale to [0, 1] in CHW order.

use image::imageops::FilterType;
use skil_core::types::RgbImage;

use crate::DpError;

/// An RGB image resized to `side²`, HWC bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct ResizedImage {
    /// The side.
    pub side: usize,
    /// `side · side · 3` bytes, row-major.
    pub pixels: Vec<u8>,
}

/// Resizes `rgb` to `side × side` (the aspect ratio is not kept, as Diffusion Policy's
/// real-world pipeline squashes frames to the encoder's input).
pub fn resize(rgb: &RgbImage, side: usize) -> Result<ResizedImage, DpError> {
    let (w, h) = (rgb.width(), rgb.height());
    let buffer = image::RgbImage::from_raw(w, h, rgb.as_slice().to_vec()).ok_or_else(|| {
        DpError::shape(
            "camera image",
            format!("{w}×{h}×3 bytes"),
            rgb.as_slice().len(),
        )
    })?;
    let pixels = if (w as usize, h as usize) == (side, side) {
        buffer.into_raw()
    } else {
        image::imageops::resize(&buffer, side as u32, side as u32, FilterType::Triangle).into_raw()
    };
    Ok(ResizedImage { side, pixels })
}

impl ResizedImage {
    /// Appends the `crop × crop` window at (`top`, `left`) to `out` as CHW floats in [0, 1].
    pub fn crop_into(
        &self,
        crop: usize,
        top: usize,
        left: usize,
        out: &mut Vec<f32>,
    ) -> Result<(), DpError> {
        if top + crop > self.side || left + crop > self.side {
            return Err(DpError::shape(
                "image crop",
                format!("a {crop}² window inside {0}×{0}", self.side),
                format!("rows {top}..{} columns {left}..{}", top + crop, left + crop),
            ));
        }
        for c in 0..3 {
            for y in top..top + crop {
                let row =
                    &self.pixels[(y * self.side + left) * 3..(y * self.side + left + crop) * 3];
                out.extend(row.iter().skip(c).step_by(3).map(|v| f32::from(*v) / 255.0));
            }
        }
        Ok(())
    }

    /// The centred crop's top-left corner (inference).
    pub fn centre(&self, crop: usize) -> (usize, usize) {
        let o = self.side.saturating_sub(crop) / 2;
        (o, o)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_is_chw_in_unit_range_and_refuses_to_leave_the_image() {
        // 4×4 image whose pixel (x, y) is (10x, 10y, 200).
        let mut data = Vec::new();
        for y in 0..4u8 {
            for x in 0..4u8 {
                data.extend([10 * x, 10 * y, 200]);
            }
        }
        let img = RgbImage::from_raw(4, 4, data).expect("image");
        let r = resize(&img, 4).expect("same size");
        let mut out = Vec::new();
        r.crop_into(2, 1, 2, &mut out).expect("crop");
        let s = 255.0;
        assert_eq!(
            out,
            vec![
                20.0 / s,
                30.0 / s,
                20.0 / s,
                30.0 / s, // red = 10x at x = 2, 3
                10.0 / s,
                10.0 / s,
                20.0 / s,
                20.0 / s, // green = 10y at y = 1, 2
                200.0 / s,
                200.0 / s,
                200.0 / s,
                200.0 / s,
            ]
        );
        assert_eq!(r.centre(2), (1, 1));
        assert!(r.crop_into(2, 3, 0, &mut out).is_err());
        let small = resize(&img, 2).expect("resize");
        assert_eq!(small.pixels.len(), 12);
        // Blue is constant, so every filter keeps it.
        assert!(small.pixels.iter().skip(2).step_by(3).all(|b| *b == 200));
    }
}
