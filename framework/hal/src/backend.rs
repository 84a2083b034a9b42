//! [`KinematicBackend`]: the joint backend every HAL starts on, which applies each command
//! exactly (the joints are where they were told to be one tick later). skil-sim's
//! `SimJointBackend` drives the joints of its rapier physics behind the same
//! [`JointBackend`] trait, and a real robot's driver would be one more.

use skil_core::plugin::{JointBackend, PluginError, PluginResult};

/// A backend that applies targets exactly: after `write`, the positions are the targets and the
/// velocities are the change divided by the tick.
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicBackend {
    positions: Vec<f64>,
    velocities: Vec<f64>,
}

impl KinematicBackend {
    /// A backend at rest at `positions`.
    pub fn new(positions: Vec<f64>) -> Self {
        let velocities = vec![0.0; positions.len()];
        Self {
            positions,
            velocities,
        }
    }
}

impl JointBackend for KinematicBackend {
    fn name(&self) -> &str {
        "kinematic"
    }

    fn read(&mut self) -> PluginResult<(Vec<f64>, Vec<f64>)> {
        Ok((self.positions.clone(), self.velocities.clone()))
    }

    fn write(&mut self, targets: &[f64], dt: f64) -> PluginResult<()> {
        if targets.len() != self.positions.len() {
            return Err(PluginError::failed(
                "kinematic backend",
                format!(
                    "{} targets for {} joints",
                    targets.len(),
                    self.positions.len()
                ),
            ));
        }
        for ((p, v), t) in self
            .positions
            .iter_mut()
            .zip(&mut self.velocities)
            .zip(targets)
        {
            *v = if dt > 0.0 { (t - *p) / dt } else { 0.0 };
            *p = *t;
        }
        Ok(())
    }

    fn reset(&mut self, positions: &[f64]) -> PluginResult<()> {
        self.positions = positions.to_vec();
        self.velocities = vec![0.0; positions.len()];
        Ok(())
    }
}
