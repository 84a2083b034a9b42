//! SKIL-H's configuration: SKIL's (keypoints, state, action, horizons, widths, diffusion
//! settings), which both modules share, and the trajectory horizon H_p of the trajectory
//! prediction module.

use serde::{Deserialize, Serialize};
use skil_core::spec::PolicySection;
use skil_nn::{ConditionalUnet1DConfig, KeypointEncoderConfig};
use skil_policy_skil::{PolicyError, SkilPolicyConfig};

/// H_p of the paper's table "Hyperparameters of SKIL-H".
pub const DEFAULT_TRAJECTORY_HORIZON: usize = 8;
/// The largest H_p accepted (as SKIL's horizons).
const MAX_TRAJECTORY_HORIZON: usize = 256;

/// The configuration of both SKIL-H modules.
///
/// - Trajectory prediction: SKIL's keypoint encoder over the descriptors of T_o frames, the
///   fusion MLP (without the robot state) and a 1D U-Net over `[H_p, 3N]`: each keypoint's
///   displacement from where it is at the newest frame.
/// - Trajectory-to-action: a keypoint encoder whose N tokens are the keypoints' predicted
///   trajectories (position at the newest frame, then the H_p displacements: 3 + 3·H_p
///   values), the fusion MLP with the T_o robot states, and SKIL's action head over
///   `[T_p, A]`.
///
/// Both use `skil`'s widths (`d_model`, `down_dims`, …), DDPM schedule, inference steps,
/// ensemble and token dropout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkilHConfig {
    /// SKIL's configuration (TCP-relative positions are not supported: a human video has no
    /// TCP).
    pub skil: SkilPolicyConfig,
    /// H_p: future frames of keypoint positions the first module predicts.
    pub trajectory_horizon: usize,
}

impl SkilHConfig {
    /// SKIL's configuration with the paper's H_p = 8.
    pub fn new(skil: SkilPolicyConfig) -> Self {
        Self {
            skil,
            trajectory_horizon: DEFAULT_TRAJECTORY_HORIZON,
        }
    }

    /// The configuration `[policy]` describes for N keypoints, state S and action A: SKIL's
    /// (preset, horizons, `[policy.params]`), then `[policy.params] trajectory_horizon`.
    pub fn from_spec(
        policy: &PolicySection,
        num_keypoints: usize,
        state_dim: usize,
        action_dim: usize,
    ) -> anyhow::Result<Self> {
        let skil = skil_policy_skil::spec_config(policy, num_keypoints, state_dim, action_dim)?;
        let trajectory_horizon = match policy.params.get("trajectory_horizon") {
            None => DEFAULT_TRAJECTORY_HORIZON,
            Some(toml::Value::Integer(h)) if *h >= 1 => *h as usize,
            Some(v) => {
                anyhow::bail!("policy.params.trajectory_horizon: expected an integer ≥ 1, got {v}")
            }
        };
        let config = Self {
            skil,
            trajectory_horizon,
        };
        config.validate()?;
        Ok(config)
    }

    /// Checks SKIL's part and H_p; the error names the field.
    pub fn validate(&self) -> Result<(), PolicyError> {
        self.skil.validate()?;
        let fail = |field: &str, message: String| {
            Err(PolicyError::Config {
                field: field.into(),
                message,
            })
        };
        if self.skil.tcp_relative() {
            return fail(
                "tcp_relative_observations / tcp_relative_actions",
                "SKIL-H predicts base-frame keypoint trajectories and learns from videos \
                 without a TCP: set both to false"
                    .into(),
            );
        }
        let h = self.trajectory_horizon;
        if h == 0 || h > MAX_TRAJECTORY_HORIZON {
            return fail(
                "trajectory_horizon",
                format!("{h} must be in 1..={MAX_TRAJECTORY_HORIZON}"),
            );
        }
        let multiple = 1usize << self.skil.down_dims.len().saturating_sub(1);
        if !h.is_multiple_of(multiple) {
            return fail(
                "trajectory_horizon",
                format!(
                    "{h} must be a multiple of 2^(levels−1) = {multiple} for down_dims {:?}",
                    self.skil.down_dims
                ),
            );
        }
        Ok(())
    }

    /// Width of a trajectory token: the keypoint's position, then its H_p displacements,
    /// 3 + 3·H_p.
    pub fn trajectory_token_dim(&self) -> usize {
        3 + 3 * self.trajectory_horizon
    }

    /// Values of one predicted trajectory chunk: H_p · N · 3.
    pub fn trajectory_len(&self) -> usize {
        self.trajectory_horizon * self.skil.num_keypoints * 3
    }

    /// The trajectory-to-action module's encoder: SKIL's widths over trajectory tokens.
    pub fn action_encoder_config(&self) -> KeypointEncoderConfig {
        let mut c = self.skil.encoder_config();
        c.d_input = self.trajectory_token_dim();
        c
    }

    /// The trajectory prediction module's U-Net: SKIL's widths over `[H_p, 3N]`.
    pub fn trajectory_unet_config(&self) -> ConditionalUnet1DConfig {
        let mut c = self.skil.unet_config();
        c.input_dim = 3 * self.skil.num_keypoints;
        c
    }

    /// The first field in which two configurations differ, as `(name, self's, other's)`.
    pub fn first_difference(&self, other: &Self) -> Option<(String, String, String)> {
        if self.trajectory_horizon != other.trajectory_horizon {
            return Some((
                "trajectory_horizon".into(),
                self.trajectory_horizon.to_string(),
                other.trajectory_horizon.to_string(),
            ));
        }
        self.skil.first_difference(&other.skil)
    }

    /// As [`first_difference`](Self::first_difference), ignoring what may differ between
    /// training and inference (SKIL's compatible fields: ensemble, inference steps).
    pub fn first_incompatibility(&self, other: &Self) -> Option<(String, String, String)> {
        if self.trajectory_horizon != other.trajectory_horizon {
            return self.first_difference(other);
        }
        self.skil.first_incompatibility(&other.skil)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_trajectory_horizon_must_fit_the_unet_levels() {
        let skil = SkilPolicyConfig::cpu(4, 3, 3);
        let mut c = SkilHConfig::new(skil.clone());
        c.validate().expect("H_p = 8");
        c.skil.down_dims = vec![8, 16, 32];
        c.trajectory_horizon = 6;
        let e = c.validate().expect_err("6 is not a multiple of 4");
        assert!(e.to_string().contains("trajectory_horizon"), "{e}");
        c.trajectory_horizon = 0;
        assert!(c.validate().is_err());
        let mut relative = SkilHConfig::new(skil);
        relative.skil.tcp_relative_actions = true;
        let e = relative.validate().expect_err("TCP-relative");
        assert!(e.to_string().contains("without a TCP"), "{e}");
    }
}
