//! [`Tracks`]: 2-D point tracks through a video, what a point tracker returns.
//!
//! A track is one query point followed frame by frame: a sub-pixel position and whether the
//! tracker sees the point there. A point that is not seen (occluded, out of the image, lost)
//! keeps the tracker's best guess of its position, so that the caller decides what to do with it
//! (SKIL-H's trajectory labels keep the last visible position).

use super::{CameraFrame, FeatureMap, ShapeError};

/// The input of a point tracker: the frames of one video, oldest first, and, for trackers that
/// ask for them, the backbone's feature map of every frame.
#[derive(Debug, Clone, Copy)]
pub struct Video<'a> {
    /// The frames.
    pub frames: &'a [CameraFrame],
    /// One feature map per frame, when the tracker asked for them.
    pub features: Option<&'a [FeatureMap]>,
}

/// Where one tracked point is in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    /// Column, pixels (sub-pixel; 0 is the centre of the first column).
    pub u: f32,
    /// Row, pixels.
    pub v: f32,
    /// Whether the tracker sees the point at `(u, v)` in this frame.
    pub visible: bool,
}

impl TrackPoint {
    /// A point at `(u, v)`.
    pub fn new(u: f32, v: f32, visible: bool) -> Self {
        Self { u, v, visible }
    }

    /// Euclidean distance in pixels to `(u, v)`.
    pub fn distance_to(&self, u: f32, v: f32) -> f32 {
        (self.u - u).hypot(self.v - v)
    }
}

/// The tracks of `points` query points through `frames` frames, frame-major: frame 0 holds the
/// queries themselves.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Tracks {
    points: usize,
    values: Vec<TrackPoint>,
}

impl Tracks {
    /// Empty tracks of `points` points (no frame yet).
    pub fn new(points: usize) -> Self {
        Self {
            points,
            values: Vec::new(),
        }
    }

    /// Appends one frame; fails when it does not hold one entry per point.
    pub fn push_frame(&mut self, frame: Vec<TrackPoint>) -> Result<(), ShapeError> {
        if frame.len() != self.points {
            return Err(ShapeError::new(
                "track frame",
                format!("{} points", self.points),
                format!("{} points", frame.len()),
            ));
        }
        self.values.extend(frame);
        Ok(())
    }

    /// Number of tracked points.
    pub fn points(&self) -> usize {
        self.points
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.values.len().checked_div(self.points).unwrap_or(0)
    }

    /// Every point in frame `t`; panics when `t` is out of range.
    pub fn frame(&self, t: usize) -> &[TrackPoint] {
        &self.values[t * self.points..(t + 1) * self.points]
    }

    /// Point `i` in frame `t`; panics when either is out of range.
    pub fn get(&self, t: usize, i: usize) -> TrackPoint {
        assert!(i < self.points, "point {i} of {}", self.points);
        self.values[t * self.points + i]
    }

    /// Share of point-frames the tracker sees (1 for no points).
    pub fn visible_share(&self) -> f64 {
        if self.values.is_empty() {
            return 1.0;
        }
        self.values.iter().filter(|p| p.visible).count() as f64 / self.values.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_stored_in_order_and_checked_for_their_point_count() {
        let mut t = Tracks::new(2);
        assert_eq!(t.frames(), 0);
        t.push_frame(vec![TrackPoint::new(1.0, 2.0, true); 2])
            .unwrap();
        t.push_frame(vec![
            TrackPoint::new(3.0, 4.0, true),
            TrackPoint::new(5.0, 6.0, false),
        ])
        .unwrap();
        assert_eq!(t.frames(), 2);
        assert_eq!(t.get(1, 1), TrackPoint::new(5.0, 6.0, false));
        assert_eq!(t.frame(0)[1].u, 1.0);
        assert_eq!(t.visible_share(), 0.75);
        let err = t
            .push_frame(vec![TrackPoint::new(0.0, 0.0, true)])
            .unwrap_err();
        assert!(
            err.to_string().contains("expected 2 points, got 1"),
            "{err}"
        );
        assert_eq!(Tracks::new(0).frames(), 0);
        assert!((TrackPoint::new(0.0, 0.0, true).distance_to(3.0, 4.0) - 5.0).abs() < 1e-6);
    }
}
