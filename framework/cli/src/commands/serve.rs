//! `skil serve CHECKPOINT --spec SPEC`: the trained policy behind the gRPC `PolicyService`
//! (`proto/skil/v1/policy.proto`), for a robot stack in another language to call
//! (`skil_bridge.PolicyClient` in Python). Runs until interrupted (Ctrl-C or SIGTERM).

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use skil_bridge::PolicyServer;
use skil_pipeline::Pipeline;

/// Arguments of `skil serve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The trained policy (`policy.safetensors`).
    #[arg(value_name = "CHECKPOINT")]
    checkpoint: PathBuf,
    /// The task spec it was trained on.
    #[arg(long, value_name = "SPEC")]
    spec: PathBuf,
    /// The keypoint reference (default: as `skil eval` finds it).
    #[arg(long, value_name = "FILE")]
    reference: Option<PathBuf>,
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1")]
    host: std::net::IpAddr,
    /// Port to listen on.
    #[arg(long, default_value_t = 50051)]
    port: u16,
    #[command(flatten)]
    pub overrides: super::spec_args::SpecOverrides,
}

/// Loads the policy and serves it until interrupted.
pub fn run(args: &Args, pipeline: Pipeline) -> anyhow::Result<ExitCode> {
    let served = skil_pipeline::serve::served_policy(
        &pipeline,
        &args.spec,
        &args.checkpoint,
        args.reference.as_deref(),
    )?;
    let d = served.description.clone();
    let server = PolicyServer::new(skil_pipeline::serve::loader(pipeline), Some(served));
    let address = SocketAddr::new(args.host, args.port);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("cannot start the server's I/O runtime")?;
    runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind(address)
            .await
            .with_context(|| format!("cannot listen on {address}"))?;
        let bound = listener.local_addr()?;
        eprintln!(
            "skil serve: {} policy of task {:?} (T_o {}, T_a {}, {} keypoints) on {bound}",
            d.policy, d.task, d.obs_horizon, d.action_horizon, d.keypoints
        );
        server
            .serve_with_listener(listener, shutdown_signal())
            .await
            .context("the policy server failed")
    })?;
    Ok(ExitCode::SUCCESS)
}

/// Completes on Ctrl-C or SIGTERM.
async fn shutdown_signal() {
    let mut term = match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
        Ok(s) => s,
        Err(_) => {
            let _ = tokio::signal::ctrl_c().await;
            return;
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term.recv() => {}
    }
}
