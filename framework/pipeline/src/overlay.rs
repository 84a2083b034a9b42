//! Keypoint pictures: numbered keypoints, mask outlines and trails drawn onto camera images, and
//! their PNG / GIF encodings (written atomically), and GIFs of camera frames.

use std::path::Path;

use anyhow::Context;
use image::codecs::gif::{GifEncoder, Repeat};
use image::{Delay, Frame, ImageEncoder, Rgb, RgbImage as Canvas, RgbaImage};
use skil_core::types::{CameraFrame, Mask, Pixel, RgbImage};

/// Distinct colours for keypoints 0, 1, …; they repeat after 20.
const PALETTE: [[u8; 3]; 20] = [
    [230, 25, 75],
    [60, 180, 75],
    [255, 225, 25],
    [0, 130, 200],
    [245, 130, 48],
    [145, 30, 180],
    [70, 240, 240],
    [240, 50, 230],
    [210, 245, 60],
    [250, 190, 212],
    [0, 210, 210],
    [220, 190, 255],
    [170, 110, 40],
    [255, 250, 200],
    [255, 110, 110],
    [170, 255, 195],
    [210, 210, 0],
    [255, 215, 180],
    [130, 130, 255],
    [255, 255, 255],
];

/// The colour of keypoint `i`.
pub fn colour(i: usize) -> [u8; 3] {
    PALETTE[i % PALETTE.len()]
}

/// 3×5 glyphs of the digits 0–9, one row per 3 bits (MSB left).
const DIGITS: [[u8; 5]; 10] = [
    [0b111, 0b101, 0b101, 0b101, 0b111],
    [0b010, 0b110, 0b010, 0b010, 0b111],
    [0b111, 0b001, 0b111, 0b100, 0b111],
    [0b111, 0b001, 0b111, 0b001, 0b111],
    [0b101, 0b101, 0b111, 0b001, 0b001],
    [0b111, 0b100, 0b111, 0b001, 0b111],
    [0b111, 0b100, 0b111, 0b101, 0b111],
    [0b111, 0b001, 0b010, 0b010, 0b010],
    [0b111, 0b101, 0b111, 0b101, 0b111],
    [0b111, 0b101, 0b111, 0b001, 0b111],
];

/// A window `(u0, v0, w, h)` of a camera image drawn `scale` times enlarged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct View {
    /// Left column of the window.
    pub u0: u32,
    /// Top row of the window.
    pub v0: u32,
    /// Width of the window, image pixels.
    pub w: u32,
    /// Height of the window, image pixels.
    pub h: u32,
    /// Canvas pixels per image pixel.
    pub scale: u32,
}

impl View {
    /// The whole `w × h` image, enlarged to at least `min_width` canvas pixels.
    pub fn full(w: u32, h: u32, min_width: u32) -> Self {
        Self {
            u0: 0,
            v0: 0,
            w,
            h,
            scale: min_width.div_ceil(w.max(1)).max(1),
        }
    }

    /// A square window around `pixels` (their bounding box plus half its size as margin, at
    /// least `min_side` image pixels), inside the `w × h` image, enlarged to about `width`
    /// canvas pixels.
    pub fn around(pixels: impl Iterator<Item = Pixel>, w: u32, h: u32, width: u32) -> Self {
        let (mut lo_u, mut lo_v, mut hi_u, mut hi_v) = (u32::MAX, u32::MAX, 0, 0);
        for p in pixels {
            lo_u = lo_u.min(p.u);
            lo_v = lo_v.min(p.v);
            hi_u = hi_u.max(p.u);
            hi_v = hi_v.max(p.v);
        }
        if lo_u > hi_u {
            return Self::full(w, h, width);
        }
        let min_side = 24.min(w).min(h);
        let side = ((hi_u - lo_u).max(hi_v - lo_v) * 3 / 2 + 8)
            .max(min_side)
            .min(w.min(h));
        let centre = |lo: u32, hi: u32, n: u32| {
            let c = (lo + hi) / 2;
            c.saturating_sub(side / 2).min(n - side)
        };
        Self {
            u0: centre(lo_u, hi_u, w),
            v0: centre(lo_v, hi_v, h),
            w: side,
            h: side,
            scale: (width / side).max(1),
        }
    }

    /// The centre of image pixel `p` on the canvas.
    pub fn centre(&self, p: Pixel) -> (i64, i64) {
        let s = self.scale as i64;
        (
            (p.u as i64 - self.u0 as i64) * s + s / 2,
            (p.v as i64 - self.v0 as i64) * s + s / 2,
        )
    }
}

/// The view's window of the camera image, enlarged (nearest neighbour).
pub fn canvas(image: &RgbImage, view: View) -> Canvas {
    let s = view.scale;
    Canvas::from_fn(view.w * s, view.h * s, |x, y| {
        Rgb(image.rgb(Pixel::new(view.u0 + x / s, view.v0 + y / s)))
    })
}

fn put(c: &mut Canvas, x: i64, y: i64, rgb: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as u32) < c.width() && (y as u32) < c.height() {
        c.put_pixel(x as u32, y as u32, Rgb(rgb));
    }
}

/// A filled disc of radius `r` at `(x, y)`.
pub fn disc(c: &mut Canvas, x: i64, y: i64, r: i64, rgb: [u8; 3]) {
    for dy in -r..=r {
        for dx in -r..=r {
            if dx * dx + dy * dy <= r * r {
                put(c, x + dx, y + dy, rgb);
            }
        }
    }
}

/// A line from `a` to `b`, `width` pixels thick (Bresenham, stamped with a square brush).
pub fn line(c: &mut Canvas, a: (i64, i64), b: (i64, i64), width: i64, rgb: [u8; 3]) {
    let (mut x, mut y) = a;
    let (dx, dy) = ((b.0 - a.0).abs(), -(b.1 - a.1).abs());
    let (sx, sy) = (
        if a.0 < b.0 { 1 } else { -1 },
        if a.1 < b.1 { 1 } else { -1 },
    );
    let mut err = dx + dy;
    let half = width / 2;
    loop {
        for oy in -half..=half {
            for ox in -half..=half {
                put(c, x + ox, y + oy, rgb);
            }
        }
        if (x, y) == b {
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

/// `text` (digits; other characters leave a gap) with its top-left corner at `(x, y)`, each
/// glyph cell `size` pixels, on a dark box so it reads on any background.
pub fn text(c: &mut Canvas, x: i64, y: i64, text: &str, size: i64, rgb: [u8; 3]) {
    let n = text.chars().count() as i64;
    for by in -1..=5 * size {
        for bx in -1..=(4 * n - 1) * size {
            put(c, x + bx, y + by, [0, 0, 0]);
        }
    }
    for (k, ch) in text.chars().enumerate() {
        let Some(d) = ch.to_digit(10) else { continue };
        for (row, bits) in DIGITS[d as usize].iter().enumerate() {
            for col in 0..3 {
                if bits & (0b100 >> col) != 0 {
                    for py in 0..size {
                        for px in 0..size {
                            put(
                                c,
                                x + (k as i64 * 4 + col) * size + px,
                                y + row as i64 * size + py,
                                rgb,
                            );
                        }
                    }
                }
            }
        }
    }
}

/// Outlines `mask` (pixels selected with an unselected 4-neighbour) in `rgb`.
pub fn mask_outline(c: &mut Canvas, mask: &Mask, view: View, rgb: [u8; 3]) {
    let (w, h) = (mask.width(), mask.height());
    let at = |u: i64, v: i64| {
        u >= 0 && v >= 0 && u < w as i64 && v < h as i64 && mask.get(Pixel::new(u as u32, v as u32))
    };
    let s = view.scale as i64;
    for v in view.v0 as i64..(view.v0 + view.h) as i64 {
        for u in view.u0 as i64..(view.u0 + view.w) as i64 {
            if at(u, v) && !(at(u - 1, v) && at(u + 1, v) && at(u, v - 1) && at(u, v + 1)) {
                let (x0, y0) = ((u - view.u0 as i64) * s, (v - view.v0 as i64) * s);
                for py in 0..s {
                    for px in 0..s {
                        put(c, x0 + px, y0 + py, rgb);
                    }
                }
            }
        }
    }
}

/// Keypoints as discs with a black rim, numbered when `numbers`.
pub fn keypoints(c: &mut Canvas, pixels: &[Pixel], view: View, numbers: bool) {
    let r = if numbers { 5 } else { 3 };
    for (i, &p) in pixels.iter().enumerate() {
        let (x, y) = view.centre(p);
        disc(c, x, y, r + 1, [0, 0, 0]);
        disc(c, x, y, r, colour(i));
    }
    if numbers {
        for (i, &p) in pixels.iter().enumerate() {
            let (x, y) = view.centre(p);
            text(c, x + r + 2, y - r - 4, &i.to_string(), 2, colour(i));
        }
    }
}

/// The trails of every keypoint over `history` (one entry per frame, oldest first).
pub fn trails(c: &mut Canvas, history: &[&[Pixel]], view: View) {
    for pair in history.windows(2) {
        for (i, (a, b)) in pair[0].iter().zip(pair[1]).enumerate() {
            line(c, view.centre(*a), view.centre(*b), 2, colour(i));
        }
    }
}

/// Writes `bytes` to `path` atomically, creating its folder.
pub fn write_file(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the folder {}", dir.display()))?;
    }
    skil_dataset::write_atomic(path, bytes)?;
    Ok(())
}

/// PNG bytes of `c`.
pub fn png(c: &Canvas) -> anyhow::Result<Vec<u8>> {
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(
            c.as_raw(),
            c.width(),
            c.height(),
            image::ExtendedColorType::Rgb8,
        )
        .context("cannot encode the PNG")?;
    Ok(out)
}

/// An endlessly looping GIF of `frames`, `delay_ms` per frame.
pub fn gif(frames: impl IntoIterator<Item = Canvas>, delay_ms: u32) -> anyhow::Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = GifEncoder::new_with_speed(&mut out, 10);
        enc.set_repeat(Repeat::Infinite)
            .context("cannot encode the GIF")?;
        for f in frames {
            let rgba: RgbaImage = image::DynamicImage::ImageRgb8(f).into_rgba8();
            enc.encode_frame(Frame::from_parts(
                rgba,
                0,
                0,
                Delay::from_numer_denom_ms(delay_ms, 1),
            ))
            .context("cannot encode a GIF frame")?;
        }
    }
    Ok(out)
}

/// Frames side by side, separated by `gap` white pixels.
pub fn strip(frames: &[Canvas], gap: u32) -> Canvas {
    let h = frames.iter().map(Canvas::height).max().unwrap_or(1);
    let w: u32 =
        frames.iter().map(Canvas::width).sum::<u32>() + gap * frames.len().saturating_sub(1) as u32;
    let mut out = Canvas::from_pixel(w.max(1), h, Rgb([255, 255, 255]));
    let mut x0 = 0;
    for f in frames {
        image::imageops::replace(&mut out, f, x0 as i64, 0);
        x0 += f.width() + gap;
    }
    out
}

/// `frame`'s image with `paths` (base-frame points, e.g. a policy's predicted keypoint
/// trajectories) projected into it: each path a line in its keypoint's colour ending in a dot.
/// Points behind the camera are left out.
pub fn draw_paths(frame: &CameraFrame, paths: &[Vec<[f64; 3]>]) -> RgbImage {
    let (w, h) = (frame.rgb.width(), frame.rgb.height());
    let view = View::full(w, h, w);
    let mut c = canvas(&frame.rgb, view);
    let to_camera = frame.extrinsics.camera_to_base.inverse();
    for (k, path) in paths.iter().enumerate() {
        let pixels: Vec<(i64, i64)> = path
            .iter()
            .filter_map(|p| {
                let q = to_camera.transform_point(&nalgebra::Point3::new(p[0], p[1], p[2]));
                frame.intrinsics.project(&q).filter(|_| q.z > 0.0)
            })
            .map(|(u, v)| (u.round() as i64, v.round() as i64))
            .collect();
        let rgb = colour(k);
        for pair in pixels.windows(2) {
            line(&mut c, pair[0], pair[1], 1, rgb);
        }
        if let Some(&(x, y)) = pixels.last() {
            disc(&mut c, x, y, 2, rgb);
        }
    }
    RgbImage::from_raw(w, h, c.into_raw()).unwrap_or_else(|_| frame.rgb.clone())
}

/// An animated GIF of camera `frames`, `dt` seconds apart (at most 50 frames/s, which GIF
/// players honour), written to `path`.
pub fn write_gif(frames: &[RgbImage], dt: f64, path: &Path) -> anyhow::Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut enc = GifEncoder::new_with_speed(std::io::BufWriter::new(file), 10);
    enc.set_repeat(Repeat::Infinite)?;
    // Long episodes at high control rates: keep every k-th frame so the GIF plays in real time.
    let step = ((0.02 / dt).ceil() as usize).max(1);
    let delay_ms = (dt * step as f64 * 1000.0).round() as u32;
    for f in frames.iter().step_by(step) {
        let mut rgba = RgbaImage::new(f.width(), f.height());
        for (px, rgb) in rgba.pixels_mut().zip(f.as_slice().chunks_exact(3)) {
            *px = image::Rgba([rgb[0], rgb[1], rgb[2], 255]);
        }
        enc.encode_frame(Frame::from_parts(
            rgba,
            0,
            0,
            Delay::from_numer_denom_ms(delay_ms, 1),
        ))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn predicted_paths_are_drawn_where_they_project() {
        use nalgebra::{Point3, Vector3};
        use skil_core::types::{CameraExtrinsics, CameraIntrinsics, DepthImage};
        let target = Point3::new(0.5, 0.0, 0.0);
        let frame = CameraFrame {
            rgb: RgbImage::filled(32, 24, 0),
            depth: DepthImage::filled(32, 24, 1.0),
            segmentation: None,
            labels: None,
            segment_poses: None,
            intrinsics: CameraIntrinsics::from_fov_y(32, 24, 60.0),
            extrinsics: CameraExtrinsics::look_at(
                Point3::new(0.5, -0.5, 1.0),
                target,
                Vector3::z(),
            )
            .unwrap(),
            stamp: 0.0,
        };
        // A path ending at the point the camera looks at: its dot is at the image centre.
        let drawn = draw_paths(&frame, &[vec![[0.45, 0.0, 0.0], [0.5, 0.0, 0.0]]]);
        assert_eq!(drawn.rgb(Pixel::new(16, 12)), colour(0));
        assert_eq!(drawn.rgb(Pixel::new(0, 0)), [0, 0, 0]);
        // A point behind the camera draws nothing.
        let behind = draw_paths(&frame, &[vec![[0.5, -2.0, 3.0]]]);
        assert_eq!(behind, frame.rgb);
    }

    #[test]
    fn keypoints_outlines_and_views_land_where_asked() {
        let img = RgbImage::filled(10, 10, 100);
        let view = View::full(10, 10, 30);
        assert_eq!(view.scale, 3);
        let mut c = canvas(&img, view);
        assert_eq!((c.width(), c.height()), (30, 30));
        keypoints(&mut c, &[Pixel::new(2, 2)], view, false);
        assert_eq!(c.get_pixel(7, 7).0, colour(0));
        let mask = Mask::from_raw(10, 10, (0..100).map(|i| i % 10 >= 5).collect()).unwrap();
        mask_outline(&mut c, &mask, view, [1, 2, 3]);
        // The mask's left edge (column 5) is outlined, its inside (column 7) is not.
        assert_eq!(c.get_pixel(16, 20).0, [1, 2, 3]);
        assert_eq!(c.get_pixel(22, 20).0, [100, 100, 100]);
        let s = strip(&[c.clone(), c], 2);
        assert_eq!((s.width(), s.height()), (62, 30));
        assert!(png(&s).unwrap().starts_with(b"\x89PNG"));
        assert!(gif([s], 100).unwrap().starts_with(b"GIF89a"));

        // A zoomed view keeps the points inside and maps them by its origin and scale.
        let pts = [Pixel::new(100, 50), Pixel::new(110, 60)];
        let z = View::around(pts.iter().copied(), 224, 224, 448);
        assert!(z.w >= 24 && z.w == z.h && z.u0 + z.w <= 224 && z.v0 + z.h <= 224);
        for p in pts {
            let (x, y) = z.centre(p);
            assert!(x > 0 && y > 0 && x < (z.w * z.scale) as i64 && y < (z.h * z.scale) as i64);
        }
        assert_eq!(
            View::around(std::iter::empty(), 8, 8, 64),
            View::full(8, 8, 64)
        );
    }
}
