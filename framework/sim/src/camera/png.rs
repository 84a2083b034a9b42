//! PNG output for people to look at: RGB as is, depth as a colour map, segmentation as colours.

use std::path::Path;

use skil_core::types::{DepthImage, RgbImage, SegmentationImage};

use crate::error::{SimError, SimResult};

/// Writes an RGB image as PNG.
pub fn save_png(image: &RgbImage, path: &Path) -> SimResult<()> {
    image::save_buffer_with_format(
        path,
        image.as_slice(),
        image.width(),
        image.height(),
        image::ExtendedColorType::Rgb8,
        image::ImageFormat::Png,
    )
    .map_err(|e| SimError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Depth as a colour map: near is yellow, far is dark blue (a viridis-like ramp stretched over the
/// image's valid depths); holes are black.
pub fn depth_colour_map(depth: &DepthImage) -> RgbImage {
    let valid = depth
        .as_slice()
        .iter()
        .filter(|d| d.is_finite() && **d > 0.0);
    let (lo, hi) = valid.fold((f32::MAX, f32::MIN), |(lo, hi), &d| (lo.min(d), hi.max(d)));
    let span = (hi - lo).max(1e-6);
    let mut out = Vec::with_capacity(depth.as_slice().len() * 3);
    for &d in depth.as_slice() {
        if d.is_finite() && d > 0.0 {
            out.extend_from_slice(&ramp(1.0 - (d - lo) / span));
        } else {
            out.extend_from_slice(&[0, 0, 0]);
        }
    }
    RgbImage::from_raw(depth.width(), depth.height(), out)
        .unwrap_or_else(|_| unreachable!("same size as the depth image"))
}

/// Segment ids as distinct colours (a fixed hash of the id); the background is black.
pub fn segmentation_colour_map(seg: &SegmentationImage) -> RgbImage {
    let mut out = Vec::with_capacity(seg.as_slice().len() * 3);
    for &id in seg.as_slice() {
        if id == 0 {
            out.extend_from_slice(&[0, 0, 0]);
        } else {
            // Golden-angle hues keep neighbouring ids apart.
            let c = crate::colour::Rgb::from_hsv(f64::from(id) * 137.508, 0.75, 0.95);
            out.extend_from_slice(&c.to_u8());
        }
    }
    RgbImage::from_raw(seg.width(), seg.height(), out)
        .unwrap_or_else(|_| unreachable!("same size as the segmentation image"))
}

/// A dark-blue → green → yellow ramp over `t` in [0, 1].
fn ramp(t: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 5] = [
        [0.27, 0.00, 0.33],
        [0.23, 0.32, 0.55],
        [0.13, 0.57, 0.55],
        [0.37, 0.79, 0.38],
        [0.99, 0.91, 0.14],
    ];
    let x = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f32;
    let i = (x as usize).min(STOPS.len() - 2);
    let f = x - i as f32;
    let c: [f32; 3] = std::array::from_fn(|k| STOPS[i][k] * (1.0 - f) + STOPS[i + 1][k] * f);
    c.map(|v| (v * 255.0).round() as u8)
}
