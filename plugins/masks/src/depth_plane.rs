//! `depth-plane`: objects are whatever stands on the table. Fit the dominant plane of the
//! back-projected depth with RANSAC, keep the pixels more than a threshold above it (on the
//! camera's side), and keep the largest connected components of those.

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skil_core::plugin::{
    MaskSource, ParamDoc, ParamReader, PluginError, PluginResult, Registry, kind,
};
use skil_core::types::{CameraFrame, Mask, Pixel};

use crate::PREFIX;

const NAME: &str = "depth-plane";

/// A plane `n · p + d = 0` in the camera frame, `n` a unit normal oriented towards the camera
/// (the camera origin has signed distance `d > 0`), so "above the table" is a positive distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3<f64>,
    /// Offset: signed distance of the camera origin.
    pub offset: f64,
}

impl Plane {
    /// Signed distance of `p` (metres), positive on the camera's side.
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        self.normal.dot(&p.coords) + self.offset
    }

    /// The plane through three points, `None` when they are (nearly) collinear.
    fn through(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> Option<Self> {
        let n = (b - a).cross(&(c - a)).try_normalize(1e-12)?;
        Some(Self::oriented(n, -n.dot(&a.coords)))
    }

    /// Flips the plane if needed so the camera origin is on its positive side.
    fn oriented(normal: Vector3<f64>, offset: f64) -> Self {
        if offset < 0.0 {
            Self {
                normal: -normal,
                offset: -offset,
            }
        } else {
            Self { normal, offset }
        }
    }

    /// Least-squares plane through `points`: through their centroid, normal along the covariance's
    /// smallest eigenvector. `None` for fewer than three points.
    fn fit(points: &[Point3<f64>]) -> Option<Self> {
        if points.len() < 3 {
            return None;
        }
        let c = points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / points.len() as f64;
        let cov = points.iter().fold(Matrix3::zeros(), |acc, p| {
            let e = p.coords - c;
            acc + e * e.transpose()
        });
        let eig = SymmetricEigen::new(cov);
        let k = eig.eigenvalues.imin();
        let n = eig
            .eigenvectors
            .column(k)
            .into_owned()
            .try_normalize(1e-12)?;
        Some(Self::oriented(n, -n.dot(&c)))
    }
}

/// RANSAC table-plane segmentation of a depth image.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthPlane {
    /// Points more than this above the plane are objects, metres.
    pub threshold: f64,
    /// Points within this of a candidate plane are its inliers, metres.
    pub inlier_distance: f64,
    /// RANSAC hypotheses.
    pub iterations: usize,
    /// How many of the largest connected components to keep.
    pub components: usize,
    /// Components smaller than this (pixels) are dropped as noise.
    pub min_component_pixels: usize,
    /// Use every `sample_stride`-th pixel along rows and columns for the plane fit.
    pub sample_stride: u32,
    /// Depths beyond this are ignored, metres.
    pub max_depth: f64,
    /// Seed of the RANSAC sampling.
    pub seed: u64,
}

impl Default for DepthPlane {
    fn default() -> Self {
        Self {
            threshold: 0.01,
            inlier_distance: 0.005,
            iterations: 200,
            components: 1,
            min_component_pixels: 20,
            sample_stride: 2,
            max_depth: f64::INFINITY,
            seed: 0,
        }
    }
}

pub(crate) fn register(registry: &Registry) -> PluginResult<()> {
    registry.register::<kind::Mask>(
        NAME,
        "RANSAC table plane on the depth image; the largest components above it",
        vec![
            ParamDoc::new(
                "threshold",
                "float > 0, metres",
                "0.01",
                "height above the plane that counts as object",
            ),
            ParamDoc::new(
                "inlier_distance",
                "float > 0, metres",
                "0.005",
                "RANSAC inlier band around a plane",
            ),
            ParamDoc::new("iterations", "integer ≥ 1", "200", "RANSAC hypotheses"),
            ParamDoc::new(
                "components",
                "integer ≥ 1",
                "1",
                "largest connected components to keep",
            ),
            ParamDoc::new(
                "min_component_pixels",
                "integer ≥ 1",
                "20",
                "smaller components are dropped",
            ),
            ParamDoc::new(
                "sample_stride",
                "integer ≥ 1",
                "2",
                "pixel stride of the points used for the fit",
            ),
            ParamDoc::new(
                "max_depth",
                "float > 0, metres",
                "inf",
                "depths beyond are ignored",
            ),
            ParamDoc::new("seed", "integer ≥ 0", "0", "seed of the RANSAC sampling"),
        ],
        |params| {
            let mut p = ParamReader::new(params, PREFIX);
            let d = DepthPlane::default();
            let positive = |p: &ParamReader<'_>, key: &str, x: f64| {
                if x.is_finite() && x > 0.0 {
                    Ok(x)
                } else {
                    Err(p.invalid(key, format!("must be a number > 0, got {x}")))
                }
            };
            let at_least_one = |p: &ParamReader<'_>, key: &str, n: usize| {
                if n >= 1 {
                    Ok(n)
                } else {
                    Err(p.invalid(key, "must be ≥ 1"))
                }
            };
            let threshold = p.f64("threshold", d.threshold)?;
            let threshold = positive(&p, "threshold", threshold)?;
            let inlier = p.f64("inlier_distance", d.inlier_distance)?;
            let inlier_distance = positive(&p, "inlier_distance", inlier)?;
            let n = p.usize("iterations", d.iterations)?;
            let iterations = at_least_one(&p, "iterations", n)?;
            let n = p.usize("components", d.components)?;
            let components = at_least_one(&p, "components", n)?;
            let n = p.usize("min_component_pixels", d.min_component_pixels)?;
            let min_component_pixels = at_least_one(&p, "min_component_pixels", n)?;
            let n = p.usize("sample_stride", d.sample_stride as usize)?;
            let sample_stride = u32::try_from(at_least_one(&p, "sample_stride", n)?)
                .map_err(|_| p.invalid("sample_stride", format!("too large: {n}")))?;
            let max_depth = match p.f64_opt("max_depth")? {
                None => f64::INFINITY,
                Some(x) => positive(&p, "max_depth", x)?,
            };
            let seed = p.usize("seed", 0)? as u64;
            p.finish()?;
            Ok(Box::new(DepthPlane {
                threshold,
                inlier_distance,
                iterations,
                components,
                min_component_pixels,
                sample_stride,
                max_depth,
                seed,
            }))
        },
    )
}

impl DepthPlane {
    /// The camera-frame point of every pixel with a valid depth (`None` for holes).
    fn points(&self, frame: &CameraFrame) -> Vec<Option<Point3<f64>>> {
        let (w, h) = (frame.depth.width(), frame.depth.height());
        (0..h)
            .flat_map(|v| (0..w).map(move |u| Pixel::new(u, v)))
            .map(|p| {
                let z = frame.depth.depth(p)? as f64;
                (z <= self.max_depth).then(|| frame.intrinsics.back_project(p, z))
            })
            .collect()
    }

    /// The dominant plane of `points` by RANSAC, refined by least squares on its inliers.
    pub fn fit_plane(&self, points: &[Point3<f64>]) -> Option<Plane> {
        if points.len() < 3 {
            return None;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let inliers = |pl: &Plane| {
            points
                .iter()
                .filter(|p| pl.distance(p).abs() <= self.inlier_distance)
                .count()
        };
        let mut best: Option<(usize, Plane)> = None;
        for _ in 0..self.iterations {
            let i = rng.random_range(0..points.len());
            let j = rng.random_range(0..points.len());
            let k = rng.random_range(0..points.len());
            if i == j || j == k || i == k {
                continue;
            }
            let Some(pl) = Plane::through(&points[i], &points[j], &points[k]) else {
                continue;
            };
            let n = inliers(&pl);
            if best.is_none_or(|(b, _)| n > b) {
                best = Some((n, pl));
            }
        }
        let (_, rough) = best?;
        let support: Vec<Point3<f64>> = points
            .iter()
            .filter(|p| rough.distance(p).abs() <= self.inlier_distance)
            .copied()
            .collect();
        Plane::fit(&support).or(Some(rough))
    }
}

impl MaskSource for DepthPlane {
    fn mask(&mut self, frame: &CameraFrame) -> PluginResult<Mask> {
        frame.check()?;
        let (w, h) = (frame.depth.width() as usize, frame.depth.height() as usize);
        let points = self.points(frame);
        let st = self.sample_stride as usize;
        let samples: Vec<Point3<f64>> = points
            .iter()
            .enumerate()
            .filter(|(i, _)| (i % w) % st == 0 && (i / w) % st == 0)
            .filter_map(|(_, p)| *p)
            .collect();
        let plane = self.fit_plane(&samples).ok_or_else(|| {
            PluginError::failed(
                NAME,
                format!(
                    "cannot fit a table plane: {} valid depth samples (of {} pixels at stride \
                     {st}) — is the depth image empty or beyond max_depth?",
                    samples.len(),
                    w * h
                ),
            )
        })?;
        let above: Vec<bool> = points
            .iter()
            .map(|p| p.is_some_and(|p| plane.distance(&p) > self.threshold))
            .collect();
        let mut comps = components(&above, w, h);
        comps.retain(|c| c.len() >= self.min_component_pixels);
        // Largest first; equal sizes keep their scan order (sort is stable).
        comps.sort_by_key(|c| std::cmp::Reverse(c.len()));
        if comps.is_empty() {
            return Err(PluginError::failed(
                NAME,
                format!(
                    "no connected region of ≥ {} pixels lies more than {} m above the table plane \
                     ({} pixels above it in all)",
                    self.min_component_pixels,
                    self.threshold,
                    above.iter().filter(|&&b| b).count()
                ),
            ));
        }
        let mut data = vec![false; w * h];
        for c in comps.iter().take(self.components) {
            for &i in c {
                data[i] = true;
            }
        }
        Ok(Mask::from_raw(w as u32, h as u32, data)?)
    }
}

/// 4-connected components of the set pixels, each as its pixel indices, in scan order of their
/// first pixel.
fn components(set: &[bool], w: usize, h: usize) -> Vec<Vec<usize>> {
    let mut label = vec![false; set.len()];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    for start in 0..set.len() {
        if !set[start] || label[start] {
            continue;
        }
        label[start] = true;
        stack.push(start);
        let mut comp = Vec::new();
        while let Some(i) = stack.pop() {
            comp.push(i);
            let (u, v) = (i % w, i / w);
            let mut visit = |j: usize| {
                if set[j] && !label[j] {
                    label[j] = true;
                    stack.push(j);
                }
            };
            if u > 0 {
                visit(i - 1);
            }
            if u + 1 < w {
                visit(i + 1);
            }
            if v > 0 {
                visit(i - w);
            }
            if v + 1 < h {
                visit(i + w);
            }
        }
        out.push(comp);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use skil_core::types::{CameraExtrinsics, CameraIntrinsics, DepthImage, RgbImage};

    /// An axis-aligned box in the base frame.
    struct Aabb {
        min: Vector3<f64>,
        max: Vector3<f64>,
    }

    /// Entry distance of the ray `o + t·d` into the box (slab method), if it hits.
    fn hit_box(o: &Vector3<f64>, d: &Vector3<f64>, b: &Aabb) -> Option<f64> {
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        for k in 0..3 {
            if d[k].abs() < 1e-15 {
                if o[k] < b.min[k] || o[k] > b.max[k] {
                    return None;
                }
                continue;
            }
            let (a, c) = ((b.min[k] - o[k]) / d[k], (b.max[k] - o[k]) / d[k]);
            t0 = t0.max(a.min(c));
            t1 = t1.min(a.max(c));
        }
        (t0 <= t1).then_some(t0)
    }

    /// Ray-casts a 96×72 depth image of the table plane z = 0 with `boxes` standing on it, from a
    /// camera 0.6 m back and 0.6 m up looking at the origin (45° down). Returns the frame and, per
    /// pixel, the base-frame height of the surface it sees (None for misses).
    fn render(boxes: &[Aabb]) -> (CameraFrame, Vec<Option<f64>>) {
        let (w, h) = (96u32, 72u32);
        let intrinsics = CameraIntrinsics::from_fov_y(w, h, 50.0);
        let extrinsics =
            CameraExtrinsics::look_at(Point3::new(0.0, -0.6, 0.6), Point3::origin(), Vector3::z())
                .unwrap();
        let iso = extrinsics.camera_to_base;
        let mut depth = Vec::new();
        let mut height = Vec::new();
        for v in 0..h {
            for u in 0..w {
                // Camera-frame ray with unit z, so the hit distance t is the depth.
                let dc = Vector3::new(
                    (u as f64 - intrinsics.cx) / intrinsics.fx,
                    (v as f64 - intrinsics.cy) / intrinsics.fy,
                    1.0,
                );
                let (o, d) = (iso.translation.vector, iso.rotation * dc);
                let mut t = if d.z < 0.0 { -o.z / d.z } else { f64::INFINITY };
                for b in boxes {
                    if let Some(tb) = hit_box(&o, &d, b) {
                        t = t.min(tb);
                    }
                }
                if t.is_finite() {
                    depth.push(t as f32);
                    height.push(Some((o + t * d).z));
                } else {
                    depth.push(0.0);
                    height.push(None);
                }
            }
        }
        let frame = CameraFrame {
            rgb: RgbImage::filled(w, h, 0),
            depth: DepthImage::from_raw(w, h, depth).unwrap(),
            segmentation: None,
            labels: None,
            segment_poses: None,
            intrinsics,
            extrinsics,
            stamp: 0.0,
        };
        (frame, height)
    }

    fn cube(x: f64, y: f64, half: f64, height: f64) -> Aabb {
        Aabb {
            min: Vector3::new(x - half, y - half, 0.0),
            max: Vector3::new(x + half, y + half, height),
        }
    }

    #[test]
    fn a_box_on_a_plane_is_selected_and_the_table_is_not() {
        let (mut frame, height) = render(&[cube(0.0, 0.0, 0.05, 0.1)]);
        // A few depth holes on the table and on the box must stay unselected.
        let holes = [5 * 96 + 5, 36 * 96 + 48, 60 * 96 + 10];
        for &i in &holes {
            frame.depth.as_mut_slice()[i] = if i % 2 == 0 { 0.0 } else { f32::NAN };
        }
        let mut src = DepthPlane::default();
        let m = src.mask(&frame).unwrap();
        let mut wrong = 0;
        for (i, (&sel, hz)) in m.as_slice().iter().zip(&height).enumerate() {
            let want = !holes.contains(&i) && hz.is_some_and(|z| z > src.threshold);
            // Pixels seeing the box within 1 mm of the threshold height may go either way.
            let ambiguous = hz.is_some_and(|z| (z - src.threshold).abs() < 1e-3);
            if sel != want && !ambiguous {
                wrong += 1;
            }
        }
        assert_eq!(wrong, 0);
        assert!(m.count() > 100, "box covers {} pixels", m.count());
        // The fitted plane is the table: normal ⟂ table, camera 0.6 m above it.
        let pts: Vec<_> = src.points(&frame).into_iter().flatten().collect();
        let plane = src.fit_plane(&pts).unwrap();
        let up_cam = frame.extrinsics.camera_to_base.rotation.inverse() * Vector3::z();
        assert!((plane.normal - up_cam).norm() < 1e-6, "{:?}", plane.normal);
        assert!((plane.offset - 0.6).abs() < 1e-6, "{}", plane.offset);
    }

    #[test]
    fn only_the_largest_components_are_kept() {
        let big = cube(-0.08, 0.0, 0.05, 0.1);
        let small = cube(0.12, 0.0, 0.02, 0.05);
        let (frame, height) = render(&[big, small]);
        let region = |i: usize| {
            // Which box a pixel sees, by its column (the boxes are far apart left and right).
            height[i]
                .is_some_and(|z| z > 0.011)
                .then_some(if i % 96 < 51 { 0 } else { 1 })
        };
        let one = DepthPlane::default().mask(&frame).unwrap();
        let two = DepthPlane {
            components: 2,
            ..DepthPlane::default()
        }
        .mask(&frame)
        .unwrap();
        let count = |m: &Mask, r: usize| {
            m.as_slice()
                .iter()
                .enumerate()
                .filter(|(i, s)| **s && region(*i) == Some(r))
                .count()
        };
        assert!(count(&one, 0) > 100 && count(&one, 1) == 0);
        assert!(count(&two, 0) > 100 && count(&two, 1) > 10);
        assert_eq!(count(&two, 0), count(&one, 0));
    }

    #[test]
    fn nothing_to_fit_or_nothing_above_is_an_error() {
        let (mut frame, _) = render(&[]);
        let e = DepthPlane::default().mask(&frame).unwrap_err().to_string();
        assert!(
            e.contains("no connected region") && e.contains("0.01 m"),
            "{e}"
        );
        frame.depth.as_mut_slice().fill(0.0);
        let e = DepthPlane::default().mask(&frame).unwrap_err().to_string();
        assert!(e.contains("cannot fit a table plane"), "{e}");
    }

    #[test]
    fn bad_params_name_the_key() {
        let r = Registry::new();
        register(&r).unwrap();
        for (toml, key) in [
            ("threshold = 0", "threshold"),
            ("components = 0", "components"),
            ("iterations = -1", "iterations"),
            ("max_depth = -1.0", "max_depth"),
            ("thresold = 0.1", "thresold"),
        ] {
            let e = r
                .create::<kind::Mask>(NAME, &toml.parse().unwrap())
                .err()
                .unwrap()
                .to_string();
            assert!(e.contains(&format!("keypoints.mask.{key}")), "{toml}: {e}");
        }
    }
}
