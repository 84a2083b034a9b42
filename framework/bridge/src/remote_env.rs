//! [`RemoteEnvironment`]: the environment plugin `remote`, an `EnvService` server driven one
//! `Step` per control tick.
//!
//! The latest reply is the environment's state between calls: `render` converts its camera
//! observation, the [`RemoteJoints`] backend reads its joints, `status` its success flags. The
//! action of a tick reaches the server with that tick's `Step` (after the guard, through
//! [`Environment::apply_action`]).
//!
//! **Faults.** A call that fails, times out (`call_timeout_s`) or returns a malformed message
//! ends the episode as a fault with the reason. A broken connection is rebuilt at the next
//! `reset`: a server skil launched is stopped (its whole process group) and started again, up to
//! `restarts` times in a row; a server skil did not launch is reconnected to. The server's
//! description must not change across restarts.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use skil_core::plugin::{
    Environment, EnvironmentCamera, EpisodeSetup, JointBackend, ParamDoc, ParamReader, PluginError,
    PluginResult, Split, TaskStatus,
};
use skil_core::types::{CameraFrame, RobotDescription};

use crate::client::EnvClient;
use crate::convert::{self, EnvInfo, RobotReading};
use crate::error::{BridgeError, BridgeResult};
use crate::launch::{ServerProcess, free_port};
use crate::proto;

/// The registered plugin name (`[task] environment = "remote"`).
pub const PLUGIN_NAME: &str = "remote";

/// How often a starting server is asked whether it is ready.
const READY_POLL: Duration = Duration::from_millis(100);

/// `[task.params]` of the remote environment.
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteSettings {
    /// `host:port` of the server; `{port}` stands for a free port skil picks (with `launch`).
    pub address: String,
    /// The command that starts the server, `{port}` replaced; `None`: the server runs already.
    pub launch: Option<String>,
    /// The camera to use, by name; `None`: the first.
    pub camera: Option<String>,
    /// Deadline of every call.
    pub call_timeout: Duration,
    /// How long a launched server may take to answer `Describe`.
    pub startup_timeout: Duration,
    /// Restarts in a row before a broken server is an error of the run.
    pub restarts: usize,
    /// How skil's robot model follows the env's robot.
    pub follow: Follow,
}

/// How skil's robot model (the robot plugin's URDF: the guard's and the TCP state's model)
/// follows the robot of a remote env (`task.params.robot_state`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Follow {
    /// `"joints"`: the env's measured joints, mapped by name (the URDF is the env's robot). An
    /// env that declares no joints leaves the model on its own commands.
    Joints,
    /// `"tcp"`: the arm is fitted by IK to the env's measured TCP pose, and the fingers to its
    /// gripper opening, each observation (the env's robot is kinematically not the URDF's,
    /// e.g. MetaWorld's mocap-driven Sawyer).
    Tcp,
}

impl RemoteSettings {
    /// Reads `[task.params]` (`prefix` names it in errors).
    pub fn from_params(table: &toml::Table, prefix: &str) -> PluginResult<Self> {
        let mut p = ParamReader::new(table, prefix);
        let launch = p.str_opt("launch")?.map(str::to_string);
        let address = match (p.str_opt("address")?, &launch) {
            (Some(a), _) => a.to_string(),
            (None, Some(_)) => "127.0.0.1:{port}".to_string(),
            (None, None) => {
                return Err(p.invalid(
                    "address",
                    "the remote environment needs `address = \"host:port\"` (a running server) \
                     or `launch = \"command --port {port}\"` (a server skil starts)",
                ));
            }
        };
        if address.contains("{port}") && launch.is_none() {
            return Err(p.invalid(
                "address",
                "`{port}` is a port skil picks for a server it launches; without `launch` give \
                 the server's port",
            ));
        }
        let seconds = |p: &mut ParamReader<'_>, key: &'static str, default: f64| {
            let s = p.f64(key, default)?;
            if !(s.is_finite() && s > 0.0) {
                return Err(p.invalid(key, format!("must be > 0 seconds, got {s}")));
            }
            Ok(Duration::from_secs_f64(s))
        };
        let call_timeout = seconds(&mut p, "call_timeout_s", 10.0)?;
        let startup_timeout = seconds(&mut p, "startup_timeout_s", 120.0)?;
        let restarts = p.usize("restarts", 3)?;
        let camera = p.str_opt("camera")?.map(str::to_string);
        let follow = match p.str("robot_state", "joints")? {
            "joints" => Follow::Joints,
            "tcp" => Follow::Tcp,
            other => {
                return Err(p.invalid(
                    "robot_state",
                    format!("is {other:?}; expected \"joints\" or \"tcp\""),
                ));
            }
        };
        p.finish()?;
        Ok(Self {
            address,
            launch,
            camera,
            call_timeout,
            startup_timeout,
            restarts,
            follow,
        })
    }

    /// The parameters' documentation, for `skil plugins`.
    pub fn docs() -> Vec<ParamDoc> {
        vec![
            ParamDoc::new(
                "address",
                "string, host:port",
                "127.0.0.1:{port} with launch",
                "the EnvService server; {port} is a free port skil picks for a server it launches",
            ),
            ParamDoc::new(
                "launch",
                "string, a command line",
                "none",
                "starts the server ({port} replaced); skil stops it at the end and restarts it \
                 after a crash",
            ),
            ParamDoc::new(
                "camera",
                "string",
                "the first",
                "the env's camera to use, by name",
            ),
            ParamDoc::new(
                "call_timeout_s",
                "float > 0, seconds",
                "10",
                "deadline of every call; a server that does not answer in time ends the episode",
            ),
            ParamDoc::new(
                "startup_timeout_s",
                "float > 0, seconds",
                "120",
                "how long a launched server may take to become ready",
            ),
            ParamDoc::new(
                "robot_state",
                "\"joints\" | \"tcp\"",
                "joints",
                "joints: the env's measured joints drive skil's robot model (its URDF is the env's \
                 robot); tcp: the model's arm is fitted by IK to the env's measured TCP",
            ),
            ParamDoc::new(
                "restarts",
                "integer ≥ 0",
                "3",
                "restarts in a row after which a broken server fails the run",
            ),
        ]
    }
}

/// A live connection: the client and, when skil launched it, the server's process.
#[derive(Debug)]
struct Link {
    client: EnvClient,
    process: Option<ServerProcess>,
}

impl Link {
    /// `error`, with the server's exit status and last output when skil launched it.
    fn explain(&mut self, error: BridgeError) -> BridgeError {
        match (&mut self.process, error.breaks_connection()) {
            (Some(p), true) => p.failure(&error.to_string()),
            _ => error,
        }
    }
}

/// The state the environment, its joint backend and its expert share.
#[derive(Debug)]
struct Shared {
    settings: RemoteSettings,
    info: EnvInfo,
    camera: usize,
    link: Option<Link>,
    broken: Option<String>,
    restarts_in_a_row: usize,
    last: Option<proto::StepReply>,
    frame: Option<CameraFrame>,
    reading: RobotReading,
    /// For each full-configuration joint of the robot, its index in `info.joint_names`.
    joint_map: Option<Vec<usize>>,
    action: Option<Vec<f32>>,
    joint_targets: Vec<f64>,
}

/// A handle to a remote environment's connection, shared by the environment, its joint backend
/// and its expert.
#[derive(Debug, Clone)]
pub struct RemoteHandle(Arc<Mutex<Shared>>);

impl RemoteHandle {
    fn lock(&self) -> MutexGuard<'_, Shared> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// What the server declared.
    pub fn info(&self) -> EnvInfo {
        self.lock().info.clone()
    }

    /// The scripted expert's action for the current state (`ExpertAction`), checked against
    /// the action space.
    pub fn expert_action(&self) -> BridgeResult<Vec<f32>> {
        let mut s = self.lock();
        let reply = s.call(|c| c.expert_action())?;
        s.check_action("ExpertActionReply.action", &reply.action)?;
        Ok(reply.action)
    }
}

impl Shared {
    /// Runs `f` on the live link; an error that breaks the connection marks it broken.
    fn call<T>(&mut self, f: impl FnOnce(&mut EnvClient) -> BridgeResult<T>) -> BridgeResult<T> {
        let link = self.link.as_mut().ok_or_else(|| BridgeError::Connect {
            address: self.settings.address.clone(),
            message: format!(
                "the connection broke earlier ({}); it is rebuilt at the next episode",
                self.broken.as_deref().unwrap_or("unknown reason")
            ),
        })?;
        match f(&mut link.client) {
            Ok(v) => Ok(v),
            Err(e) => {
                let e = link.explain(e);
                if e.breaks_connection() {
                    self.mark_broken(&e);
                }
                Err(e)
            }
        }
    }

    fn mark_broken(&mut self, e: &BridgeError) {
        tracing::warn!(error = %e, "the env server connection broke");
        self.broken = Some(e.to_string());
        // Dropping the link stops a launched server (a hung one too).
        self.link = None;
        self.last = None;
        self.frame = None;
    }

    fn check_action(&self, field: &str, action: &[f32]) -> BridgeResult<()> {
        let a = &self.info.action;
        if action.len() != a.dim {
            return Err(BridgeError::wire(
                field,
                format!(
                    "has {} values, the action space has {}",
                    action.len(),
                    a.dim
                ),
            ));
        }
        if let Some(i) = action.iter().position(|x| !x.is_finite()) {
            return Err(BridgeError::wire(
                format!("{field}[{i}]"),
                format!("is {}, expected a finite number", action[i]),
            ));
        }
        Ok(())
    }

    /// Checks a reply and makes it the current state.
    fn accept(&mut self, call: &str, reply: proto::StepReply) -> BridgeResult<()> {
        let field = format!("{call}.observation");
        let obs = reply
            .observation
            .as_ref()
            .ok_or_else(|| BridgeError::wire(&field, "missing"))?;
        if obs.cameras.len() != self.info.cameras.len() {
            return Err(BridgeError::wire(
                format!("{field}.cameras"),
                format!(
                    "has {} cameras, Describe declared {}",
                    obs.cameras.len(),
                    self.info.cameras.len()
                ),
            ));
        }
        let i = self.camera;
        let frame = convert::frame_from(
            &format!("{field}.cameras[{i}]"),
            &obs.cameras[i],
            &self.info.cameras[i],
            &self.info.labels,
            obs.time,
        )?;
        let reading =
            convert::robot_from(&format!("{field}.robot"), obs.robot.as_ref(), &self.info)?;
        self.frame = Some(frame);
        self.reading = reading;
        self.last = Some(reply);
        Ok(())
    }

    /// Makes sure a link is live: connects (launching the server first when configured) or
    /// rebuilds a broken one.
    fn ensure_link(&mut self) -> BridgeResult<()> {
        if self.link.is_some() {
            return Ok(());
        }
        if self.broken.is_some() {
            if self.restarts_in_a_row >= self.settings.restarts {
                return Err(BridgeError::Server {
                    command: self.settings.launch.clone().unwrap_or_default(),
                    message: format!(
                        "gave up after {} restarts in a row; the last failure: {}",
                        self.restarts_in_a_row,
                        self.broken.as_deref().unwrap_or("unknown")
                    ),
                });
            }
            self.restarts_in_a_row += 1;
            tracing::warn!(
                attempt = self.restarts_in_a_row,
                "restarting the env server"
            );
        }
        let (link, description) = open_link(&self.settings)?;
        let info = EnvInfo::from_description(&description)?;
        if info != self.info {
            return Err(BridgeError::wire(
                "EnvDescription",
                "changed after the server restarted; skil cannot go on with a different env",
            ));
        }
        self.link = Some(link);
        Ok(())
    }
}

/// Starts (when configured) and connects to the server; returns the link and its description.
fn open_link(settings: &RemoteSettings) -> BridgeResult<(Link, proto::EnvDescription)> {
    let Some(launch) = &settings.launch else {
        let mut client = EnvClient::connect(&settings.address, settings.call_timeout)?;
        let d = client.describe()?;
        return Ok((
            Link {
                client,
                process: None,
            },
            d,
        ));
    };
    let port = free_port()?;
    let address = settings.address.replace("{port}", &port.to_string());
    let mut process = ServerProcess::spawn(launch, port)?;
    let t0 = Instant::now();
    let mut last_error = String::from("no answer yet");
    while t0.elapsed() < settings.startup_timeout {
        if process.exited().is_some() {
            return Err(process.failure("the server exited before it was ready"));
        }
        let attempt = EnvClient::connect(&address, settings.call_timeout).and_then(|mut c| {
            let d = c.describe()?;
            Ok((c, d))
        });
        match attempt {
            Ok((client, d)) => {
                tracing::info!(%address, server = %d.server, task = %d.task, "env server ready");
                return Ok((
                    Link {
                        client,
                        process: Some(process),
                    },
                    d,
                ));
            }
            Err(e) => last_error = e.to_string(),
        }
        std::thread::sleep(READY_POLL);
    }
    Err(process.failure(&format!(
        "not ready within {:.0} s (`startup_timeout_s`); last attempt: {last_error}",
        settings.startup_timeout.as_secs_f64()
    )))
}

/// An `EnvService` server as the runtime's environment.
#[derive(Debug)]
pub struct RemoteEnvironment {
    handle: RemoteHandle,
}

impl RemoteEnvironment {
    /// Connects to (or launches) the server of `settings` and checks its description.
    pub fn connect(settings: RemoteSettings) -> BridgeResult<Self> {
        let (link, description) = open_link(&settings)?;
        let info = EnvInfo::from_description(&description)?;
        let camera =
            info.camera_index(settings.camera.as_deref())
                .map_err(|m| BridgeError::Param {
                    key: "camera".into(),
                    message: m,
                })?;
        Ok(Self {
            handle: RemoteHandle(Arc::new(Mutex::new(Shared {
                settings,
                info,
                camera,
                link: Some(link),
                broken: None,
                restarts_in_a_row: 0,
                last: None,
                frame: None,
                reading: RobotReading::default(),
                joint_map: None,
                action: None,
                joint_targets: Vec::new(),
            }))),
        })
    }

    /// What the server declared.
    pub fn info(&self) -> EnvInfo {
        self.handle.info()
    }

    /// The index of the camera in use.
    pub fn camera_index(&self) -> usize {
        self.handle.lock().camera
    }

    /// A handle to the connection, for the env's expert ([`crate::RemoteExpert`]).
    pub fn handle(&self) -> RemoteHandle {
        self.handle.clone()
    }

    /// The last reply's message and reward.
    pub fn last_message(&self) -> Option<(String, f64)> {
        let s = self.handle.lock();
        s.last.as_ref().map(|r| (r.message.clone(), r.reward))
    }

    /// The seconds the env itself spent on the last call (`StepReply.env_seconds`: its step
    /// and render), when the server measures it.
    pub fn last_env_seconds(&self) -> Option<f64> {
        let s = self.handle.lock();
        s.last.as_ref().map(|r| r.env_seconds).filter(|&t| t > 0.0)
    }
}

fn plugin_error(e: BridgeError) -> PluginError {
    PluginError::failed(PLUGIN_NAME, e)
}

impl Environment for RemoteEnvironment {
    fn reset(&mut self, setup: &EpisodeSetup) -> PluginResult<()> {
        let mut s = self.handle.lock();
        s.ensure_link().map_err(plugin_error)?;
        let request = proto::ResetRequest {
            seed: setup.seed,
            split: match setup.split {
                Split::Train => proto::Split::Train,
                Split::Test => proto::Split::Test,
            } as i32,
            instance: setup.instance.map(|i| i as u32),
            situation: u32::from(setup.situation),
        };
        let reply = s.call(|c| c.reset(request)).map_err(plugin_error)?;
        if let Err(e) = s.accept("Reset", reply) {
            s.mark_broken(&e);
            return Err(plugin_error(e));
        }
        s.restarts_in_a_row = 0;
        s.broken = None;
        s.action = None;
        Ok(())
    }

    fn render(&mut self) -> PluginResult<CameraFrame> {
        let s = self.handle.lock();
        s.frame.clone().ok_or_else(|| {
            PluginError::failed(PLUGIN_NAME, "no observation yet: the episode was not reset")
        })
    }

    fn step(&mut self, _dt: f64) -> PluginResult<()> {
        let mut s = self.handle.lock();
        let action = match s.info.action.kind {
            proto::ActionKind::Vector => s.action.take().ok_or_else(|| {
                PluginError::failed(PLUGIN_NAME, "no action was applied this tick")
            })?,
            proto::ActionKind::JointPositions => {
                s.joint_targets.iter().map(|&x| x as f32).collect()
            }
        };
        let request = proto::StepRequest {
            action,
            joint_targets: s.joint_targets.clone(),
        };
        let reply = s.call(|c| c.step(request)).map_err(plugin_error)?;
        if let Err(e) = s.accept("StepReply", reply) {
            s.mark_broken(&e);
            return Err(plugin_error(e));
        }
        Ok(())
    }

    fn status(&mut self) -> PluginResult<TaskStatus> {
        let s = self.handle.lock();
        let r = s.last.as_ref().ok_or_else(|| {
            PluginError::failed(PLUGIN_NAME, "no observation yet: the episode was not reset")
        })?;
        Ok(TaskStatus {
            success: r.success,
            failed: !r.success && (r.terminated || r.truncated),
        })
    }

    fn connect_robot(
        &mut self,
        robot: &RobotDescription,
    ) -> PluginResult<Option<Box<dyn JointBackend>>> {
        let mut s = self.handle.lock();
        let model = skil_kinematics::RobotModel::from_description(robot)
            .map_err(|e| PluginError::failed(PLUGIN_NAME, format!("robot model: {e}")))?;
        if s.settings.follow == Follow::Tcp {
            let home = model
                .home_configuration(&robot.home)
                .map_err(|e| PluginError::failed(PLUGIN_NAME, format!("home: {e}")))?;
            return Ok(Some(Box::new(TcpFollower {
                handle: self.handle.clone(),
                model,
                joints: home,
            })));
        }
        if s.info.joint_names.is_empty() {
            // The env measures no joints: the HAL keeps its kinematic backend.
            return Ok(None);
        }
        let names = model.full_joint_names();
        let missing: Vec<&str> = names
            .iter()
            .filter(|n| !s.info.joint_names.contains(n))
            .map(String::as_str)
            .collect();
        if !missing.is_empty() || names.len() != s.info.joint_names.len() {
            return Err(PluginError::failed(
                PLUGIN_NAME,
                format!(
                    "EnvDescription.robot.joint_names {:?} must be the robot's movable URDF \
                     joints {names:?} in any order (missing: {missing:?})",
                    s.info.joint_names
                ),
            ));
        }
        let map = names
            .iter()
            .map(|n| s.info.joint_names.iter().position(|m| m == n).unwrap_or(0))
            .collect();
        s.joint_map = Some(map);
        Ok(Some(Box::new(RemoteJoints {
            handle: self.handle.clone(),
        })))
    }

    fn camera(&self) -> Option<EnvironmentCamera> {
        let s = self.handle.lock();
        let c = &s.info.cameras[s.camera];
        Some(EnvironmentCamera {
            intrinsics: c.intrinsics,
            extrinsics: c.extrinsics,
            segmentation: c.segmentation,
        })
    }

    fn takes_actions(&self) -> bool {
        self.handle.lock().info.action.kind == proto::ActionKind::Vector
    }

    fn apply_action(&mut self, action: &[f32]) -> PluginResult<()> {
        let mut s = self.handle.lock();
        s.check_action("StepRequest.action", action)
            .map_err(plugin_error)?;
        // Clipped in float32, as the server compares (the robot plugin's own range check lets
        // rounding slack through).
        let a = &s.info.action;
        let clipped = action
            .iter()
            .zip(a.low.iter().zip(&a.high))
            .map(|(&x, (&lo, &hi))| x.clamp(lo as f32, hi as f32))
            .collect();
        s.action = Some(clipped);
        Ok(())
    }
}

/// The remote robot's joints as the HAL's backend: `read` gives the joints of the latest
/// observation, `write` keeps the guarded targets for the next `Step` (`joint_targets`), and
/// `reset` leaves the robot where the env's `Reset` put it.
#[derive(Debug)]
pub struct RemoteJoints {
    handle: RemoteHandle,
}

impl JointBackend for RemoteJoints {
    fn name(&self) -> &str {
        PLUGIN_NAME
    }

    fn read(&mut self) -> PluginResult<(Vec<f64>, Vec<f64>)> {
        let s = self.handle.lock();
        let map = s.joint_map.as_deref().unwrap_or_default();
        if s.reading.positions.is_empty() {
            return Err(PluginError::failed(
                PLUGIN_NAME,
                "no joint reading yet: the episode was not reset",
            ));
        }
        Ok((
            map.iter().map(|&i| s.reading.positions[i]).collect(),
            map.iter().map(|&i| s.reading.velocities[i]).collect(),
        ))
    }

    fn write(&mut self, targets: &[f64], _dt: f64) -> PluginResult<()> {
        let mut s = self.handle.lock();
        let Some(map) = s.joint_map.clone() else {
            return Ok(());
        };
        let mut out = vec![0.0; map.len()];
        for (k, &i) in map.iter().enumerate() {
            out[i] = targets.get(k).copied().unwrap_or(0.0);
        }
        s.joint_targets = out;
        Ok(())
    }

    fn reset(&mut self, _positions: &[f64]) -> PluginResult<()> {
        Ok(())
    }
}

/// The HAL's backend for `robot_state = "tcp"`: each read fits the robot model's arm to the
/// env's measured TCP pose by IK (seeded with the previous fit, so the arm moves continuously)
/// and its fingers to the measured gripper opening. The guarded targets stay on skil's side
/// (the env moves its robot from the action), except that unmeasured fingers follow them.
#[derive(Debug)]
pub struct TcpFollower {
    handle: RemoteHandle,
    model: skil_kinematics::RobotModel,
    /// The last fitted full configuration.
    joints: Vec<f64>,
}

impl TcpFollower {
    fn fit(&mut self, tcp: &nalgebra::Isometry3<f64>, width: Option<f64>) -> PluginResult<()> {
        let n = self.model.arm_dof();
        let seed = self.joints[..n].to_vec();
        let full = skil_kinematics::IkOptions::default();
        let position = skil_kinematics::IkOptions {
            mode: skil_kinematics::IkMode::Position,
            ..full.clone()
        };
        let arm = self
            .model
            .solve_ik(tcp, &seed, &full)
            .or_else(|_| self.model.solve_ik(tcp, &seed, &position))
            .map_err(|e| {
                let t = tcp.translation.vector;
                PluginError::failed(
                    PLUGIN_NAME,
                    format!(
                        "robot_state = \"tcp\": the robot model cannot reach the measured TCP \
                         ({:.3}, {:.3}, {:.3}): {e}",
                        t.x, t.y, t.z
                    ),
                )
            })?
            .joints;
        let (_, fingers, hand) = self.model.split_configuration(&self.joints);
        let width = width
            .or_else(|| self.model.gripper().map(|g| g.width(fingers)))
            .map(|w| {
                self.model
                    .gripper()
                    .map_or(w, |g| w.clamp(0.0, g.max_width))
            });
        let hand = hand.to_vec();
        self.joints = self
            .model
            .full_configuration(&arm, width, &hand)
            .map_err(|e| PluginError::failed(PLUGIN_NAME, e))?;
        Ok(())
    }
}

impl JointBackend for TcpFollower {
    fn name(&self) -> &str {
        "remote-tcp"
    }

    fn read(&mut self) -> PluginResult<(Vec<f64>, Vec<f64>)> {
        let (tcp, width) = {
            let s = self.handle.lock();
            let tcp = s.reading.tcp.ok_or_else(|| {
                PluginError::failed(
                    PLUGIN_NAME,
                    "robot_state = \"tcp\" needs RobotObservation.tcp_pose in every observation",
                )
            })?;
            (tcp, s.reading.gripper_width)
        };
        self.fit(&tcp, width)?;
        Ok((self.joints.clone(), vec![0.0; self.joints.len()]))
    }

    fn write(&mut self, targets: &[f64], _dt: f64) -> PluginResult<()> {
        // Without a measured opening the fingers follow their commands.
        let n = self.model.arm_dof();
        let fingers = self.model.gripper().map_or(0, |g| g.joints.len());
        if targets.len() == self.joints.len() {
            self.joints[n..n + fingers].copy_from_slice(&targets[n..n + fingers]);
        }
        // The targets are the fitted model's, not the env's joints: they are not sent.
        Ok(())
    }

    fn reset(&mut self, _positions: &[f64]) -> PluginResult<()> {
        Ok(())
    }

    fn joints_are_fitted(&self) -> bool {
        true
    }
}
