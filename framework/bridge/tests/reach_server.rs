//! The remote environment against a real `EnvService` server: `python -m skil_bridge.envs.reach`,
//! started by skil, driven through the runtime with its own scripted expert, and broken on
//! purpose (killed, hung, sending a malformed observation) to check that each fault ends only
//! its episode, with the reason, and that the next episode runs on a restarted server.
//!
//! Needs Python with `python/skil_bridge` importable (`pip install -e python/`, or the
//! `PYTHONPATH` these tests set). Without it the tests say so and pass, unless
//! `SKIL_REQUIRE_PYTHON_BRIDGE=1` (as CI sets) makes that a failure.

use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use skil_bridge::remote_env::Follow;
use skil_bridge::{RemoteEnvironment, RemoteExpert, RemoteSettings};
use skil_core::plugin::{Environment, EpisodeSetup, Registry, Split};
use skil_core::spec::TaskSpec;
use skil_runtime::{EpisodeEnd, Runtime, SensedState, Supplied};

fn python_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../python")
}

/// The command that runs the reach server with `flags`, or `None` (after saying why) when
/// Python cannot import the package.
fn reach_command(flags: &str) -> Option<String> {
    let dir = python_dir();
    let ok = Command::new("python3")
        .args(["-c", "import skil_bridge.envs.reach"])
        .env("PYTHONPATH", &dir)
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        let msg = format!(
            "python3 cannot import skil_bridge (PYTHONPATH={}): run `pip install -e python/`",
            dir.display()
        );
        if std::env::var("SKIL_REQUIRE_PYTHON_BRIDGE").is_ok_and(|v| v == "1") {
            panic!("{msg}");
        }
        eprintln!("skipped: {msg}");
        return None;
    }
    Some(format!(
        "env PYTHONPATH={} python3 -m skil_bridge.envs.reach --port {{port}} {flags}",
        dir.display()
    ))
}

fn settings(launch: String, call_timeout_s: f64) -> RemoteSettings {
    RemoteSettings {
        address: "127.0.0.1:{port}".into(),
        launch: Some(launch),
        camera: None,
        call_timeout: Duration::from_secs_f64(call_timeout_s),
        startup_timeout: Duration::from_secs(60),
        restarts: 3,
        follow: Follow::Joints,
    }
}

const SPEC: &str = r#"
[task]
name = "reach"
max_steps = 150
control_hz = 80

[robot]
plugin = "sawyer-sim"

[safety]
workspace = { min = [-0.25, 0.45, 0.05], max = [0.25, 0.95, 0.6] }
"#;

/// A runtime on the server of `launch` with its expert as the policy.
fn expert_runtime(launch: String, call_timeout_s: f64) -> Runtime {
    expert_runtime_following(launch, call_timeout_s, Follow::Joints)
}

/// [`expert_runtime`] with skil's robot model following the env as `follow` says.
fn expert_runtime_following(launch: String, call_timeout_s: f64, follow: Follow) -> Runtime {
    let registry = Registry::new();
    skil_robot_sawyer_sim::register(&registry).expect("sawyer");
    let spec = TaskSpec::parse_str(SPEC, std::path::Path::new("reach.toml")).expect("spec parses");
    let mut settings = settings(launch, call_timeout_s);
    settings.follow = follow;
    let env = RemoteEnvironment::connect(settings).expect("server starts");
    let expert = RemoteExpert::new(env.handle()).expect("the reach server has an expert");
    Runtime::from_spec_with(
        &spec,
        &registry,
        Supplied {
            environment: Some(Box::new(env)),
            policy: Some(Box::new(expert)),
        },
    )
    .expect("runtime")
}

fn setup(seed: u64) -> EpisodeSetup {
    EpisodeSetup {
        seed,
        split: Split::Train,
        situation: 0,
        instance: None,
    }
}

fn run(rt: &mut Runtime, seed: u64) -> (EpisodeEnd, u64) {
    let report = rt.run_episode(setup(seed)).expect("episode runs");
    (report.end, report.steps)
}

#[test]
fn the_servers_expert_reaches_the_target_through_the_runtime() {
    let Some(launch) = reach_command("") else {
        return;
    };
    let mut rt = expert_runtime(launch, 10.0);
    for seed in 0..3 {
        let (end, steps) = run(&mut rt, seed);
        assert_eq!(end, EpisodeEnd::Success, "seed {seed} after {steps} steps");
    }
    let frame = rt.latest_frame().expect("a frame");
    assert_eq!((frame.rgb.width(), frame.rgb.height()), (64, 64));
    let labels = frame.labels.as_ref().expect("labels");
    assert!(labels.ids_of("target").is_ok(), "{labels:?}");
    assert!(frame.segmentation.is_some());
    // Each tick took one Step: the physics stage is the server's step.
    assert!(rt.metrics().stage("physics").count > 0);
}

/// Runs episodes until one ends otherwise than in success, and returns that end, then checks
/// that the next episode (on a restarted server) succeeds.
fn fault_then_recovery(flags: &str, call_timeout_s: f64) -> String {
    let Some(launch) = reach_command(flags) else {
        return String::new();
    };
    let mut rt = expert_runtime(launch, call_timeout_s);
    let mut seed = 0;
    let reason = loop {
        let (end, _) = run(&mut rt, seed);
        seed += 1;
        match end {
            EpisodeEnd::Success => assert!(seed < 10, "no fault in {seed} episodes"),
            EpisodeEnd::Fault(reason) => break reason,
            other => panic!("episode {seed} ended with {other:?}, expected success or a fault"),
        }
    };
    let (end, _) = run(&mut rt, seed);
    assert_eq!(end, EpisodeEnd::Success, "after the fault ({reason})");
    reason
}

#[test]
fn a_server_that_dies_mid_episode_ends_that_episode_and_is_restarted() {
    // The expert needs a few dozen steps per episode: step 60 of the process falls in its
    // second episode; the restarted server (a new process) counts again from zero.
    let reason = fault_then_recovery("--die-at-step 60", 10.0);
    if reason.is_empty() {
        return;
    }
    assert!(reason.contains("Step"), "{reason}");
    assert!(
        reason.contains("exited"),
        "the reason names the exit: {reason}"
    );
}

#[test]
fn a_hung_server_meets_the_call_deadline_and_is_restarted() {
    let reason = fault_then_recovery("--hang-at-step 60", 1.0);
    if reason.is_empty() {
        return;
    }
    assert!(reason.contains("no answer within 1.0 s"), "{reason}");
}

#[test]
fn a_malformed_observation_is_refused_naming_the_field() {
    let reason = fault_then_recovery(
        "--bad-observation-at-step 60 --bad-kind wrong-image-size",
        10.0,
    );
    if reason.is_empty() {
        return;
    }
    assert!(
        reason.contains("StepReply.observation.cameras[0].rgb"),
        "{reason}"
    );
    let reason = fault_then_recovery("--bad-observation-at-step 60 --bad-kind nan-state", 10.0);
    assert!(
        reason.contains("StepReply.observation.robot.state["),
        "{reason}"
    );
}

#[test]
fn an_action_of_the_wrong_length_is_refused_before_it_is_sent() {
    let Some(launch) = reach_command("") else {
        return;
    };
    let mut env = RemoteEnvironment::connect(settings(launch, 10.0)).expect("server starts");
    env.reset(&setup(0)).expect("reset");
    let e = env.apply_action(&[0.0, 0.0, 0.0]).unwrap_err().to_string();
    assert!(
        e.contains("StepRequest.action: has 3 values, the action space has 4"),
        "{e}"
    );
    let e = env
        .apply_action(&[0.0, f32::NAN, 0.0, 0.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("StepRequest.action[1]"), "{e}");
    // A good action goes through, and the episode goes on.
    env.apply_action(&[0.1, 0.0, 0.0, -1.0])
        .expect("a good action");
    env.step(1.0 / 80.0).expect("step");
}

#[test]
fn a_server_that_never_becomes_ready_is_an_error_with_its_output() {
    let Some(_) = reach_command("") else { return };
    let mut s = settings(
        "python3 -c \"import sys; print('no server here', file=sys.stderr); sys.exit(4)\"".into(),
        1.0,
    );
    s.startup_timeout = Duration::from_secs(20);
    let e = RemoteEnvironment::connect(s).unwrap_err().to_string();
    assert!(e.contains("exited before it was ready"), "{e}");
    assert!(
        e.contains("no server here"),
        "the server's output is in the error: {e}"
    );
}

#[test]
fn with_robot_state_tcp_the_robot_model_follows_the_measured_hand() {
    let Some(launch) = reach_command("") else {
        return;
    };
    let mut rt = expert_runtime_following(launch, 10.0, Follow::Tcp);
    rt.reset_episode(setup(0)).expect("reset");
    let mut worst: f64 = 0.0;
    let end = loop {
        let end = rt.tick();
        // The TCP of skil's model, fitted to the measured hand, against the hand's true pose
        // (segment 2 of the reach env). The hand starts at (0, 0.6, 0.2), which is not where
        // skil's Sawyer would be on its own.
        let tcp = rt
            .world()
            .get::<SensedState>(rt.robot_entity())
            .expect("state")
            .0
            .ee_pose
            .translation
            .vector;
        let frame = rt.latest_frame().expect("frame");
        let hand = frame
            .segment_poses
            .as_ref()
            .and_then(|p| p.get(2))
            .expect("the hand's pose")
            .translation
            .vector;
        worst = worst.max((tcp - hand).norm());
        if let Some(end) = end {
            break end;
        }
    };
    assert_eq!(end, EpisodeEnd::Success);
    // IK's position tolerance is 1 mm; the state is read before the tick's step.
    assert!(worst < 2e-3, "the TCP state was {worst:.4} m from the hand");
    // The fitted arm's joint speeds are not the robot's: the guard passes the expert's commands
    // as they are (it checks the workspace and collisions).
    let m = rt.metrics();
    assert_eq!(
        (m.counter("guard_clamp"), m.counter("guard_reject")),
        (0, 0),
        "{:?}",
        m.counters()
    );
}
