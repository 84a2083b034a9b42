//! The system that logs each tick of a runtime: it runs after the tick's bookkeeping, so it sees
//! everything the seven sets made of the tick and how the tick ended the episode.

use std::sync::Arc;
use std::sync::atomic::{AtomicI64, Ordering};

use bevy_ecs::prelude::*;
use rerun::{RecordingStream, Scalars, TextLog, TextLogLevel};
use skil_runtime::{
    ActuatorCommand, CameraEntity, Clock, DecidedAction, Episode, EpisodeEnd, GuardedAction,
    LastRejection, LatestDescriptors, LatestFrame, LatestKeypoints, Metrics, RobotEntity,
    RobotPlugin, SensedState, SkilSet, TickBookkeeping,
};

use crate::camera::{CameraLog, log, positions};
use crate::paths;
use crate::robot;

/// What the tick logger keeps between ticks: the stream, the camera's trails, the episode it is
/// in and the guard counters it last saw. A resource of the runtime's world
/// ([`crate::Recording::tick_log`]).
#[derive(Resource)]
pub struct TickLog {
    rec: RecordingStream,
    camera: CameraLog,
    /// The recording's counters of ticks and episodes, shared by every runtime it watches
    /// (`skil run` collects and evaluates in two), so the `step` and `episode` timelines never
    /// repeat a value.
    counters: Arc<Counters>,
    /// The runtime's index of the episode being logged.
    episode: Option<u64>,
    /// That episode's number in the recording (the `episode` timeline).
    number: i64,
    /// Whether that episode's end was logged.
    ended: bool,
    /// The guard's rejection and clamp counters after the last tick.
    rejects: u64,
    clamps: u64,
}

impl TickLog {
    pub(crate) fn new(rec: RecordingStream, counters: Arc<Counters>) -> Self {
        Self {
            rec,
            camera: CameraLog::default(),
            counters,
            episode: None,
            number: 0,
            ended: false,
            rejects: 0,
            clamps: 0,
        }
    }
}

/// Ticks and episodes logged so far in one recording.
#[derive(Debug, Default)]
pub(crate) struct Counters {
    ticks: AtomicI64,
    episodes: AtomicI64,
}

/// Adds the tick logger to a host's `schedule` (the [`TickLog`] resource must be in its world):
/// in [`SkilSet::Evaluate`], after [`TickBookkeeping`].
pub fn add_to_schedule(schedule: &mut Schedule) {
    schedule.add_systems(
        log_tick
            .in_set(SkilSet::Evaluate)
            .after(TickBookkeeping)
            .run_if(resource_exists::<TickLog>),
    );
}

/// What the logger reads on the robot entity.
type RobotView<'a> = (
    &'a SensedState,
    &'a ActuatorCommand,
    Option<&'a DecidedAction>,
    Option<&'a GuardedAction>,
);

/// What the logger reads on the camera entity.
type CameraView<'a> = (
    &'a LatestFrame,
    &'a LatestDescriptors,
    Option<&'a LatestKeypoints>,
);

/// Guard verdicts as the series `guard/verdict` plots them.
const ACCEPTED: f64 = 0.0;
const CLAMPED: f64 = 1.0;
const REJECTED: f64 = 2.0;

#[allow(clippy::too_many_arguments)]
fn log_tick(
    mut state: ResMut<TickLog>,
    mut hal: Option<ResMut<RobotPlugin>>,
    robots: Query<RobotView<'_>, With<RobotEntity>>,
    cameras: Query<CameraView<'_>, With<CameraEntity>>,
    episode: Res<Episode>,
    clock: Res<Clock>,
    metrics: Res<Metrics>,
    last_rejection: Res<LastRejection>,
) {
    let state = &mut *state;
    if state.episode != Some(episode.index) {
        state.episode = Some(episode.index);
        state.number = state.counters.episodes.fetch_add(1, Ordering::Relaxed) + 1;
        state.ended = false;
        state.camera.reset();
    } else if state.ended {
        return;
    }
    let rec = state.rec.clone();
    // The bookkeeping has counted this tick already.
    let tick = clock.tick.saturating_sub(1);
    let step = state.counters.ticks.fetch_add(1, Ordering::Relaxed);
    rec.set_time_sequence(paths::STEP, step);
    rec.set_time_sequence(paths::EPISODE_TIMELINE, state.number);
    rec.set_time_sequence(paths::TICK, tick as i64);
    if tick == 0 {
        let s = &episode.setup;
        log(
            &rec,
            paths::EPISODE,
            &TextLog::new(format!(
                "episode {} begins: seed {}, split {:?}, situation {}",
                state.number, s.seed, s.split, s.situation
            ))
            .with_level(TextLogLevel::INFO),
        );
    }

    if let Ok((frame, descriptors, keypoints)) = cameras.single() {
        if let Some(frame) = &frame.0 {
            state.camera.log_frame(&rec, frame);
        }
        let pixels = keypoints.and_then(|k| k.0.as_deref());
        let points = descriptors.0.as_ref().map(positions).unwrap_or_default();
        if pixels.is_some() || !points.is_empty() {
            state.camera.log_keypoints(&rec, pixels, &points);
        }
    }

    if let Ok((sensed, command, decided, guarded)) = robots.single() {
        if let Some(hal) = hal.as_mut()
            && let Err(e) = robot::log_pose(&rec, hal.get().model(), &sensed.0)
        {
            tracing::warn!(error = %e, "rerun: robot links not logged");
        }
        if let Some(action) = decided.and_then(|d| d.0.as_ref()) {
            log_action(&rec, "commanded", action);
        }
        // What the robot was given: the policy's action when the guard let it through, else the
        // action towards the command the guard sent instead.
        let executed = match (guarded.and_then(|g| g.0.clone()), &command.0, hal.as_mut()) {
            (Some(a), _, _) => Some(a),
            (None, Some(cmd), Some(hal)) => hal.get().command_action(&sensed.0, cmd).ok(),
            _ => None,
        };
        if let Some(action) = executed {
            log_action(&rec, "executed", &action);
        }
        if command.0.is_some() {
            log_verdict(state, &rec, &metrics, &last_rejection);
        }
    }

    if let Some(end) = &episode.end {
        let (text, level) = match end {
            EpisodeEnd::Success => ("success".to_string(), TextLogLevel::INFO),
            EpisodeEnd::Timeout => ("timeout".to_string(), TextLogLevel::WARN),
            EpisodeEnd::Failed => ("failed".to_string(), TextLogLevel::WARN),
            EpisodeEnd::Fault(reason) => (format!("fault: {reason}"), TextLogLevel::ERROR),
        };
        log(
            &rec,
            paths::EPISODE,
            &TextLog::new(format!(
                "episode {} ends after {} ticks: {text}",
                state.number, clock.tick
            ))
            .with_level(level),
        );
        state.ended = true;
    }
}

/// Each dimension of `action` as the series `action/<i>/<kind>`.
fn log_action(rec: &RecordingStream, kind: &str, action: &[f32]) {
    for (i, a) in action.iter().enumerate() {
        log(
            rec,
            &paths::action(i, kind),
            &Scalars::single(f64::from(*a)),
        );
    }
}

/// The guard's verdict of the tick, from its counters (a rejection also logs its reason).
fn log_verdict(
    state: &mut TickLog,
    rec: &RecordingStream,
    metrics: &Metrics,
    last_rejection: &LastRejection,
) {
    let (rejects, clamps) = (
        metrics.counter("guard_reject"),
        metrics.counter("guard_clamp"),
    );
    // Counters only grow within a run; a smaller value means they were reset.
    let rejected = rejects > state.rejects || rejects < state.rejects && rejects > 0;
    let clamped = clamps > state.clamps || clamps < state.clamps && clamps > 0;
    (state.rejects, state.clamps) = (rejects, clamps);
    let verdict = if rejected {
        let reason = last_rejection.0.as_deref().unwrap_or("(no reason kept)");
        log(
            rec,
            paths::GUARD_LOG,
            &TextLog::new(format!("rejected: {reason}")).with_level(TextLogLevel::WARN),
        );
        REJECTED
    } else if clamped {
        log(
            rec,
            paths::GUARD_LOG,
            &TextLog::new("clamped (speed or path cut to its last safe point)")
                .with_level(TextLogLevel::INFO),
        );
        CLAMPED
    } else {
        ACCEPTED
    };
    log(rec, paths::GUARD_VERDICT, &Scalars::single(verdict));
}
