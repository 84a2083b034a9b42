//! A host simulator that embeds the SKIL runtime in its own bevy_ecs world.
//!
//! The host owns a two-joint arm simulated with a PD controller, a few entities of its own (a
//! "light" that blinks, a tick counter) and its own schedule. It adds the framework's seven sets
//! and systems to that schedule with [`skil_runtime::add_to_schedule`], writes the robot's
//! state into [`SensedState`] during `Sense`, and reads the guarded [`ActuatorCommand`] during
//! `Step`, where it integrates its physics. The framework's policy and guard are plugins; the
//! robot HAL is the host itself (no robot plugin is installed, so actions are joint targets).
//!
//! [`AppHost`] is the same host on bevy's `App`, with the runtime added as `SkilPlugin`.

mod app_host;

pub use app_host::AppHost;

use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{ScheduleLabel, SingleThreadedExecutor};
use skil_core::plugin::{EpisodeSetup, PluginResult, Policy, PolicyInfo, Split};
use skil_core::types::{ActionChunk, ObsWindow, RobotState};
use skil_runtime::{
    ActuatorCommand, GuardStage, PolicyPlugin, RobotEntity, RuntimeConfig, SensedState, SkilSet,
    add_to_schedule, begin_episode, init_world,
};
use skil_safety::BasicGuard;

/// The host's own schedule label.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct HostFixedUpdate;

/// The host's simulated arm: joint positions and velocities, driven by a PD controller.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct SimArm {
    /// Joint positions, rad.
    pub q: [f64; 2],
    /// Joint velocities, rad/s.
    pub qd: [f64; 2],
    /// Target the controller tracks, rad.
    pub target: [f64; 2],
}

/// A host entity unrelated to SKIL, to show the framework leaves the host's world alone.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct Light {
    /// Whether it is on.
    pub on: bool,
}

/// Host-side count of physics steps.
#[derive(Resource, Debug, Default, Clone, Copy)]
pub struct PhysicsSteps(pub u64);

/// Every command the host received, in order.
#[derive(Resource, Debug, Default, Clone)]
pub struct CommandLog(pub Vec<[f64; 2]>);

/// Physics substeps per control tick and their length.
const SUBSTEPS: u32 = 10;
const CONTROL_HZ: f64 = 20.0;

/// A proportional reaching policy: each chunk moves a fraction of the way to a goal.
pub struct ReachPolicy {
    /// Joint goal, rad.
    pub goal: [f32; 2],
    /// Fraction of the remaining error per action.
    pub gain: f32,
}

impl Policy for ReachPolicy {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            obs_horizon: 1,
            action_horizon: 1,
            action_dim: 2,
        }
    }
    fn reset(&mut self) {}
    fn act(&mut self, obs: &ObsWindow) -> PluginResult<ActionChunk> {
        // The host's state vector puts the joint positions first (see `sense_arm`).
        let s = &obs
            .latest()
            .map(|f| f.robot_state.clone())
            .unwrap_or_default();
        let q = [
            s.first().copied().unwrap_or(0.0),
            s.get(1).copied().unwrap_or(0.0),
        ];
        let a: Vec<f32> = (0..2)
            .map(|i| q[i] + self.gain * (self.goal[i] - q[i]))
            .collect();
        Ok(ActionChunk::from_raw(2, a)?)
    }
}

/// `Sense`: the host writes its arm's state for the framework.
pub(crate) fn sense_arm(
    arm: Query<&SimArm>,
    mut robots: Query<&mut SensedState, With<RobotEntity>>,
) {
    let (Ok(arm), Ok(mut sensed)) = (arm.single(), robots.single_mut()) else {
        return;
    };
    let mut s = RobotState::zeros(2);
    s.joint_positions = arm.q.to_vec();
    s.joint_velocities = arm.qd.to_vec();
    // Put joint positions into the TCP translation so `RobotState::vector` carries them first.
    s.ee_pose = nalgebra::Isometry3::translation(arm.q[0], arm.q[1], 0.0);
    sensed.0 = s;
}

/// `Step`: the host reads the guarded command and integrates its PD-controlled arm.
pub(crate) fn step_arm(
    mut arm: Query<&mut SimArm>,
    robots: Query<&ActuatorCommand, With<RobotEntity>>,
    mut steps: ResMut<PhysicsSteps>,
    mut log: ResMut<CommandLog>,
) {
    let Ok(mut arm) = arm.single_mut() else {
        return;
    };
    if let Ok(ActuatorCommand(Some(cmd))) = robots.single()
        && cmd.joint_targets.len() == 2
    {
        arm.target = [cmd.joint_targets[0], cmd.joint_targets[1]];
        log.0.push(arm.target);
    }
    let h = 1.0 / (CONTROL_HZ * f64::from(SUBSTEPS));
    let (kp, kd) = (400.0, 40.0);
    for _ in 0..SUBSTEPS {
        for i in 0..2 {
            let acc = kp * (arm.target[i] - arm.q[i]) - kd * arm.qd[i];
            arm.qd[i] += acc * h;
            arm.q[i] += arm.qd[i] * h;
        }
        steps.0 += 1;
    }
}

/// The host's own system, outside the framework's sets.
pub(crate) fn blink(mut lights: Query<&mut Light>, steps: Res<PhysicsSteps>) {
    for mut l in &mut lights {
        l.on = (steps.0 / 50) % 2 == 1;
    }
}

/// The host: its world and schedule, with the SKIL runtime embedded.
pub struct Host {
    /// The host's world (its entities plus the framework's).
    pub world: World,
    /// The host's schedule (its systems plus the framework's sets).
    pub schedule: Schedule,
}

impl Host {
    /// Builds the host world with an arm at rest at zero and a reaching policy towards `goal`.
    pub fn new(goal: [f32; 2]) -> Self {
        let mut world = World::new();
        world.spawn(SimArm {
            q: [0.0; 2],
            qd: [0.0; 2],
            target: [0.0; 2],
        });
        world.spawn(Light { on: false });
        world.insert_resource(PhysicsSteps::default());
        world.insert_resource(CommandLog::default());
        init_world(
            &mut world,
            &RuntimeConfig {
                control_hz: CONTROL_HZ,
                max_steps: 1000,
                obs_horizon: 1,
                ..Default::default()
            },
        );
        world.insert_resource(PolicyPlugin::new(Box::new(ReachPolicy { goal, gain: 0.3 })));
        world.insert_resource(GuardStage::new(Box::new(BasicGuard)));
        begin_episode(
            &mut world,
            EpisodeSetup {
                seed: 0,
                split: Split::Train,
                situation: 0,
                instance: None,
            },
        );

        let mut schedule = Schedule::new(HostFixedUpdate);
        schedule.set_executor(SingleThreadedExecutor::new());
        add_to_schedule(&mut schedule);
        schedule.add_systems((
            sense_arm.in_set(SkilSet::Sense),
            step_arm.in_set(SkilSet::Step),
            blink.after(SkilSet::Evaluate),
        ));
        Self { world, schedule }
    }

    /// Runs `n` control ticks.
    pub fn run(&mut self, n: usize) {
        for _ in 0..n {
            self.schedule.run(&mut self.world);
        }
    }

    /// The arm's joint positions.
    pub fn arm(&mut self) -> SimArm {
        let mut q = self.world.query::<&SimArm>();
        q.single(&self.world).cloned().unwrap_or(SimArm {
            q: [f64::NAN; 2],
            qd: [f64::NAN; 2],
            target: [f64::NAN; 2],
        })
    }
}
