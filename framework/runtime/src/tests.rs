//! Runtime tests with small in-test plugins whose behaviour is known exactly.

use std::sync::{Arc, Mutex};

use super::*;
use skil_core::plugin::{
    JointBackend, PluginResult, PolicyInfo, Robot, RobotInfo, Split, TaskStatus,
};
use skil_core::types::{
    ActionChunk, CameraExtrinsics, CameraFrame, CameraIntrinsics, Command, DepthImage, ModelLayout,
    RgbImage, RobotDescription, RobotHome, TcpTarget,
};

/// Two revolute joints about z, far limits: the arm of [`LogRobot`].
const LOG_URDF: &str = r#"<robot name="log">
  <link name="base"/><link name="l1"/><link name="tip"/>
  <joint name="a" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-100" upper="100" velocity="1"/></joint>
  <joint name="b" type="revolute"><parent link="l1"/><child link="tip"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-100" upper="100" velocity="1"/></joint>
</robot>"#;

/// A 2-joint robot whose actions are joint deltas.
struct LogRobot;

impl Robot for LogRobot {
    fn info(&self) -> RobotInfo {
        RobotInfo {
            name: "log".into(),
            state_dim: 7,
            action_dim: 2,
        }
    }
    fn description(&self) -> RobotDescription {
        RobotDescription {
            urdf: LOG_URDF.into(),
            urdf_source: "<log>".into(),
            layout: ModelLayout::default(),
            home: RobotHome {
                arm: vec![0.0, 0.0],
                ..RobotHome::default()
            },
            control_period: 0.05,
        }
    }
    fn action_to_command(&mut self, action: &[f32], state: &RobotState) -> PluginResult<Command> {
        let mut c = Command::hold(state);
        // Delta joint action.
        for (t, a) in c.joint_targets.iter_mut().zip(action) {
            *t += f64::from(*a);
        }
        Ok(c)
    }
    /// A marker action, so tests can tell a guarded command's action from the policy's.
    fn action_towards(&self, _: &RobotState, _: &TcpTarget) -> PluginResult<Vec<f32>> {
        Ok(vec![-9.0, -9.0])
    }
}

/// Applies targets exactly and logs them.
struct LogBackend {
    q: Vec<f64>,
    log: Arc<Mutex<Vec<Vec<f64>>>>,
}

impl JointBackend for LogBackend {
    fn name(&self) -> &str {
        "log"
    }
    fn read(&mut self) -> PluginResult<(Vec<f64>, Vec<f64>)> {
        Ok((self.q.clone(), vec![0.0; self.q.len()]))
    }
    fn write(&mut self, targets: &[f64], _: f64) -> PluginResult<()> {
        self.q = targets.to_vec();
        self.log.lock().unwrap().push(self.q.clone());
        Ok(())
    }
    fn reset(&mut self, positions: &[f64]) -> PluginResult<()> {
        self.q = positions.to_vec();
        Ok(())
    }
}

/// Emits chunks of `[+0.1, −0.1]` actions, two per chunk, and counts calls.
struct StepPolicy {
    calls: Arc<Mutex<usize>>,
    fail_at: Option<usize>,
}

impl Policy for StepPolicy {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            obs_horizon: 2,
            action_horizon: 2,
            action_dim: 2,
        }
    }
    fn reset(&mut self) {}
    fn act(&mut self, obs: &ObsWindow) -> PluginResult<ActionChunk> {
        assert_eq!(obs.frames().len(), 2);
        let mut calls = self.calls.lock().unwrap();
        *calls += 1;
        if Some(*calls) == self.fail_at {
            return Err(PluginError::failed("step", "diverged"));
        }
        Ok(ActionChunk::from_raw(2, vec![0.1, -0.1, 0.1, -0.1]).unwrap())
    }
}

/// Succeeds once joint a reaches 0.45; its camera renders a blank 4×4 frame, or fails when
/// `camera` is off.
struct ReachEnv {
    steps: usize,
    q_a: Arc<Mutex<Vec<Vec<f64>>>>,
    camera: bool,
}

impl Environment for ReachEnv {
    fn reset(&mut self, _: &EpisodeSetup) -> PluginResult<()> {
        self.steps = 0;
        Ok(())
    }
    fn render(&mut self) -> PluginResult<CameraFrame> {
        if !self.camera {
            return Err(PluginError::failed("reach", "no camera in this test"));
        }
        Ok(CameraFrame {
            rgb: RgbImage::filled(4, 4, 0),
            depth: DepthImage::filled(4, 4, 1.0),
            segmentation: None,
            labels: None,
            segment_poses: None,
            intrinsics: CameraIntrinsics::from_fov_y(4, 4, 60.0),
            extrinsics: CameraExtrinsics {
                camera_to_base: nalgebra::Isometry3::identity(),
            },
            stamp: 0.0,
        })
    }
    fn step(&mut self, _: f64) -> PluginResult<()> {
        self.steps += 1;
        Ok(())
    }
    fn status(&mut self) -> PluginResult<TaskStatus> {
        let a = self.q_a.lock().unwrap().last().map_or(0.0, |q| q[0]);
        Ok(TaskStatus {
            success: a >= 0.45,
            failed: false,
        })
    }
}

fn setup() -> EpisodeSetup {
    EpisodeSetup {
        seed: 1,
        split: Split::Train,
        situation: 0,
        instance: None,
    }
}

/// Joint positions the test robot was commanded to, in order.
type CommandLog = Arc<Mutex<Vec<Vec<f64>>>>;

fn runtime(fail_at: Option<usize>) -> (Runtime, CommandLog, Arc<Mutex<usize>>) {
    let log = Arc::new(Mutex::new(Vec::new()));
    let calls = Arc::new(Mutex::new(0));
    let rt = Runtime::new(RuntimeConfig {
        control_hz: 20.0,
        max_steps: 50,
        obs_horizon: 2,
        pacing: Pacing::AsFastAsPossible,
    })
    .with_robot(
        Hal::with_backend(
            Box::new(LogRobot),
            Box::new(LogBackend {
                q: vec![],
                log: log.clone(),
            }),
        )
        .unwrap(),
    )
    .with_policy(Box::new(StepPolicy {
        calls: calls.clone(),
        fail_at,
    }));
    (rt, log, calls)
}

#[test]
fn ticks_run_policy_per_chunk_and_apply_commands_in_order() {
    let (mut rt, log, calls) = runtime(None);
    rt.reset_episode(setup()).unwrap();
    for _ in 0..4 {
        assert_eq!(rt.tick(), None);
    }
    // Two actions per chunk: 4 ticks → 2 policy calls; joints integrate the deltas.
    assert_eq!(*calls.lock().unwrap(), 2);
    let log = log.lock().unwrap();
    assert_eq!(log.len(), 4);
    assert!(
        (log[3][0] - 0.4).abs() < 1e-6 && (log[3][1] + 0.4).abs() < 1e-6,
        "{log:?}"
    );
    assert_eq!(rt.world().resource::<Clock>().tick, 4);
    assert!((rt.world().resource::<Clock>().time - 0.2).abs() < 1e-12);
}

#[test]
fn every_set_is_timed_each_tick() {
    let (mut rt, _, _) = runtime(None);
    rt.reset_episode(setup()).unwrap();
    for _ in 0..5 {
        rt.tick();
    }
    for set in SkilSet::ORDER {
        assert_eq!(rt.metrics().set(set).count, 5, "{set:?}");
    }
    assert_eq!(rt.metrics().stage("policy").count, 3);
}

#[test]
fn episode_ends_on_success_and_on_timeout() {
    // +0.1 rad per tick on joint a: the task's 0.45 is passed at the fifth command, and the
    // Evaluate set of that tick ends the episode.
    let (rt, log, calls) = runtime(None);
    let mut rt = rt.with_environment(Box::new(ReachEnv {
        steps: 0,
        q_a: log.clone(),
        camera: true,
    }));
    let s = rt.run_episode(setup()).unwrap();
    assert_eq!(
        s,
        EpisodeSummary {
            end: EpisodeEnd::Success,
            steps: 5
        }
    );
    assert!((log.lock().unwrap()[4][0] - 0.5).abs() < 1e-6);
    assert_eq!(*calls.lock().unwrap(), 3);
    assert_eq!(rt.metrics().stage("render").count, 5);

    let (mut rt, _, _) = runtime(None);
    let s = rt.run_episode(setup()).unwrap();
    assert_eq!(
        s,
        EpisodeSummary {
            end: EpisodeEnd::Timeout,
            steps: 50
        }
    );
}

#[test]
fn a_failing_camera_ends_the_episode_as_a_fault() {
    let (rt, log, _) = runtime(None);
    let mut rt = rt.with_environment(Box::new(ReachEnv {
        steps: 0,
        q_a: log.clone(),
        camera: false,
    }));
    // Camera render fails in this env: the episode ends as a fault in the first tick.
    let s = rt.run_episode(setup()).unwrap();
    assert!(
        matches!(&s.end, EpisodeEnd::Fault(m) if m.contains("camera render")),
        "{s:?}"
    );
    assert_eq!(s.steps, 1);
    assert_eq!(rt.metrics().counter("plugin_error"), 1);
}

#[test]
fn policy_error_mid_episode_fails_the_episode_with_the_reason() {
    let (mut rt, _, _) = runtime(Some(2));
    let s = rt.run_episode(setup()).unwrap();
    assert_eq!(s.steps, 3);
    let EpisodeEnd::Fault(reason) = s.end else {
        panic!("{s:?}")
    };
    assert_eq!(reason, "decide set: policy: plugin `step` failed: diverged");
    // The next episode runs normally.
    assert_eq!(rt.run_episode(setup()).unwrap().end, EpisodeEnd::Timeout);
}

/// Rejects any target beyond ±0.25 rad.
struct LimitGuard;
impl CommandGuard for LimitGuard {
    fn check(&mut self, _: &RobotState, c: &Command) -> skil_safety::Verdict {
        if c.joint_targets.iter().any(|q| q.abs() > 0.25) {
            skil_safety::Verdict::Reject {
                reason: skil_safety::Rejection::Other("beyond ±0.25".into()),
            }
        } else {
            skil_safety::Verdict::Accept
        }
    }
}

#[test]
fn rejected_commands_hold_the_last_safe_one() {
    let (rt, log, _) = runtime(None);
    let mut rt = rt.with_guard(Box::new(LimitGuard));
    rt.reset_episode(setup()).unwrap();
    for _ in 0..5 {
        rt.tick();
    }
    let log = log.lock().unwrap();
    // 0.1, 0.2 accepted; 0.3 rejected → hold 0.2 (the robot is at 0.2, so 0.3 again next tick).
    let a: Vec<f64> = log.iter().map(|q| (q[0] * 10.0).round() / 10.0).collect();
    assert_eq!(a, [0.1, 0.2, 0.2, 0.2, 0.2]);
    assert_eq!(rt.metrics().counter("guard_reject"), 3);
    // By kind: the counters under the prefix add up to the total.
    let by_kind: u64 = rt
        .metrics()
        .counters()
        .iter()
        .filter(|(k, _)| k.starts_with(crate::GUARD_REJECT_PREFIX))
        .map(|(_, n)| n)
        .sum();
    assert_eq!(by_kind, 3);
    assert_eq!(rt.metrics().counter("guard_reject.other"), 3);
}

/// Refuses joint targets beyond ±0.25 rad and gripper widths under `min_width`.
struct ArmAndGripperGuard {
    min_width: f64,
}
impl CommandGuard for ArmAndGripperGuard {
    fn check(&mut self, s: &RobotState, c: &Command) -> skil_safety::Verdict {
        let narrow = matches!(c.gripper, Some(skil_core::types::GripperCommand::Width(w)) if w < self.min_width);
        if narrow {
            return skil_safety::Verdict::Reject {
                reason: skil_safety::Rejection::Other("too narrow".into()),
            };
        }
        LimitGuard.check(s, c)
    }
}

#[test]
fn a_refused_arm_motion_still_applies_an_acceptable_gripper_command() {
    use skil_core::types::GripperCommand::Width;
    let state = RobotState::zeros(2);
    let mut held = Command::hold(&state);
    held.joint_targets = vec![0.2, 0.0];
    held.gripper = Some(Width(0.08));
    let mut closing = held.clone();
    closing.joint_targets = vec![0.3, 0.0];
    closing.gripper = Some(Width(0.02));
    let mut guard = ArmAndGripperGuard { min_width: 0.0 };
    assert!(matches!(
        guard.check(&state, &closing),
        skil_safety::Verdict::Reject { .. }
    ));
    // The arm holds its safe target; the fingers close.
    let applied = crate::systems::with_proposed_gripper(&mut guard, &state, &held, &closing)
        .expect("the gripper part is safe");
    assert_eq!(applied.joint_targets, [0.2, 0.0]);
    assert_eq!(applied.gripper, Some(Width(0.02)));
    // A gripper command the guard refuses on its own is not applied.
    let mut strict = ArmAndGripperGuard { min_width: 0.05 };
    assert_eq!(
        crate::systems::with_proposed_gripper(&mut strict, &state, &held, &closing),
        None
    );
    // Nothing to apply when the gripper command is the held one's, or absent.
    let mut same = closing.clone();
    same.gripper = held.gripper;
    assert_eq!(
        crate::systems::with_proposed_gripper(&mut guard, &state, &held, &same),
        None
    );
    same.gripper = None;
    assert_eq!(
        crate::systems::with_proposed_gripper(&mut guard, &state, &held, &same),
        None
    );
}

#[test]
fn the_recorder_appends_each_tick_frame_state_and_action() {
    let (rt, log, _) = runtime(None);
    let mut rt = rt.with_environment(Box::new(ReachEnv {
        steps: 0,
        q_a: log.clone(),
        camera: true,
    }));
    rt.record_episodes(Some(RecordLayout {
        width: 4,
        height: 4,
        state_dim: 7,
        action_dim: Some(2),
        segmentation: false,
    }));
    let s = rt.run_episode(setup()).unwrap();
    assert_eq!(s.end, EpisodeEnd::Success);
    let data = rt.take_recording().expect("recording is on");
    // One entry per executed tick, the success tick included.
    assert_eq!(data.frames(), 5);
    for t in 0..5 {
        assert_eq!(data.action_at(t), Some(&[0.1f32, -0.1][..]), "tick {t}");
    }
    // The state is the one the tick's Sense read, before its action: the TCP pose of the
    // arm's URDF (the tip 0.5 m out along x at home; joint b turns it back, so the orientation
    // stays the identity), then after one action of +0.1 rad on joint a.
    assert_eq!(data.state_at(0), &[0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let after = data.state_at(1);
    let expected = [0.5 * 0.1f32.cos(), 0.5 * 0.1f32.sin()];
    assert!(
        (after[0] - expected[0]).abs() < 1e-5 && (after[1] - expected[1]).abs() < 1e-5,
        "tick 1 state {after:?}, expected the tip at {expected:?}"
    );
    assert!(rt.take_recording().is_none(), "taken once");
    // The next episode starts a fresh recording; without recording on there is none.
    rt.reset_episode(setup()).unwrap();
    rt.tick();
    assert_eq!(rt.take_recording().map(|d| d.frames()), Some(1));
    rt.record_episodes(None);
    rt.run_episode(setup()).unwrap();
    assert!(rt.take_recording().is_none());
}

#[test]
fn the_last_rejection_is_kept_for_the_episode() {
    let (rt, _, _) = runtime(None);
    let mut rt = rt.with_guard(Box::new(LimitGuard));
    rt.reset_episode(setup()).unwrap();
    for _ in 0..3 {
        rt.tick();
    }
    assert!(rt.last_rejection().is_some_and(|r| r.contains("±0.25")));
    assert_eq!(rt.last_action(), Some(&vec![0.1f32, -0.1]));
    rt.reset_episode(setup()).unwrap();
    assert_eq!(rt.last_rejection(), None);
}

/// An environment that executes actions itself and logs those it is given.
struct ActionEnv {
    applied: Arc<Mutex<Vec<Vec<f32>>>>,
}

impl Environment for ActionEnv {
    fn reset(&mut self, _: &EpisodeSetup) -> PluginResult<()> {
        Ok(())
    }
    fn render(&mut self) -> PluginResult<CameraFrame> {
        ReachEnv {
            steps: 0,
            q_a: Arc::default(),
            camera: true,
        }
        .render()
    }
    fn step(&mut self, _: f64) -> PluginResult<()> {
        Ok(())
    }
    fn status(&mut self) -> PluginResult<TaskStatus> {
        Ok(TaskStatus::default())
    }
    fn takes_actions(&self) -> bool {
        true
    }
    fn apply_action(&mut self, action: &[f32]) -> PluginResult<()> {
        self.applied.lock().unwrap().push(action.to_vec());
        Ok(())
    }
}

#[test]
fn an_environment_that_takes_actions_gets_the_policys_or_the_guarded_commands_action() {
    let (rt, _, _) = runtime(None);
    let applied = Arc::new(Mutex::new(Vec::new()));
    let mut rt = rt
        .with_guard(Box::new(LimitGuard))
        .with_environment(Box::new(ActionEnv {
            applied: applied.clone(),
        }));
    rt.reset_episode(setup()).unwrap();
    for _ in 0..3 {
        rt.tick();
    }
    // Ticks 1 and 2 pass the guard: the policy's action. Tick 3 is rejected: the action of the
    // held command, from `Robot::action_towards` (the test robot's marker).
    let applied = applied.lock().unwrap();
    assert_eq!(
        *applied,
        [vec![0.1, -0.1], vec![0.1, -0.1], vec![-9.0, -9.0]]
    );
}

/// Sleeps `delay` per call and plans 8 actions whose first value is the tick each is for
/// (÷ 1000, a small joint step), counted from the newest observation's tick.
struct SlowPlanner {
    delay: std::time::Duration,
    dt: f64,
}

impl Policy for SlowPlanner {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            obs_horizon: 2,
            action_horizon: 8,
            action_dim: 2,
        }
    }
    fn reset(&mut self) {}
    fn act(&mut self, obs: &ObsWindow) -> PluginResult<ActionChunk> {
        std::thread::sleep(self.delay);
        let newest = obs.frames().last().expect("a frame").stamp;
        let tick = (newest / self.dt).round() as f32;
        let data = (0..8)
            .flat_map(|t| [(tick + t as f32) / 1000.0, 0.0])
            .collect();
        Ok(ActionChunk::from_raw(2, data).unwrap())
    }
}

#[test]
fn asynchronous_inference_keeps_the_tick_rate_and_time_aligns_each_chunk() {
    let hz = 100.0;
    let dt = 1.0 / hz;
    let mut rt = Runtime::new(RuntimeConfig {
        control_hz: hz,
        max_steps: 60,
        obs_horizon: 2,
        pacing: Pacing::RealTime,
    })
    .with_robot(
        Hal::with_backend(
            Box::new(LogRobot),
            Box::new(LogBackend {
                q: vec![],
                log: Arc::default(),
            }),
        )
        .unwrap(),
    )
    // 35 ms per chunk: 3.5 ticks of 10 ms.
    .with_policy(Box::new(SlowPlanner {
        delay: std::time::Duration::from_millis(35),
        dt,
    }))
    .with_async_inference();
    rt.reset_episode(setup()).unwrap();
    let mut executed = Vec::new();
    let mut starts = Vec::new();
    loop {
        let t0 = std::time::Instant::now();
        let end = rt.tick();
        starts.push(t0);
        let tick = rt.world().resource::<Clock>().tick - 1;
        if let Some(a) = rt
            .world()
            .get::<DecidedAction>(rt.robot_entity())
            .and_then(|d| d.0.clone())
        {
            executed.push((tick, (a[0] * 1000.0).round()));
        }
        if end.is_some() {
            break;
        }
    }
    // Every executed action was planned for the tick that executed it.
    assert!(executed.len() > 30, "{executed:?}");
    for (tick, planned) in &executed {
        assert_eq!(*planned, *tick as f32, "{executed:?}");
    }
    // The first ticks wait for the first chunk; later chunks replace the queue in time.
    assert!(rt.metrics().counter("async_idle_ticks") >= 3);
    assert!(rt.metrics().counter(crate::ASYNC_STALE_ACTIONS) > 0);
    // The tick never waited for the 35 ms policy: intervals stay near 10 ms.
    let worst = starts
        .windows(2)
        .map(|w| (w[1] - w[0]).as_secs_f64())
        .fold(0.0, f64::max);
    assert!(worst < 0.03, "a tick interval of {:.1} ms", worst * 1e3);
}
