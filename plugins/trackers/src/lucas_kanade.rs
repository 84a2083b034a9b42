//! `lucas-kanade`: pyramidal Lucas–Kanade (Bouguet's formulation) with a forward–backward check,
//! refined and re-anchored with the backbone's features.
//!
//! Frame to frame, each point's window is aligned by Gauss–Newton on the image brightness, from
//! the coarsest pyramid level to the finest, then tracked back; a point whose backward track
//! misses its start by more than `forward_backward` pixels is lost (Kalal et al., 2010). The
//! simulator's objects are flat-shaded, so many windows have no texture: there the solve is
//! singular, and a point is kept in place when its window has not changed (a still table or
//! mat) and lost when it has (something moved over it). An aligned window that differs from the
//! point's window in the previous frame by more than `max_change` is lost too: Lucas–Kanade
//! converged onto whatever covered the point.
//!
//! With the backbone's features (`features = true`, the default), every frame also checks that
//! the feature at the tracked position still resembles the query's (a point the gripper slid
//! over is followed by Lucas–Kanade onto the gripper; its features say otherwise), and a lost
//! point is looked for again: the best-matching patch of the frame for the query's feature, kept
//! only when it is a mutual match (the patch's own best match in the first frame is the query's
//! patch) and when the first frame's window, aligned there by Lucas–Kanade, looks as it did.

use skil_core::plugin::{
    ParamDoc, ParamReader, PluginContext, PluginError, PluginResult, PointTracker, Registry, kind,
};
use skil_core::types::{FeatureMap, Pixel, TrackPoint, Tracks, Video};

use crate::PREFIX;
use crate::gray::{Gray, Pyramid};

const NAME: &str = "lucas-kanade";

/// The settings of [`LucasKanade`].
#[derive(Debug, Clone, PartialEq)]
pub struct LucasKanadeConfig {
    /// Side of the square window, pixels (odd).
    pub window: usize,
    /// Pyramid levels (1 = the image alone).
    pub levels: usize,
    /// Gauss–Newton iterations per level at most.
    pub iterations: usize,
    /// An iteration moving less than this (pixels) ends a level.
    pub epsilon: f32,
    /// The largest forward–backward error of a kept point, pixels.
    pub forward_backward: f32,
    /// The smallest eigenvalue (per window pixel) of the window's gradient matrix that a solve
    /// needs; below it the window is textureless.
    pub min_eigen: f32,
    /// The largest mean absolute brightness change (intensities in `[0, 1]`) between a point's
    /// windows in consecutive frames: a larger change after an alignment means the window was
    /// aligned onto something else (what covered the point); a textureless window within it is
    /// kept in place.
    pub max_change: f32,
    /// Whether to check and re-anchor points with the backbone's features.
    pub features: bool,
    /// The smallest cosine similarity to the query's feature of a point the features keep or
    /// find again.
    pub similarity: f32,
}

impl Default for LucasKanadeConfig {
    fn default() -> Self {
        Self {
            window: 21,
            levels: 3,
            iterations: 30,
            epsilon: 0.01,
            forward_backward: 1.0,
            min_eigen: 1e-5,
            max_change: 0.06,
            features: true,
            similarity: 0.5,
        }
    }
}

/// The `lucas-kanade` point tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct LucasKanade {
    config: LucasKanadeConfig,
}

/// Why a window could not be aligned.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Failure {
    /// The window has too little texture for a solve.
    Textureless,
    /// The solve left the image or did not converge to a point inside it.
    Lost,
}

/// A point's window in a pyramid level: the samples and their gradients.
struct Template {
    values: Vec<f32>,
    dx: Vec<f32>,
    dy: Vec<f32>,
}

impl LucasKanade {
    /// A tracker with `config`.
    pub fn new(config: LucasKanadeConfig) -> Self {
        Self { config }
    }

    /// The settings.
    pub fn config(&self) -> &LucasKanadeConfig {
        &self.config
    }

    fn offsets(&self) -> impl Iterator<Item = (f32, f32)> + '_ {
        let r = (self.config.window / 2) as isize;
        (-r..=r).flat_map(move |y| (-r..=r).map(move |x| (x as f32, y as f32)))
    }

    fn template(&self, level: &crate::gray::Level, x: f32, y: f32) -> Template {
        let mut t = Template {
            values: Vec::new(),
            dx: Vec::new(),
            dy: Vec::new(),
        };
        for (ox, oy) in self.offsets() {
            t.values.push(level.image.sample(x + ox, y + oy));
            t.dx.push(level.dx.sample(x + ox, y + oy));
            t.dy.push(level.dy.sample(x + ox, y + oy));
        }
        t
    }

    /// Aligns the window of `from` around `p` in `to`, starting from the displacement `guess`;
    /// returns the point in `to`.
    fn align(
        &self,
        from: &Pyramid,
        to: &Pyramid,
        p: (f32, f32),
        guess: (f32, f32),
    ) -> Result<(f32, f32), Failure> {
        let levels = from.levels().len().min(to.levels().len());
        let top = levels - 1;
        let scale = 0.5f32.powi(top as i32);
        let mut g = (guess.0 * scale, guess.1 * scale);
        for l in (0..levels).rev() {
            let s = 0.5f32.powi(l as i32);
            let (px, py) = (p.0 * s, p.1 * s);
            let t = self.template(&from.levels()[l], px, py);
            let (mut gxx, mut gxy, mut gyy) = (0.0f32, 0.0f32, 0.0f32);
            for k in 0..t.values.len() {
                gxx += t.dx[k] * t.dx[k];
                gxy += t.dx[k] * t.dy[k];
                gyy += t.dy[k] * t.dy[k];
            }
            let n = t.values.len() as f32;
            let min_eigen =
                ((gxx + gyy) - ((gxx - gyy).powi(2) + 4.0 * gxy * gxy).sqrt()) / (2.0 * n);
            let det = gxx * gyy - gxy * gxy;
            if min_eigen < self.config.min_eigen || det <= f32::EPSILON {
                if l == 0 {
                    return Err(Failure::Textureless);
                }
                // A coarse level without texture passes its estimate on unchanged.
                g = (2.0 * g.0, 2.0 * g.1);
                continue;
            }
            let target = &to.levels()[l].image;
            let mut v = (0.0f32, 0.0f32);
            for _ in 0..self.config.iterations {
                let (mut bx, mut by) = (0.0f32, 0.0f32);
                for (k, (ox, oy)) in self.offsets().enumerate() {
                    let diff =
                        t.values[k] - target.sample(px + g.0 + v.0 + ox, py + g.1 + v.1 + oy);
                    bx += diff * t.dx[k];
                    by += diff * t.dy[k];
                }
                let dvx = (gyy * bx - gxy * by) / det;
                let dvy = (gxx * by - gxy * bx) / det;
                v = (v.0 + dvx, v.1 + dvy);
                if !v.0.is_finite() || !v.1.is_finite() {
                    return Err(Failure::Lost);
                }
                if dvx.hypot(dvy) < self.config.epsilon {
                    break;
                }
            }
            g = if l == 0 {
                (g.0 + v.0, g.1 + v.1)
            } else {
                (2.0 * (g.0 + v.0), 2.0 * (g.1 + v.1))
            };
        }
        let q = (p.0 + g.0, p.1 + g.1);
        if to.base().contains(q.0, q.1) {
            Ok(q)
        } else {
            Err(Failure::Lost)
        }
    }

    /// The mean absolute difference between the window of `a` around `p` and that of `b`
    /// around `q`.
    fn window_change(&self, a: &Gray, p: (f32, f32), b: &Gray, q: (f32, f32)) -> f32 {
        let (mut sum, mut n) = (0.0f32, 0usize);
        for (ox, oy) in self.offsets() {
            sum += (a.sample(p.0 + ox, p.1 + oy) - b.sample(q.0 + ox, q.1 + oy)).abs();
            n += 1;
        }
        sum / n as f32
    }

    /// One frame-to-frame step of a point at `p` in `from`: its position in `to`, or `None`
    /// when it is lost.
    fn step(&self, from: &Pyramid, to: &Pyramid, p: (f32, f32)) -> Option<(f32, f32)> {
        match self.align(from, to, p, (0.0, 0.0)) {
            Ok(q) => {
                let back = self.align(to, from, q, (p.0 - q.0, p.1 - q.1)).ok()?;
                let consistent = (back.0 - p.0).hypot(back.1 - p.1) <= self.config.forward_backward;
                let alike =
                    self.window_change(from.base(), p, to.base(), q) <= self.config.max_change;
                (consistent && alike).then_some(q)
            }
            Err(Failure::Textureless) => (self.window_change(from.base(), p, to.base(), p)
                <= self.config.max_change)
                .then_some(p),
            Err(Failure::Lost) => None,
        }
    }
}

/// A feature map with every cell scaled to unit length, for cosine similarities.
struct UnitFeatures<'a> {
    map: &'a FeatureMap,
    cells: Vec<f32>,
}

impl<'a> UnitFeatures<'a> {
    fn new(map: &'a FeatureMap) -> Self {
        let mut cells = map.as_slice().to_vec();
        for cell in cells.chunks_exact_mut(map.dim()) {
            normalise(cell);
        }
        Self { map, cells }
    }

    /// The unit feature at sub-pixel `(u, v)`.
    fn at(&self, u: f32, v: f32) -> Vec<f32> {
        let mut out = vec![0.0; self.map.dim()];
        self.map
            .sample_bilinear(f64::from(u), f64::from(v), &mut out);
        normalise(&mut out);
        out
    }

    /// The cell most similar to the unit vector `d`: its pixel centre and similarity.
    fn best(&self, d: &[f32]) -> ((f32, f32), f32) {
        let dim = self.map.dim();
        let (mut best, mut sim) = (0usize, f32::NEG_INFINITY);
        for (i, cell) in self.cells.chunks_exact(dim).enumerate() {
            let s = dot(cell, d);
            if s > sim {
                (best, sim) = (i, s);
            }
        }
        let (row, col) = (best / self.map.grid_w(), best % self.map.grid_w());
        (self.cell_centre(row, col), sim)
    }

    fn cell(&self, row: usize, col: usize) -> &[f32] {
        let dim = self.map.dim();
        let i = row * self.map.grid_w() + col;
        &self.cells[i * dim..(i + 1) * dim]
    }

    /// The image pixel at the centre of grid cell `(row, col)` (the inverse of
    /// [`FeatureMap::grid_coords`]).
    fn cell_centre(&self, row: usize, col: usize) -> (f32, f32) {
        let (w, h) = self.map.image_size();
        let sx = self.map.grid_w() as f32 / w as f32;
        let sy = self.map.grid_h() as f32 / h as f32;
        ((col as f32 + 0.5) / sx - 0.5, (row as f32 + 0.5) / sy - 0.5)
    }

    /// The size of one grid cell in image pixels (the larger side).
    fn cell_pixels(&self) -> f32 {
        let (w, h) = self.map.image_size();
        (w as f32 / self.map.grid_w() as f32).max(h as f32 / self.map.grid_h() as f32)
    }
}

fn normalise(v: &mut [f32]) {
    let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    if norm > 0.0 {
        v.iter_mut().for_each(|x| *x /= norm);
    }
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl PointTracker for LucasKanade {
    fn needs_features(&self) -> bool {
        self.config.features
    }

    fn track(&mut self, video: &Video<'_>, queries: &[Pixel]) -> PluginResult<Tracks> {
        let mut tracks = Tracks::new(queries.len());
        let Some(first) = video.frames.first() else {
            return Ok(tracks);
        };
        let features = match (self.config.features, video.features) {
            (false, _) => None,
            (true, Some(f)) if f.len() == video.frames.len() => Some(f),
            (true, Some(f)) => {
                return Err(PluginError::failed(
                    NAME,
                    format!(
                        "{} feature maps for a video of {} frames",
                        f.len(),
                        video.frames.len()
                    ),
                ));
            }
            (true, None) => {
                return Err(PluginError::failed(
                    NAME,
                    "`features = true` needs the backbone's feature map of every frame; the \
                     caller gave none (set `tracker.params.features = false` to track without)",
                ));
            }
        };
        let levels = self.config.levels;
        let pyramid = |frame: &skil_core::types::CameraFrame| {
            Pyramid::new(Gray::from_rgb(&frame.rgb), levels)
        };
        let first_pyramid = pyramid(first);
        let first_features = features.map(|f| UnitFeatures::new(&f[0]));
        let starts: Vec<(f32, f32)> = queries.iter().map(|q| (q.u as f32, q.v as f32)).collect();
        let query_features: Vec<Vec<f32>> = match &first_features {
            Some(f) => starts.iter().map(|&(u, v)| f.at(u, v)).collect(),
            None => Vec::new(),
        };
        let mut position = starts.clone();
        let mut alive = vec![true; queries.len()];
        tracks
            .push_frame(
                starts
                    .iter()
                    .map(|&(u, v)| TrackPoint::new(u, v, true))
                    .collect(),
            )
            .map_err(|e| PluginError::failed(NAME, e.to_string()))?;
        let mut previous = first_pyramid.clone();
        for t in 1..video.frames.len() {
            let current = pyramid(&video.frames[t]);
            let frame_features = features.map(|f| UnitFeatures::new(&f[t]));
            let mut row = Vec::with_capacity(queries.len());
            for i in 0..queries.len() {
                let mut found = if alive[i] {
                    self.step(&previous, &current, position[i])
                } else {
                    None
                };
                if let (Some(q), Some(f)) = (found, &frame_features)
                    && dot(&f.at(q.0, q.1), &query_features[i]) < self.config.similarity
                {
                    found = None;
                }
                if found.is_none() && !alive[i] {
                    // A lost point whose window looks as in the first frame again is back in
                    // place (the hand has moved off a still point).
                    let back = self.window_change(
                        first_pyramid.base(),
                        starts[i],
                        current.base(),
                        position[i],
                    ) <= self.config.max_change;
                    if back {
                        found = Some(position[i]);
                    }
                }
                if found.is_none()
                    && let (Some(f), Some(f0)) = (&frame_features, &first_features)
                {
                    found = self.reanchor(
                        f,
                        f0,
                        &query_features[i],
                        starts[i],
                        &first_pyramid,
                        &current,
                    );
                }
                alive[i] = found.is_some();
                if let Some(q) = found {
                    position[i] = q;
                }
                row.push(TrackPoint::new(position[i].0, position[i].1, alive[i]));
            }
            tracks
                .push_frame(row)
                .map_err(|e| PluginError::failed(NAME, e.to_string()))?;
            previous = current;
        }
        Ok(tracks)
    }
}

impl LucasKanade {
    /// Finds a lost point again by its feature: the frame's best patch for it, when that is a
    /// mutual match with the query's patch and the first frame's window aligns there and looks
    /// alike.
    fn reanchor(
        &self,
        frame: &UnitFeatures<'_>,
        first: &UnitFeatures<'_>,
        query_feature: &[f32],
        start: (f32, f32),
        first_pyramid: &Pyramid,
        current: &Pyramid,
    ) -> Option<(f32, f32)> {
        let (centre, sim) = frame.best(query_feature);
        if sim < self.config.similarity {
            return None;
        }
        let cell = frame.cell_pixels();
        let (gy, gx) = frame
            .map
            .grid_coords(f64::from(centre.0), f64::from(centre.1));
        let patch = frame.cell(gy.round() as usize, gx.round() as usize);
        let (back, _) = first.best(patch);
        if (back.0 - start.0).hypot(back.1 - start.1) > 1.5 * cell {
            return None;
        }
        // The patch is only where to look: the point is back when the first frame's window
        // aligns there and looks as it did then.
        let guess = (centre.0 - start.0, centre.1 - start.1);
        let q = self.align(first_pyramid, current, start, guess).ok()?;
        let near = (q.0 - centre.0).hypot(q.1 - centre.1) <= cell;
        let alike = self.window_change(first_pyramid.base(), start, current.base(), q)
            <= self.config.max_change;
        (near && alike).then_some(q)
    }
}

pub(crate) fn register(registry: &Registry) -> PluginResult<()> {
    let d = LucasKanadeConfig::default();
    registry.register::<kind::TrackerKind>(
        NAME,
        "pyramidal Lucas-Kanade with a forward-backward check, checked and re-anchored with the \
         backbone's features",
        vec![
            ParamDoc::new(
                "window",
                "odd integer ≥ 3",
                &d.window.to_string(),
                "window side, pixels",
            ),
            ParamDoc::new(
                "levels",
                "integer ≥ 1",
                &d.levels.to_string(),
                "pyramid levels",
            ),
            ParamDoc::new(
                "iterations",
                "integer ≥ 1",
                &d.iterations.to_string(),
                "Gauss-Newton iterations per level",
            ),
            ParamDoc::new(
                "forward_backward",
                "number > 0",
                &d.forward_backward.to_string(),
                "largest forward-backward error of a kept point, pixels",
            ),
            ParamDoc::new(
                "min_eigen",
                "number > 0",
                &d.min_eigen.to_string(),
                "smallest gradient-matrix eigenvalue per window pixel of a solvable window",
            ),
            ParamDoc::new(
                "max_change",
                "number ≥ 0",
                &d.max_change.to_string(),
                "largest mean brightness change (0-1) of a point's window between frames",
            ),
            ParamDoc::new(
                "features",
                "boolean",
                &d.features.to_string(),
                "check and re-anchor points with the backbone's features",
            ),
            ParamDoc::new(
                "similarity",
                "number in [-1, 1]",
                &d.similarity.to_string(),
                "smallest feature cosine similarity of a kept or re-anchored point",
            ),
        ],
        move |ctx: &PluginContext<'_>| {
            let mut p = ParamReader::new(ctx, PREFIX);
            let window = p.usize("window", d.window)?;
            if window < 3 || window.is_multiple_of(2) {
                return Err(p.invalid("window", "expected an odd integer ≥ 3"));
            }
            let levels = p.usize("levels", d.levels)?;
            let iterations = p.usize("iterations", d.iterations)?;
            if levels == 0 || iterations == 0 {
                return Err(p.invalid(
                    if levels == 0 { "levels" } else { "iterations" },
                    "expected an integer ≥ 1",
                ));
            }
            let positive = |p: &mut ParamReader<'_>, key: &'static str, default: f32| {
                let v = p.f64(key, f64::from(default))? as f32;
                if v > 0.0 {
                    Ok(v)
                } else {
                    Err(p.invalid(key, "expected a number > 0"))
                }
            };
            let forward_backward = positive(&mut p, "forward_backward", d.forward_backward)?;
            let min_eigen = positive(&mut p, "min_eigen", d.min_eigen)?;
            let max_change = p.f64("max_change", f64::from(d.max_change))? as f32;
            if max_change < 0.0 {
                return Err(p.invalid("max_change", "expected a number ≥ 0"));
            }
            let features = p.bool("features", d.features)?;
            let similarity = p.f64("similarity", f64::from(d.similarity))? as f32;
            if !(-1.0..=1.0).contains(&similarity) {
                return Err(p.invalid("similarity", "expected a number in [-1, 1]"));
            }
            p.finish()?;
            Ok(Box::new(LucasKanade::new(LucasKanadeConfig {
                window,
                levels,
                iterations,
                epsilon: d.epsilon,
                forward_backward,
                min_eigen,
                max_change,
                features,
                similarity,
            })))
        },
    )
}
