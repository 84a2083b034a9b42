//! How a demonstrator moves: the same `[[expert.phase]]` program performed by another body.
//!
//! The robot expert moves at the phases' speeds, straight down onto its grasps, without pauses.
//! A human demonstrator ([`MotionStyle::human`]) does the same task differently — faster, from
//! the side, stopping briefly between steps — so that human videos are a different
//! embodiment's motion, not the robot's motion relabelled. Each episode draws its own style
//! from its seed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Human speeds relative to the phases' (people reach faster than the demonstrating robot).
const HUMAN_SPEED: (f64, f64) = (1.2, 1.7);
/// Sideways start of an approach, metres along the hand's x axis (so the open fingers, which
/// straddle the object along y, slide past it rather than over it), and the extra height.
const HUMAN_APPROACH_SIDE: (f64, f64) = (0.03, 0.07);
const HUMAN_APPROACH_UP: (f64, f64) = (0.0, 0.04);
/// Longest pause after a phase, control ticks.
const HUMAN_MAX_PAUSE: u32 = 6;
/// A `move_to` whose offset is at least this high above its frame is a hover before an
/// approach, the waypoint a human comes at from the side.
pub const HOVER_HEIGHT: f64 = 0.05;

/// The way one episode's demonstrator moves.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionStyle {
    /// Factor on every phase's speed.
    pub speed_scale: f64,
    /// Where hover waypoints taken with the hand open move to: metres along the hand's x axis
    /// (sideways to the grasp), and metres up.
    pub approach_side: f64,
    /// See `approach_side`.
    pub approach_up: f64,
    /// Ticks to stay still after each phase (by phase index; missing entries are 0).
    pub pauses: Vec<u32>,
}

impl Default for MotionStyle {
    /// The robot expert's: the phases as written.
    fn default() -> Self {
        Self {
            speed_scale: 1.0,
            approach_side: 0.0,
            approach_up: 0.0,
            pauses: Vec::new(),
        }
    }
}

impl MotionStyle {
    /// A human demonstrator's style for a program of `phases` phases, drawn from `seed`.
    pub fn human(phases: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let speed_scale = rng.random_range(HUMAN_SPEED.0..HUMAN_SPEED.1);
        let side = rng.random_range(HUMAN_APPROACH_SIDE.0..HUMAN_APPROACH_SIDE.1);
        let side = if rng.random::<bool>() { side } else { -side };
        let up = rng.random_range(HUMAN_APPROACH_UP.0..HUMAN_APPROACH_UP.1);
        let pauses = (0..phases)
            .map(|_| rng.random_range(0..=HUMAN_MAX_PAUSE))
            .collect();
        Self {
            speed_scale,
            approach_side: side,
            approach_up: up,
            pauses,
        }
    }

    /// The pause after phase `index`.
    pub fn pause_after(&self, index: usize) -> u32 {
        self.pauses.get(index).copied().unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn human_styles_are_drawn_per_seed_within_their_ranges() {
        let styles: Vec<MotionStyle> = (0..64).map(|s| MotionStyle::human(6, s)).collect();
        assert_eq!(
            styles[3],
            MotionStyle::human(6, 3),
            "a seed gives one style"
        );
        for s in &styles {
            assert!((HUMAN_SPEED.0..HUMAN_SPEED.1).contains(&s.speed_scale));
            let side = s.approach_side.abs();
            assert!((HUMAN_APPROACH_SIDE.0..HUMAN_APPROACH_SIDE.1).contains(&side));
            assert!((HUMAN_APPROACH_UP.0..HUMAN_APPROACH_UP.1).contains(&s.approach_up));
            assert_eq!(s.pauses.len(), 6);
            assert!(s.pauses.iter().all(|&p| p <= HUMAN_MAX_PAUSE));
            assert_eq!(s.pause_after(9), 0);
        }
        // Both sides, and pauses of several lengths, occur.
        assert!(styles.iter().any(|s| s.approach_side > 0.0));
        assert!(styles.iter().any(|s| s.approach_side < 0.0));
        let mut pauses: Vec<u32> = styles.iter().flat_map(|s| s.pauses.clone()).collect();
        pauses.sort_unstable();
        pauses.dedup();
        assert!(pauses.len() > 3, "{pauses:?}");
        // The robot's style is the program as written.
        let robot = MotionStyle::default();
        assert_eq!(
            (robot.speed_scale, robot.approach_side, robot.pause_after(0)),
            (1.0, 0.0, 0)
        );
    }
}
