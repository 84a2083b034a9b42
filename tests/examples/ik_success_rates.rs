//! IK success rate, attempts and time per solve over 1000 random reachable poses of each in-tree
//! arm, from random seeds (the figures behind `IkOptions::default`):
//!
//! `cargo run --release -p skil-tests --example ik_success_rates`
//!
//! `IK_IT` and `IK_RS` override the iterations per attempt and the restarts.

use std::f64::consts::PI;

use skil_core::rng::SplitMix64;
use skil_kinematics::{IkOptions, RobotModel};

/// A configuration at fractions `u` ∈ [0, 1] of each arm joint's range (continuous joints:
/// ±π), 2 % inside the limits: a target exactly on a limit is reachable but the solver's
/// clamping makes it needlessly slow to converge.
fn lerp_limits(m: &RobotModel, u: &[f64]) -> Vec<f64> {
    m.arm_limits()
        .iter()
        .zip(u)
        .map(|(l, t)| {
            let (lo, hi) = (l.lower.max(-PI), l.upper.min(PI));
            lo + (hi - lo) * (0.02 + 0.96 * t)
        })
        .collect()
}

fn env(key: &str, default: usize) -> Result<usize, String> {
    match std::env::var(key) {
        Ok(v) => v
            .parse()
            .map_err(|e| format!("{key}={v} is not a count: {e}")),
        Err(_) => Ok(default),
    }
}

fn main() -> Result<(), String> {
    let defaults = IkOptions::default();
    let opts = IkOptions {
        iterations: env("IK_IT", defaults.iterations)?,
        restarts: env("IK_RS", defaults.restarts)?,
        ..defaults
    };
    let models = [
        skil_robot_franka::model(),
        skil_robot_sawyer_sim::model(),
        skil_robot_allegro_sim::model(),
    ];
    for m in models {
        let m = m.map_err(|e| e.to_string())?;
        let mut rng = SplitMix64::new(99);
        let n = 1000;
        let (mut ok, mut attempts) = (0, 0);
        let start = std::time::Instant::now();
        for _ in 0..n {
            // Seven draws each whatever the arm (lerp_limits uses the first arm_dof), so the
            // poses are those of the figures quoted in IkOptions::default.
            let u: Vec<f64> = (0..7).map(|_| rng.unit()).collect();
            let v: Vec<f64> = (0..7).map(|_| rng.unit()).collect();
            let target = m
                .tcp_pose(&lerp_limits(&m, &u))
                .map_err(|e| e.to_string())?;
            if let Ok(sol) = m.solve_ik(&target, &lerp_limits(&m, &v), &opts) {
                ok += 1;
                attempts += sol.attempts;
            }
        }
        println!(
            "{}: {ok}/{n} converged ({:.1} %), mean attempts {:.2}, {:.2} ms per solve",
            m.name(),
            100.0 * ok as f64 / n as f64,
            attempts as f64 / ok.max(1) as f64,
            start.elapsed().as_secs_f64() * 1e3 / n as f64
        );
    }
    Ok(())
}
