//! TCP-relative positions (`[policy.params] tcp_relative_observations`, `tcp_relative_actions`):
//! the keypoints' 3D points, the observed TCP positions and, for action spaces that start with
//! an absolute TCP position (`franka`'s absolute mode), the predicted positions, all taken
//! relative to the TCP position of the newest frame of the observation window.
//!
//! Why: in the robot base frame a network trained on 10–30 scenes has to learn where in the
//! workspace each scene's grasp lies, and what it does not learn of that is a pull towards the
//! demonstrations' average grasp point (`docs/results/learning_quality.md`). Relative to the
//! hand it sees how far the object is from the hand, which is about the same near every grasp of
//! every demonstration, so an error early in the approach shrinks as the closed loop nears the
//! object. The transform is a translation, exactly inverted on the predicted actions, so it adds
//! no information and removes none but where the whole scene is.
//!
//! The TCP position is `state[0..3]` of every robot: [`skil_core::types::RobotState::vector`]
//! starts with it.

use crate::SkilPolicyConfig;

/// The TCP position of one robot state (its first three values).
pub(crate) fn tcp_position(state: &[f32]) -> [f32; 3] {
    [state[0], state[1], state[2]]
}

/// The origin of a window: the TCP position of its newest frame, from `states` (`[T_o, S]`,
/// oldest first); zero when the configuration takes no position relative to the TCP (its state
/// may then have fewer than three values).
pub(crate) fn window_origin(config: &SkilPolicyConfig, states: &[f32]) -> [f32; 3] {
    if !config.tcp_relative() {
        return [0.0; 3];
    }
    let s = config.state_dim;
    tcp_position(&states[(config.obs_horizon - 1) * s..config.obs_horizon * s])
}

fn shift(values: &mut [f32], by: [f32; 3], sign: f32) {
    for (v, o) in values.iter_mut().zip(by) {
        *v += sign * o;
    }
}

/// Expresses one window's observations (`descriptors` `[T_o, N, N+3]`, `states` `[T_o, S]`)
/// and, when given, its actions (`[T_p, A]`) relative to `origin`, as the configuration asks.
pub(crate) fn to_relative(
    config: &SkilPolicyConfig,
    origin: [f32; 3],
    descriptors: &mut [f32],
    states: &mut [f32],
    actions: Option<&mut [f32]>,
) {
    if config.tcp_relative_observations {
        let w = config.token_dim();
        for token in descriptors.chunks_exact_mut(w) {
            shift(&mut token[w - 3..], origin, -1.0);
        }
        for state in states.chunks_exact_mut(config.state_dim) {
            shift(&mut state[..3], origin, -1.0);
        }
    }
    if let Some(actions) = actions.filter(|_| config.tcp_relative_actions) {
        for action in actions.chunks_exact_mut(config.action_dim) {
            shift(&mut action[..3], origin, -1.0);
        }
    }
}

/// Maps predicted actions (`[T_p, A]`) relative to `origin` back to the robot's action space.
pub(crate) fn actions_to_absolute(
    config: &SkilPolicyConfig,
    origin: [f32; 3],
    actions: &mut [f32],
) {
    if config.tcp_relative_actions {
        for action in actions.chunks_exact_mut(config.action_dim) {
            shift(&mut action[..3], origin, 1.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_and_back_is_the_identity_and_moves_only_positions() {
        // N = 1 keypoint (token [similarity, x, y, z]), S = 4, A = 4, T_o = 2, T_p = 4.
        let config = SkilPolicyConfig::cpu(1, 4, 4)
            .with_horizons(2, 4, 2)
            .with_tcp_relative_observations(true)
            .with_tcp_relative_actions(true);
        let mut desc = vec![0.9, 1.0, 2.0, 3.0, 0.8, 1.5, 2.5, 3.5];
        let mut states = vec![0.1, 0.2, 0.3, 7.0, 0.4, 0.5, 0.6, 8.0];
        let origin = window_origin(&config, &states);
        assert_eq!(origin, [0.4, 0.5, 0.6]);
        let actions: Vec<f32> = (0..16).map(|i| i as f32).collect();
        let mut rel = actions.clone();
        to_relative(&config, origin, &mut desc, &mut states, Some(&mut rel));
        let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6);
        assert!(
            close(&desc, &[0.9, 0.6, 1.5, 2.4, 0.8, 1.1, 2.0, 2.9]),
            "{desc:?}"
        );
        assert!(
            close(&states, &[-0.3, -0.3, -0.3, 7.0, 0.0, 0.0, 0.0, 8.0]),
            "{states:?}"
        );
        assert!(close(&rel[..4], &[-0.4, 0.5, 1.4, 3.0]), "{rel:?}");
        actions_to_absolute(&config, origin, &mut rel);
        assert!(close(&rel, &actions), "{rel:?}");
    }

    #[test]
    fn off_by_default() {
        let config = SkilPolicyConfig::cpu(1, 3, 3).with_horizons(1, 4, 2);
        let (mut d, mut s, mut a) = (vec![1.0; 4], vec![2.0; 3], vec![3.0; 12]);
        to_relative(&config, [1.0; 3], &mut d, &mut s, Some(&mut a));
        actions_to_absolute(&config, [5.0; 3], &mut a);
        assert_eq!((d, s, a), (vec![1.0; 4], vec![2.0; 3], vec![3.0; 12]));
    }
}
