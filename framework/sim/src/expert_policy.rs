//! [`ExpertPolicy`]: the scripted expert as a `Policy`, run in the runtime's `Decide` set like
//! any learned policy. It reads the privileged scene through the [`SimHandle`] the simulator
//! shares, plans a TCP target with its [`Expert`] program, and turns it into one action of the
//! robot's action space; the runtime then maps, guards and executes that action exactly as it
//! does a learned policy's.
//!
//! With noise ([`ExpertPolicy::with_noise`], the spec's `[expert] noise`), each tick's target is
//! moved by a Gaussian offset before it becomes the executed action, and the chunk is labelled
//! with the action towards the unperturbed target (DART, Laskey et al. 2017): the recorded
//! demonstration shows the expert steering back from states it would never have reached itself.

use std::sync::{Arc, Mutex, PoisonError};

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use skil_core::plugin::{PluginError, PluginResult, Policy, PolicyInfo, Robot};
use skil_core::types::{ActionChunk, ObsWindow};

use crate::expert::{Expert, ExpertStatus};
use crate::objects::mix;
use crate::shared::SimHandle;
use crate::style::MotionStyle;

/// Name the expert policy reports in its errors.
const NAME: &str = "expert";

/// Where the expert's program stands, shared with whoever drives the episode (demonstration
/// collection ends an episode when the expert failed, or finished and the task did not
/// succeed).
#[derive(Debug, Clone)]
pub struct ExpertProgress(Arc<Mutex<ExpertStatus>>);

impl ExpertProgress {
    fn new() -> Self {
        Self(Arc::new(Mutex::new(ExpertStatus::Running { index: 0 })))
    }

    /// The status after the expert's last tick.
    pub fn status(&self) -> ExpertStatus {
        self.0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    fn set(&self, status: ExpertStatus) {
        *self.0.lock().unwrap_or_else(PoisonError::into_inner) = status;
    }
}

/// The scripted expert of a spec's `[[expert.phase]]` program as a policy: one action per call.
pub struct ExpertPolicy {
    expert: Expert,
    scene: SimHandle,
    actions: Box<dyn Robot>,
    action_dim: usize,
    progress: ExpertProgress,
    /// Standard deviation (m) of the target offset and the stream it is drawn from.
    noise: Option<(f64, ChaCha8Rng)>,
    /// Seed of the human styles, when the demonstrator is a human (a style per episode).
    human: Option<u64>,
    /// Whether the episode's style is still to be drawn (at its first tick, when the scene of
    /// the episode, and so its seed, is known).
    style_pending: bool,
}

/// A standard normal draw (Box–Muller).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

impl std::fmt::Debug for ExpertPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExpertPolicy")
            .field("expert", &self.expert)
            .field("action_dim", &self.action_dim)
            .finish_non_exhaustive()
    }
}

impl ExpertPolicy {
    /// The policy of `expert` reading the scene of `scene`. `actions` is an instance of the
    /// run's robot plugin used only for its action space (`Robot::action_towards`); it is never
    /// commanded.
    pub fn new(expert: Expert, scene: SimHandle, actions: Box<dyn Robot>) -> Self {
        let action_dim = actions.info().action_dim;
        Self {
            expert,
            scene,
            actions,
            action_dim,
            progress: ExpertProgress::new(),
            noise: None,
            human: None,
            style_pending: false,
        }
    }

    /// The same program performed the way a human does it: each episode draws a
    /// [`MotionStyle::human`] from `seed` and the episode's own seed.
    pub fn with_human_style(mut self, seed: u64) -> Self {
        self.human = Some(seed);
        self.style_pending = true;
        self
    }

    /// The same expert executing targets moved by Gaussian offsets of `std` metres per axis,
    /// drawn from a stream seeded by `seed`, and labelling each action with the clean one.
    /// `std = 0` is the noiseless expert.
    pub fn with_noise(mut self, std: f64, seed: u64) -> Self {
        self.noise = (std > 0.0).then(|| (std, ChaCha8Rng::seed_from_u64(seed)));
        self
    }

    /// A handle to the expert's progress, updated at every call of `act`.
    pub fn progress(&self) -> ExpertProgress {
        self.progress.clone()
    }
}

impl Policy for ExpertPolicy {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            obs_horizon: 1,
            action_horizon: 1,
            action_dim: self.action_dim,
        }
    }

    fn reset(&mut self) {
        self.expert.reset();
        self.style_pending = self.human.is_some();
        self.progress.set(ExpertStatus::Running { index: 0 });
    }

    fn act(&mut self, obs: &ObsWindow) -> PluginResult<ActionChunk> {
        let state = obs.latest_state().ok_or_else(|| {
            PluginError::failed(
                NAME,
                "the observation carries no robot state (the runtime's Decide set provides it)",
            )
        })?;
        let step = {
            let env = self.scene.lock();
            if let (true, Some(seed)) = (self.style_pending, self.human) {
                let phases = self.expert.phases().len();
                let style = MotionStyle::human(phases, mix(seed, env.setup().seed));
                self.expert.set_style(style);
                self.style_pending = false;
            }
            self.expert.step(env.world(), state)
        };
        self.progress.set(step.status);
        let clean = self.actions.action_towards(state, &step.target)?;
        let fail = |e| PluginError::failed(NAME, e);
        let Some((std, rng)) = self.noise.as_mut() else {
            return ActionChunk::from_raw(clean.len(), clean).map_err(fail);
        };
        let mut target = step.target;
        let offset = Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng)) * *std;
        target.pose.translation.vector += offset;
        let executed = self.actions.action_towards(state, &target)?;
        ActionChunk::from_raw(executed.len(), executed)
            .and_then(|c| c.with_labels(clean))
            .map_err(fail)
    }
}
