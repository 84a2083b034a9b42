//! 3D positions of matched keypoints from depth, with hole filling, and the descriptors
//! `χ_i = [s_i, p_i]`.

use nalgebra::Point3;

use super::{KeypointError, Matches};
use skil_core::types::{CameraFrame, DescriptorFrame, Pixel, ShapeError};
use skil_runtime::Metrics;

/// How depth is read at a matched pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthConfig {
    /// Half-size of the square window whose valid depths fill a hole: radius 2 is a 5×5 window.
    pub window_radius: u32,
    /// Depths beyond this (metres) count as holes: a far return behind the workspace is more
    /// likely a miss than the keypoint.
    pub max_depth: f32,
}

impl Default for DepthConfig {
    fn default() -> Self {
        Self {
            window_radius: 2,
            max_depth: f32::INFINITY,
        }
    }
}

/// Where a keypoint's 3D position came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DepthSource {
    /// The depth at the matched pixel itself.
    Measured,
    /// The median of the valid depths in the window around the matched pixel.
    WindowMedian,
    /// The keypoint's position in the previous frame (no valid depth in the window).
    Previous,
    /// No valid depth in the window and no previous position (first frame of an episode): the
    /// median of the valid depths in the smallest larger window (doubling) that has any.
    Widened,
    /// The simulator's true position of the point ([`crate::GroundTruthAnchors`]); depth is not
    /// read.
    GroundTruth,
}

/// How many keypoints needed each hole-filling fallback.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DepthEvents {
    /// Filled from the window median.
    pub window_median: u64,
    /// Fell back to the previous position.
    pub previous: u64,
    /// Fell back to a widened window.
    pub widened: u64,
}

impl DepthEvents {
    /// Metrics counter of [`DepthEvents::window_median`].
    pub const WINDOW_MEDIAN: &'static str = "keypoints.depth_hole.window_median";
    /// Metrics counter of [`DepthEvents::previous`].
    pub const PREVIOUS: &'static str = "keypoints.depth_hole.previous";
    /// Metrics counter of [`DepthEvents::widened`].
    pub const WIDENED: &'static str = "keypoints.depth_hole.widened";

    /// All events.
    pub fn total(&self) -> u64 {
        self.window_median + self.previous + self.widened
    }

    /// Adds `other`'s counts to these.
    pub fn add(&mut self, other: &DepthEvents) {
        self.window_median += other.window_median;
        self.previous += other.previous;
        self.widened += other.widened;
    }

    /// Adds these events to the runtime's counters ([`DepthEvents::WINDOW_MEDIAN`], …).
    pub fn record(&self, metrics: &mut Metrics) {
        for (name, k) in [
            (Self::WINDOW_MEDIAN, self.window_median),
            (Self::PREVIOUS, self.previous),
            (Self::WIDENED, self.widened),
        ] {
            metrics.add(name, k);
        }
    }

    fn note(&mut self, source: DepthSource) {
        match source {
            DepthSource::Measured | DepthSource::GroundTruth => {}
            DepthSource::WindowMedian => self.window_median += 1,
            DepthSource::Previous => self.previous += 1,
            DepthSource::Widened => self.widened += 1,
        }
    }
}

/// The descriptors of one frame and how their positions were obtained.
#[derive(Debug, Clone, PartialEq)]
pub struct Described {
    /// `χ_i = [s_i, p_i]` for every keypoint, `N × (N + 3)`.
    pub descriptors: DescriptorFrame,
    /// `p_i` in the robot base frame, metres.
    pub positions: Vec<Point3<f64>>,
    /// Where each position came from.
    pub sources: Vec<DepthSource>,
    /// The hole-filling events of this frame.
    pub events: DepthEvents,
}

/// Turns matches into descriptors. Keeps each keypoint's previous position, the second fallback
/// for depth holes.
#[derive(Debug, Clone, Default)]
pub struct Describer {
    config: DepthConfig,
    previous: Option<Vec<Point3<f64>>>,
    last_stamp: Option<f64>,
}

impl Describer {
    /// A describer with no previous positions.
    pub fn new(config: DepthConfig) -> Self {
        Self {
            config,
            previous: None,
            last_stamp: None,
        }
    }

    /// The depth settings.
    pub fn config(&self) -> DepthConfig {
        self.config
    }

    /// Forgets the previous positions (a new episode: last episode's positions say nothing about
    /// this one's).
    pub fn reset(&mut self) {
        self.previous = None;
        self.last_stamp = None;
    }

    /// The positions of the last described frame.
    pub fn previous_positions(&self) -> Option<&[Point3<f64>]> {
        self.previous.as_deref()
    }

    /// The descriptors of `frame` for `matches` (made on this frame's features).
    ///
    /// A frame whose stamp is earlier than the last one starts a new episode (stamps count from
    /// each episode's start), so the previous positions are forgotten first.
    pub fn describe(
        &mut self,
        frame: &CameraFrame,
        matches: &Matches,
    ) -> Result<Described, KeypointError> {
        self.describe_with(frame, matches, |d, i, p| d.position(frame, i, p))
    }

    /// The descriptors of `frame` for keypoints whose pixels and similarities are `matches` and
    /// whose true base-frame positions are `positions` (ground truth: depth is not read).
    pub fn describe_at(
        &mut self,
        frame: &CameraFrame,
        matches: &Matches,
        positions: &[Point3<f64>],
    ) -> Result<Described, KeypointError> {
        if positions.len() != matches.count() {
            return Err(ShapeError::new(
                "ground-truth keypoint positions",
                format!("{} (one per match)", matches.count()),
                positions.len(),
            )
            .into());
        }
        self.describe_with(frame, matches, |_, i, _| {
            Ok((positions[i], DepthSource::GroundTruth))
        })
    }

    fn describe_with(
        &mut self,
        frame: &CameraFrame,
        matches: &Matches,
        position: impl Fn(&Self, usize, Pixel) -> Result<(Point3<f64>, DepthSource), KeypointError>,
    ) -> Result<Described, KeypointError> {
        frame.check()?;
        let size = (frame.intrinsics.width, frame.intrinsics.height);
        if matches.image_size() != size {
            return Err(ShapeError::new(
                "matched image size",
                format!("{}×{} (the camera frame's)", size.0, size.1),
                format!("{}×{}", matches.image_size().0, matches.image_size().1),
            )
            .into());
        }
        if self.last_stamp.is_some_and(|t| frame.stamp < t) {
            self.previous = None;
        }
        self.last_stamp = Some(frame.stamp);
        let n = matches.count();
        if self.previous.as_ref().is_some_and(|p| p.len() != n) {
            self.previous = None;
        }

        let mut positions = Vec::with_capacity(n);
        let mut sources = Vec::with_capacity(n);
        let mut events = DepthEvents::default();
        let mut data = Vec::with_capacity(n * (n + 3));
        for (i, &p) in matches.pixels().iter().enumerate() {
            let (pos, source) = position(self, i, p)?;
            events.note(source);
            data.extend_from_slice(matches.similarity(i));
            data.extend(pos.coords.iter().map(|&c| c as f32));
            positions.push(pos);
            sources.push(source);
        }
        self.previous = Some(positions.clone());
        Ok(Described {
            descriptors: DescriptorFrame::from_raw(n, data)?,
            positions,
            sources,
            events,
        })
    }

    /// The base-frame position of keypoint `i` matched at `p`, by the fallback chain.
    fn position(
        &self,
        frame: &CameraFrame,
        i: usize,
        p: Pixel,
    ) -> Result<(Point3<f64>, DepthSource), KeypointError> {
        let at_depth = |z: f32| {
            frame
                .extrinsics
                .camera_to_base
                .transform_point(&frame.intrinsics.back_project(p, z as f64))
        };
        let r = self.config.window_radius;
        if let Some(z) = self.valid(frame, p) {
            return Ok((at_depth(z), DepthSource::Measured));
        }
        if let Some(z) = self.window_median(frame, p, r) {
            return Ok((at_depth(z), DepthSource::WindowMedian));
        }
        if let Some(prev) = &self.previous {
            return Ok((prev[i], DepthSource::Previous));
        }
        let limit = frame.depth.width().max(frame.depth.height());
        let mut radius = r.max(1);
        while radius < limit {
            radius = radius.saturating_mul(2);
            if let Some(z) = self.window_median(frame, p, radius) {
                return Ok((at_depth(z), DepthSource::Widened));
            }
        }
        Err(KeypointError::NoDepth {
            index: i,
            u: p.u,
            v: p.v,
            max_depth: self.config.max_depth,
        })
    }

    fn valid(&self, frame: &CameraFrame, p: Pixel) -> Option<f32> {
        frame.depth.depth(p).filter(|&z| z <= self.config.max_depth)
    }

    /// Median of the valid depths in the `(2r + 1)²` window around `p` (mean of the two middle
    /// values for an even count).
    fn window_median(&self, frame: &CameraFrame, p: Pixel, r: u32) -> Option<f32> {
        let (w, h) = (frame.depth.width(), frame.depth.height());
        let mut zs: Vec<f32> = Vec::new();
        for v in p.v.saturating_sub(r)..=(p.v.saturating_add(r)).min(h - 1) {
            for u in p.u.saturating_sub(r)..=(p.u.saturating_add(r)).min(w - 1) {
                zs.extend(self.valid(frame, Pixel::new(u, v)));
            }
        }
        if zs.is_empty() {
            return None;
        }
        zs.sort_unstable_by(f32::total_cmp);
        let m = zs.len() / 2;
        Some(if zs.len() % 2 == 1 {
            zs[m]
        } else {
            0.5 * (zs[m - 1] + zs[m])
        })
    }
}
