//! The loss-curve picture: training (blue) and validation (orange) loss over the steps, on a
//! log scale, as a PNG.

use std::path::Path;

use image::{Rgb, RgbImage};
use skil_dataset::write_atomic;

use crate::{LossRecord, PolicyError};

const W: u32 = 640;
const H: u32 = 360;
const MARGIN: u32 = 30;

fn line(img: &mut RgbImage, (x0, y0): (i64, i64), (x1, y1): (i64, i64), c: Rgb<u8>) {
    let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
    let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
    let (mut x, mut y, mut err) = (x0, y0, dx + dy);
    loop {
        for (ox, oy) in [(0, 0), (0, 1), (1, 0)] {
            let (px, py) = (x + ox, y + oy);
            if px >= 0 && py >= 0 && (px as u32) < W && (py as u32) < H {
                img.put_pixel(px as u32, py as u32, c);
            }
        }
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

/// Renders the loss history (log₁₀ loss against step, with grey decade lines) as PNG bytes.
pub fn render_loss_curve(history: &[LossRecord]) -> Result<Vec<u8>, PolicyError> {
    let mut img = RgbImage::from_pixel(W, H, Rgb([255, 255, 255]));
    let values: Vec<f64> = history
        .iter()
        .flat_map(|r| std::iter::once(r.train_loss).chain(r.val_loss))
        .filter(|v| v.is_finite() && *v > 0.0)
        .map(|v| f64::from(v).log10())
        .collect();
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    let max_step = history.iter().map(|r| r.step).max().unwrap_or(1).max(1) as f64;
    let (lo, hi) = if lo.is_finite() {
        (lo.floor(), hi.ceil().max(lo.floor() + 1.0))
    } else {
        (0.0, 1.0)
    };
    let px = |step: usize| MARGIN as f64 + step as f64 / max_step * f64::from(W - 2 * MARGIN);
    let py = |v: f64| f64::from(H - MARGIN) - (v - lo) / (hi - lo) * f64::from(H - 2 * MARGIN);
    let grey = Rgb([220, 220, 220]);
    let mut decade = lo;
    while decade <= hi {
        let y = py(decade) as i64;
        line(&mut img, (MARGIN as i64, y), ((W - MARGIN) as i64, y), grey);
        decade += 1.0;
    }
    let black = Rgb([0, 0, 0]);
    let (m, w, h) = (MARGIN as i64, W as i64, H as i64);
    line(&mut img, (m, h - m), (w - m, h - m), black);
    line(&mut img, (m, m), (m, h - m), black);
    let mut draw = |series: Vec<(usize, f32)>, c: Rgb<u8>| {
        let pts: Vec<(i64, i64)> = series
            .into_iter()
            .filter(|(_, v)| v.is_finite() && *v > 0.0)
            .map(|(s, v)| (px(s) as i64, py(f64::from(v).log10()) as i64))
            .collect();
        for pair in pts.windows(2) {
            line(&mut img, pair[0], pair[1], c);
        }
        if let [only] = pts.as_slice() {
            line(&mut img, *only, *only, c);
        }
    };
    draw(
        history.iter().map(|r| (r.step, r.train_loss)).collect(),
        Rgb([31, 119, 180]),
    );
    draw(
        history
            .iter()
            .filter_map(|r| r.val_loss.map(|v| (r.step, v)))
            .collect(),
        Rgb([255, 127, 14]),
    );
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|e| PolicyError::Io {
        path: "loss curve".into(),
        message: e.to_string(),
    })?;
    Ok(bytes)
}

/// Writes [`render_loss_curve`] to `path` atomically.
pub fn write_loss_curve(path: &Path, history: &[LossRecord]) -> Result<(), PolicyError> {
    let bytes = render_loss_curve(history)?;
    write_atomic(path, &bytes).map_err(|e| PolicyError::io(path, e))
}
