//! What the bridge adds to an env's step: `Step` round trips on loopback against a server skil
//! launches, minus the time the env itself spent (`StepReply.env_seconds`: its physics step and
//! render). The rest is building and encoding the messages on both sides, the transport, and
//! skil's checks and conversion of the observation.
//!
//! ```sh
//! cargo run --release -p skil-bridge --example step_overhead -- \
//!     "python3 -m skil_bridge.metaworld --task button-press-v3 --size 128 --port {port}" 300
//! ```

use std::time::{Duration, Instant};

use skil_bridge::remote_env::Follow;
use skil_bridge::{RemoteEnvironment, RemoteSettings};
use skil_core::plugin::{Environment, EpisodeSetup, Split};

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

fn summary(name: &str, mut v: Vec<f64>) {
    v.sort_by(f64::total_cmp);
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    println!(
        "| {name} | {:.3} | {:.3} | {:.3} | {} |",
        percentile(&v, 0.5) * 1e3,
        percentile(&v, 0.99) * 1e3,
        mean * 1e3,
        v.len()
    );
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let launch = args
        .next()
        .ok_or("usage: step_overhead \"LAUNCH COMMAND with {port}\" [STEPS]")?;
    let steps: usize = args.next().map_or(Ok(300), |s| s.parse())?;
    let mut env = RemoteEnvironment::connect(RemoteSettings {
        address: "127.0.0.1:{port}".into(),
        launch: Some(launch.clone()),
        camera: None,
        call_timeout: Duration::from_secs(60),
        startup_timeout: Duration::from_secs(120),
        restarts: 0,
        follow: Follow::Joints,
    })?;
    let info = env.info();
    let camera = &info.cameras[0];
    let zero = vec![0.0f32; info.action.dim];
    let (mut rtt, mut own, mut overhead) = (Vec::new(), Vec::new(), Vec::new());
    let mut small = Vec::new();
    let handle = env.handle();
    let mut seed = 0;
    env.reset(&EpisodeSetup {
        seed,
        split: Split::Train,
        situation: 0,
        instance: None,
    })?;
    while rtt.len() < steps {
        env.apply_action(&zero)?;
        let t0 = Instant::now();
        env.step(1.0 / info.control_hz)?;
        // The frame the runtime would render this tick, converted and checked.
        let frame = env.render()?;
        let total = t0.elapsed().as_secs_f64();

        let env_s = env
            .last_env_seconds()
            .ok_or("the server does not report env_seconds")?;
        rtt.push(total);
        own.push(env_s);
        overhead.push(total - env_s);
        assert_eq!(frame.rgb.width(), camera.intrinsics.width);
        let status = env.status()?;
        if info.has_expert && !(status.failed || status.success) {
            // A call with small messages both ways: the floor of one gRPC round trip.
            let t2 = Instant::now();
            handle.expert_action()?;
            small.push(t2.elapsed().as_secs_f64());
        }
        if status.failed || status.success {
            seed += 1;
            env.reset(&EpisodeSetup {
                seed,
                split: Split::Train,
                situation: 0,
                instance: None,
            })?;
        }
    }
    println!(
        "{} ({}), camera {}×{} RGB-D{}; {steps} steps\n",
        info.task,
        info.server,
        camera.intrinsics.width,
        camera.intrinsics.height,
        if camera.segmentation {
            " + segmentation"
        } else {
            ""
        }
    );
    println!("| per step | p50 ms | p99 ms | mean ms | samples |\n|---|---|---|---|---|");
    summary("Step round trip + frame conversion", rtt);
    summary("the env's own step + render (env_seconds)", own);
    summary("added by the bridge", overhead);
    if !small.is_empty() {
        summary("ExpertAction round trip (small messages)", small);
    }
    Ok(())
}
