//! Inverse kinematics: k's Jacobian solver with joint limits, from the caller's seed first and then
//! from perturbed and finally random seeds when it does not converge.
//!
//! Restarts are drawn from a small seeded generator so a solve is reproducible: the same target,
//! seed and options give the same answer.

use nalgebra::Isometry3;

use skil_core::rng::SplitMix64;

use super::chain::KinChains;
use super::convert_k::{isometry_from_k, isometry_to_k};
use super::urdf::JointLimits;

/// Which parts of the target pose the solver must reach.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IkMode {
    /// Position and orientation of the TCP.
    #[default]
    Full,
    /// Position of the TCP only; orientation is free.
    Position,
}

/// Settings of one IK solve.
#[derive(Debug, Clone, PartialEq)]
pub struct IkOptions {
    /// Which constraints apply.
    pub mode: IkMode,
    /// Largest accepted TCP position error, metres.
    pub position_tolerance: f64,
    /// Largest accepted TCP orientation error, radians (ignored in [`IkMode::Position`]).
    pub angle_tolerance: f64,
    /// Jacobian iterations per attempt.
    pub iterations: usize,
    /// Attempts after the first one (from perturbed or random seeds).
    pub restarts: usize,
    /// Largest per-joint perturbation of the seed for the first eighth of the restarts, radians or
    /// metres (they keep the answer near the seed, i.e. near a moving robot's configuration); the
    /// other restarts draw uniformly within the joint limits.
    pub perturbation: f64,
    /// Seed of the restart generator.
    pub rng_seed: u64,
}

impl Default for IkOptions {
    /// 1 mm and 0.01 rad, 60 iterations per attempt, 48 restarts (measured by the
    /// `ik_convergence_rate` test on 10 000 random reachable poses per arm from random seeds:
    /// 2, 0 and 7 did not converge on the Panda, Sawyer and xArm6, 3.6–4.3 attempts on average;
    /// twice the restarts leave 0, 0 and 2).
    fn default() -> Self {
        Self {
            mode: IkMode::Full,
            position_tolerance: 1e-3,
            angle_tolerance: 1e-2,
            iterations: 60,
            restarts: 48,
            perturbation: 0.6,
            rng_seed: 0x5eed_1c0f_fee0,
        }
    }
}

/// A configuration that reaches the target within the tolerances.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Arm joint positions, within the joint limits.
    pub joints: Vec<f64>,
    /// Distance of the reached TCP position from the target, metres.
    pub position_error: f64,
    /// Angle between the reached and the target TCP orientation, radians.
    pub angle_error: f64,
    /// How many attempts it took (1 = the caller's seed converged).
    pub attempts: usize,
}

/// Why IK found no solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// An argument was malformed (wrong length, NaN).
    #[error(transparent)]
    Input(#[from] super::KinematicsError),
    /// No attempt came within the tolerances: the target is probably out of reach or needs a
    /// configuration outside the joint limits.
    #[error(
        "IK did not converge in {attempts} attempts: the closest was {best_position_error:.4} m \
         and {best_angle_error:.4} rad from the target (tolerances {position_tolerance} m, \
         {angle_tolerance} rad); the pose is probably out of reach or outside the joint limits"
    )]
    NotConverged {
        /// Attempts made.
        attempts: usize,
        /// Smallest position error of any attempt, metres.
        best_position_error: f64,
        /// Orientation error of that attempt, radians.
        best_angle_error: f64,
        /// The tolerance that was asked for, metres.
        position_tolerance: f64,
        /// The tolerance that was asked for, radians.
        angle_tolerance: f64,
    },
    /// The target lies farther from the base than any configuration puts the TCP, so no attempt
    /// was made.
    #[error(
        "the target is {} m from the base link `{base_link}`, beyond the arm's reach of {reach:.4} m \
         (the sum of its link offsets and prismatic travel): it is out of reach",
        metres(*distance)
    )]
    OutOfReach {
        /// Distance of the target position from the base link's origin, metres.
        distance: f64,
        /// The model's reach ([`super::RobotModel::reach`]), metres.
        reach: f64,
        /// The base link.
        base_link: String,
    },
}

/// A distance for a message: fixed point when it is of human size, else in exponent notation.
fn metres(x: f64) -> String {
    if x.abs() < 1e6 {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}

/// Finite bounds for drawing random seeds: continuous joints get ±π.
fn sample_bounds(l: &JointLimits) -> (f64, f64) {
    let lo = if l.lower.is_finite() {
        l.lower
    } else {
        -std::f64::consts::PI
    };
    let hi = if l.upper.is_finite() {
        l.upper
    } else {
        std::f64::consts::PI
    };
    (lo, hi)
}

/// Position and orientation error of `reached` against `target`.
pub(crate) fn pose_error(reached: &Isometry3<f64>, target: &Isometry3<f64>) -> (f64, f64) {
    let dp = (reached.translation.vector - target.translation.vector).norm();
    let da = reached.rotation.angle_to(&target.rotation);
    (dp, da)
}

/// Solves IK on `chains` (inputs already checked); `limits` are the arm joints' limits.
pub(crate) fn solve(
    chains: &mut KinChains,
    limits: &[JointLimits],
    target: &Isometry3<f64>,
    seed: &[f64],
    options: &IkOptions,
) -> Result<IkSolution, IkError> {
    use k::InverseKinematicsSolver;

    // k stops when both errors are below its tolerances; asking for half of ours leaves room for
    // the final check below, which measures with our own FK.
    let solver = k::JacobianIkSolver::new(
        0.5 * options.position_tolerance,
        0.5 * options.angle_tolerance,
        0.5,
        options.iterations.max(1),
    );
    let position_only = options.mode == IkMode::Position;
    let constraints = k::Constraints {
        rotation_x: !position_only,
        rotation_y: !position_only,
        rotation_z: !position_only,
        ..Default::default()
    };
    let target_k = isometry_to_k(target);
    let mut rng = SplitMix64::new(options.rng_seed);
    let mut best = (f64::INFINITY, f64::INFINITY);
    let attempts = options.restarts + 1;
    let perturbed_restarts = options.restarts.div_ceil(8);
    let mut start = vec![0.0; seed.len()];
    for attempt in 0..attempts {
        for (i, (s, l)) in start.iter_mut().zip(limits).enumerate() {
            let (lo, hi) = sample_bounds(l);
            *s = if attempt == 0 {
                seed[i]
            } else if attempt <= perturbed_restarts {
                // Grow the perturbation with the attempt so early restarts stay near the seed
                // (and so near the current configuration of a moving robot).
                let scale = options.perturbation * attempt as f64 / perturbed_restarts as f64;
                seed[i] + scale * rng.range(-1.0, 1.0)
            } else {
                rng.range(lo, hi)
            };
            *s = l.clamp(*s);
        }
        let arm = chains.arm();
        arm.set_joint_positions_unchecked(&start);
        // Errors (not converged, singular Jacobian) only end this attempt; k restores the start,
        // so the closest approach of a failed attempt comes from k's error.
        match solver.solve_with_constraints(arm, &target_k, &constraints) {
            Ok(()) => {}
            Err(k::Error::NotConvergedError {
                position_diff,
                rotation_diff,
                ..
            }) => {
                let (dp, da) = (position_diff.norm(), rotation_diff.norm());
                if dp + da < best.0 + best.1 {
                    best = (dp, da);
                }
                continue;
            }
            Err(_) => continue,
        }
        let q = arm.joint_positions();
        let reached = isometry_from_k(&arm.end_transform());
        let (dp, da) = pose_error(&reached, target);
        let da_checked = if position_only { 0.0 } else { da };
        let within_limits = q.iter().zip(limits).all(|(x, l)| l.contains(*x));
        if dp <= options.position_tolerance
            && da_checked <= options.angle_tolerance
            && within_limits
        {
            return Ok(IkSolution {
                joints: q,
                position_error: dp,
                angle_error: da,
                attempts: attempt + 1,
            });
        }
        if dp + da_checked < best.0 + best.1 {
            best = (dp, da_checked);
        }
    }
    Err(IkError::NotConverged {
        attempts,
        best_position_error: best.0,
        best_angle_error: best.1,
        position_tolerance: options.position_tolerance,
        angle_tolerance: options.angle_tolerance,
    })
}
