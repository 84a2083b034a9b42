//! The framework's systems, one per stage of the tick. Each does nothing when the plugin it
//! drives is absent, so a host can provide that part itself.

use std::sync::Arc;
use std::time::Instant;

use bevy_ecs::prelude::*;

use super::inference::{InferenceWorker, RawObservation};
use super::state::*;
use super::{Metrics, SkilSet};
use skil_core::types::{Command, ObsFrame, RobotState};
use skil_safety::{CommandGuard, Verdict};

fn fault(faults: &mut Faults, set: SkilSet, message: impl std::fmt::Display) {
    faults.0.push(Fault {
        set,
        message: message.to_string(),
    });
}

/// Whether the current episode still runs.
fn running(episode: &Episode) -> bool {
    episode.end.is_none()
}

/// `Sense`: the robot plugin's state into [`SensedState`].
pub(super) fn sense_robot(
    robot: Option<ResMut<RobotPlugin>>,
    mut sensed: Query<&mut SensedState, With<RobotEntity>>,
    clock: Res<Clock>,
    mut faults: ResMut<Faults>,
) {
    let (Some(mut robot), Ok(mut sensed)) = (robot, sensed.single_mut()) else {
        return;
    };
    match robot.get().state() {
        Ok(mut s) => {
            s.stamp = clock.time;
            sensed.0 = s;
        }
        Err(e) => fault(&mut faults, SkilSet::Sense, format!("robot state: {e}")),
    }
}

/// `Sense`: the environment's camera render into [`LatestFrame`].
pub(super) fn sense_camera(
    env: Option<ResMut<EnvironmentPlugin>>,
    mut frames: Query<&mut LatestFrame, With<CameraEntity>>,
    mut metrics: ResMut<Metrics>,
    clock: Res<Clock>,
    mut faults: ResMut<Faults>,
) {
    let (Some(mut env), Ok(mut frame)) = (env, frames.single_mut()) else {
        return;
    };
    let t0 = Instant::now();
    match env.get().render() {
        Ok(mut f) => {
            f.stamp = clock.time;
            frame.0 = Some(Arc::new(f));
        }
        Err(e) => fault(&mut faults, SkilSet::Sense, format!("camera render: {e}")),
    }
    metrics.record_stage("render", t0.elapsed().as_secs_f64());
}

/// `Perceive`: descriptors of the latest frame.
pub(super) fn perceive(
    perception: Option<ResMut<PerceptionStage>>,
    mut cameras: Query<
        (
            &LatestFrame,
            &mut LatestDescriptors,
            Option<&mut LatestKeypoints>,
        ),
        With<CameraEntity>,
    >,
    mut metrics: ResMut<Metrics>,
    mut faults: ResMut<Faults>,
) {
    let (Some(mut perception), Ok((frame, mut out, pixels))) = (perception, cameras.single_mut())
    else {
        return;
    };
    let Some(frame) = &frame.0 else {
        return;
    };
    let t0 = Instant::now();
    let perception = perception.get();
    match perception.perceive(frame) {
        Ok(d) => {
            out.0 = Some(d);
            if let Some(mut pixels) = pixels {
                pixels.0 = perception.keypoint_pixels();
            }
        }
        Err(e) => fault(&mut faults, SkilSet::Perceive, format!("perception: {e}")),
    }
    perception.record_metrics(&mut metrics);
    metrics.record_stage("perception", t0.elapsed().as_secs_f64());
}

/// What `Decide` reads and writes on the robot entity: the state, the command it proposes, and
/// (when the host spawned them) the decided action and its label.
type DecideRobot<'a> = (
    &'a SensedState,
    &'a mut ProposedCommand,
    Option<&'a mut DecidedAction>,
    Option<&'a mut DecidedLabel>,
);

/// Prefix of the metrics counters of rejections by kind (`guard_reject.collision`, …); their sum
/// is `guard_reject`.
pub const GUARD_REJECT_PREFIX: &str = "guard_reject.";

/// Metrics counter of rejected commands whose gripper part was still applied on the held arm
/// target (see [`guard`]).
pub const GUARD_GRIPPER_APPLIED: &str = "guard_reject_gripper_applied";

/// `Decide`: append the observation, refill the action queue from the policy when it is empty,
/// and map the next action to a [`ProposedCommand`].
#[allow(clippy::too_many_arguments)]
pub(super) fn decide(
    policy: Option<ResMut<PolicyPlugin>>,
    robot: Option<ResMut<RobotPlugin>>,
    mut robots: Query<DecideRobot<'_>, With<RobotEntity>>,
    cameras: Query<(&LatestFrame, &LatestDescriptors), With<CameraEntity>>,
    mut obs: ResMut<Observations>,
    mut queue: ResMut<ActionQueue>,
    episode: Res<Episode>,
    clock: Res<Clock>,
    mut metrics: ResMut<Metrics>,
    mut faults: ResMut<Faults>,
) {
    let Ok((state, mut proposed, decided, label)) = robots.single_mut() else {
        return;
    };
    let (decided, label) = clear_decision(&mut proposed, decided, label);
    if !running(&episode) {
        return;
    }
    let camera = cameras.single().ok();
    obs.0.push(ObsFrame {
        descriptors: camera.and_then(|(_, d)| d.0.clone()),
        robot_state: state.0.vector(),
        stamp: clock.time,
        camera: camera.and_then(|(f, _)| f.0.clone()),
    });
    obs.0.set_latest_state(state.0.clone());
    if queue.0.is_empty()
        && let Some(mut policy) = policy
    {
        let t0 = Instant::now();
        match policy.get().act(&obs.0) {
            Ok(chunk) => queue.enqueue(&chunk, 0),
            Err(e) => fault(&mut faults, SkilSet::Decide, format!("policy: {e}")),
        }
        metrics.record_stage("policy", t0.elapsed().as_secs_f64());
        for (stage, seconds) in policy.get().stage_seconds() {
            metrics.record_stage(&format!("policy/{stage}"), seconds);
        }
    }
    let Some((action, action_label)) = queue.0.pop_front() else {
        return;
    };
    propose(
        robot,
        &state.0,
        &mut proposed,
        decided,
        label,
        action,
        action_label,
        &mut faults,
    );
}

/// The head of `Decide`: no command, action or label yet this tick. Hosts that spawn their own
/// robot entity may leave the decided action and label out.
fn clear_decision<'a>(
    proposed: &mut ProposedCommand,
    decided: Option<Mut<'a, DecidedAction>>,
    label: Option<Mut<'a, DecidedLabel>>,
) -> (Option<&'a mut DecidedAction>, Option<&'a mut DecidedLabel>) {
    proposed.0 = None;
    let decided = decided.map(|d| {
        let d = d.into_inner();
        d.0 = None;
        d
    });
    let label = label.map(|l| {
        let l = l.into_inner();
        l.0 = None;
        l
    });
    (decided, label)
}

/// The tail of `Decide`: the tick's action (and label) onto the robot entity, and its command.
#[allow(clippy::too_many_arguments)]
fn propose(
    robot: Option<ResMut<RobotPlugin>>,
    state: &skil_core::types::RobotState,
    proposed: &mut ProposedCommand,
    decided: Option<&mut DecidedAction>,
    label: Option<&mut DecidedLabel>,
    action: Vec<f32>,
    action_label: Option<Vec<f32>>,
    faults: &mut Faults,
) {
    if let Some(d) = decided {
        d.0 = Some(action.clone());
    }
    if let Some(l) = label {
        l.0 = action_label;
    }
    let command = match robot {
        Some(mut robot) => robot.get().action_to_command(&action, state),
        // Without a robot plugin the action is read as joint position targets.
        None => Ok(Command {
            joint_targets: action.iter().map(|&a| a as f64).collect(),
            hand_targets: Vec::new(),
            ee_target: None,
            gripper: None,
        }),
    };
    match command {
        Ok(c) => proposed.0 = Some(c),
        Err(e) => fault(faults, SkilSet::Decide, format!("action to command: {e}")),
    }
}

/// Counter of the actions of asynchronous chunks dropped because their tick had passed.
pub const ASYNC_STALE_ACTIONS: &str = "async_stale_actions";

/// `Decide` with asynchronous inference ([`crate::inference`]): the tick's observation to the
/// worker's history, a chunk that arrived into the queue (time-aligned), a new job when the
/// worker is idle, and the next queued action to a [`ProposedCommand`].
#[allow(clippy::too_many_arguments)]
pub(super) fn decide_async(
    mut worker: ResMut<InferenceWorker>,
    robot: Option<ResMut<RobotPlugin>>,
    mut robots: Query<DecideRobot<'_>, With<RobotEntity>>,
    cameras: Query<&LatestFrame, With<CameraEntity>>,
    mut queue: ResMut<ActionQueue>,
    episode: Res<Episode>,
    clock: Res<Clock>,
    mut metrics: ResMut<Metrics>,
    mut faults: ResMut<Faults>,
) {
    let Ok((state, mut proposed, decided, label)) = robots.single_mut() else {
        return;
    };
    let (decided, label) = clear_decision(&mut proposed, decided, label);
    if !running(&episode) {
        return;
    }
    worker.observe(RawObservation {
        tick: clock.tick,
        stamp: clock.time,
        frame: cameras.single().ok().and_then(|f| f.0.clone()),
        state: state.0.clone(),
    });
    if let Some(done) = worker.take_done() {
        metrics.record_stage("inference", done.seconds);
        match done.chunk {
            Ok(chunk) => {
                let late = (clock.tick.saturating_sub(done.tick) as usize).min(chunk.steps());
                metrics.add(ASYNC_STALE_ACTIONS, late as u64);
                queue.0.clear();
                queue.enqueue(&chunk, late);
            }
            Err(e) => fault(&mut faults, SkilSet::Decide, e),
        }
    }
    worker.request(clock.tick);
    let Some((action, action_label)) = queue.0.pop_front() else {
        metrics.count("async_idle_ticks");
        return;
    };
    propose(
        robot,
        &state.0,
        &mut proposed,
        decided,
        label,
        action,
        action_label,
        &mut faults,
    );
}

/// What `Guard` reads and writes on the robot entity: the state, the proposed command, the
/// guarded command, and (when the host spawned them) the decided action and whether it passed
/// unchanged.
type GuardRobot<'a> = (
    &'a SensedState,
    &'a ProposedCommand,
    &'a mut ActuatorCommand,
    Option<&'a DecidedAction>,
    Option<&'a mut GuardedAction>,
);

/// `Guard`: the safety check. Accepted or clamped commands go to [`ActuatorCommand`]; a rejected
/// command holds the last safe one — with the rejected command's gripper part when the guard
/// accepts that on the held arm target, because arm and gripper are separate command interfaces
/// (as in ros2_control) and a grasp whose arm target breaks a margin by a millimetre must still
/// close the fingers. An accepted command's action goes to [`GuardedAction`].
pub(super) fn guard(
    mut guard: ResMut<GuardStage>,
    mut robots: Query<GuardRobot<'_>, With<RobotEntity>>,
    mut last_safe: ResMut<LastSafeCommand>,
    mut last_rejection: ResMut<LastRejection>,
    mut metrics: ResMut<Metrics>,
) {
    let Ok((state, proposed, mut out, decided, guarded)) = robots.single_mut() else {
        return;
    };
    let mut guarded = guarded.map(|g| g.into_inner());
    if let Some(g) = guarded.as_mut() {
        g.0 = None;
    }
    let Some(cmd) = &proposed.0 else {
        out.0 = last_safe.0.clone();
        return;
    };
    let t0 = Instant::now();
    let verdict = guard.get().check(&state.0, cmd);
    metrics.record_stage("guard", t0.elapsed().as_secs_f64());
    let safe = match verdict {
        Verdict::Accept => {
            if let Some(g) = guarded {
                g.0 = decided.and_then(|d| d.0.clone());
            }
            cmd.clone()
        }
        Verdict::Clamp { command, reason } => {
            metrics.count("guard_clamp");
            tracing::debug!(%reason, "guard clamped a command");
            command
        }
        Verdict::Reject { reason } => {
            metrics.count("guard_reject");
            metrics.count(&format!("{GUARD_REJECT_PREFIX}{}", reason.kind()));
            tracing::warn!(%reason, "guard rejected a command; holding the last safe one");
            last_rejection.0 = Some(reason.to_string());
            let held = last_safe
                .0
                .clone()
                .unwrap_or_else(|| Command::hold(&state.0));
            match with_proposed_gripper(guard.get(), &state.0, &held, cmd) {
                Some(gripped) => {
                    metrics.count(GUARD_GRIPPER_APPLIED);
                    gripped
                }
                None => {
                    out.0 = Some(held);
                    return;
                }
            }
        }
    };
    last_safe.0 = Some(safe.clone());
    out.0 = Some(safe);
}

/// The held command with `proposed`'s gripper part, when that differs from the held one and the
/// guard lets it through; `None` when there is nothing to apply or the guard refuses it too.
pub(super) fn with_proposed_gripper(
    guard: &mut dyn CommandGuard,
    state: &RobotState,
    held: &Command,
    proposed: &Command,
) -> Option<Command> {
    if proposed.gripper.is_none() || proposed.gripper == held.gripper {
        return None;
    }
    let mut candidate = held.clone();
    candidate.gripper = proposed.gripper;
    match guard.check(state, &candidate) {
        Verdict::Accept => Some(candidate),
        Verdict::Clamp { command, .. } => Some(command),
        Verdict::Reject { .. } => None,
    }
}

/// What `Act` reads on the robot entity.
type ActRobot<'a> = (
    &'a SensedState,
    &'a ActuatorCommand,
    Option<&'a GuardedAction>,
);

/// `Act`: the guarded command to the robot plugin, and to an environment that takes actions
/// the action it executes: the policy's when the guard let it through, else the action
/// towards the guarded command's TCP target — or, in a tick without a command (no action was
/// decided yet), the action that holds the robot where it is.
pub(super) fn act(
    robot: Option<ResMut<RobotPlugin>>,
    env: Option<ResMut<EnvironmentPlugin>>,
    robots: Query<ActRobot<'_>, With<RobotEntity>>,
    mut faults: ResMut<Faults>,
) {
    let (Some(mut robot), Ok((state, ActuatorCommand(cmd), guarded))) = (robot, robots.single())
    else {
        return;
    };
    let robot = robot.get();
    if let Some(cmd) = cmd
        && let Err(e) = robot.command(cmd)
    {
        fault(&mut faults, SkilSet::Act, format!("robot command: {e}"));
        return;
    }
    let Some(mut env) = env else {
        return;
    };
    let env = env.get();
    if !env.takes_actions() {
        return;
    }
    let action = match (guarded.and_then(|g| g.0.clone()), cmd) {
        (Some(a), _) => Ok(a),
        (None, Some(cmd)) => robot.command_action(&state.0, cmd),
        (None, None) => robot.command_action(&state.0, &Command::hold(&state.0)),
    };
    match action {
        Ok(a) => {
            if let Err(e) = env.apply_action(&a) {
                fault(
                    &mut faults,
                    SkilSet::Act,
                    format!("environment action: {e}"),
                );
            }
        }
        Err(e) => fault(
            &mut faults,
            SkilSet::Act,
            format!("the action of the guarded command: {e}"),
        ),
    }
}

/// `Step`: advance the environment by one control period.
pub(super) fn step_environment(
    env: Option<ResMut<EnvironmentPlugin>>,
    clock: Res<Clock>,
    mut metrics: ResMut<Metrics>,
    mut faults: ResMut<Faults>,
) {
    let Some(mut env) = env else {
        return;
    };
    let t0 = Instant::now();
    if let Err(e) = env.get().step(clock.dt) {
        fault(&mut faults, SkilSet::Step, format!("environment step: {e}"));
    }
    metrics.record_stage("physics", t0.elapsed().as_secs_f64());
}

/// `Evaluate`: success predicate, step limit, faults; then advance the clock.
pub(super) fn evaluate(
    env: Option<ResMut<EnvironmentPlugin>>,
    mut episode: ResMut<Episode>,
    mut clock: ResMut<Clock>,
    mut faults: ResMut<Faults>,
    mut metrics: ResMut<Metrics>,
) {
    if !running(&episode) {
        return;
    }
    if let Some(mut env) = env {
        match env.get().status() {
            Ok(s) if s.success => episode.end = Some(EpisodeEnd::Success),
            Ok(s) if s.failed => episode.end = Some(EpisodeEnd::Failed),
            Ok(_) => {}
            Err(e) => fault(&mut faults, SkilSet::Evaluate, format!("task status: {e}")),
        }
    }
    if let Some(first) = faults.0.first() {
        let reason = format!("{} set: {}", first.set.name(), first.message);
        for f in faults.0.drain(..) {
            metrics.count("plugin_error");
            tracing::error!(set = f.set.name(), message = %f.message, "plugin error; episode fails");
        }
        episode.end = Some(EpisodeEnd::Fault(reason));
    }
    clock.tick += 1;
    clock.time = clock.tick as f64 * clock.dt;
    if episode.end.is_none() && clock.tick >= episode.max_steps {
        episode.end = Some(EpisodeEnd::Timeout);
    }
}
