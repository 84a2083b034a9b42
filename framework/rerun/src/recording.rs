//! [`Recording`]: one rerun recording stream, to a file or a viewer.

use std::path::PathBuf;
use std::sync::{Arc, Once};

use rerun::{RecordingStream, RecordingStreamBuilder, Scalars, SeriesLines, ViewCoordinates};
use skil_core::types::{CameraFrame, Pixel};
use skil_runtime::{RobotPlugin, Runtime};
use skil_trainable::TrainProgress;

use crate::camera::{CameraLog, log, log_static};
use crate::error::RerunError;
use crate::layout::Layout;
use crate::ticks::{self, Counters, TickLog};
use crate::{paths, robot};

/// The application id of every recording (the viewer groups recordings by it).
pub const APPLICATION: &str = "skil";

/// Where a recording goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunTarget {
    /// An `.rrd` file (`--rerun FILE.rrd`).
    File(PathBuf),
    /// A running viewer's gRPC proxy (`--rerun-connect ADDR`): `rerun+http://HOST:PORT/proxy`,
    /// or `HOST:PORT` for that URL.
    Connect(String),
}

impl RerunTarget {
    /// The proxy URL of a [`RerunTarget::Connect`] address.
    pub(crate) fn url(address: &str) -> String {
        if address.contains("://") {
            address.to_string()
        } else {
            format!("rerun+http://{address}/proxy")
        }
    }
}

/// One rerun recording: cheap to clone (clones share the stream). Data is written by a
/// background thread; [`Recording::finish`] waits until it is all out.
#[derive(Clone)]
pub struct Recording {
    rec: RecordingStream,
    /// The viewer's address when streaming to one (its flush waits at most [`VIEWER_WAIT`]).
    viewer: Option<String>,
    /// Names the training curves at the first training step.
    curves_named: Arc<Once>,
    /// Ticks and episodes logged, over every runtime attached.
    counters: Arc<Counters>,
}

/// How long [`Recording::finish`] waits for a viewer to take what is left.
pub const VIEWER_WAIT: std::time::Duration = std::time::Duration::from_secs(10);

impl Recording {
    /// Opens a recording of the application `skil` named `name` (e.g. `eval button_press`) to
    /// `target`, suggesting the views of `layout`.
    pub fn open(name: &str, target: &RerunTarget, layout: Layout) -> Result<Self, RerunError> {
        let builder = RecordingStreamBuilder::new(APPLICATION)
            .recording_name(name)
            // Active at once: a live viewer would otherwise lay out what arrives before it.
            .with_blueprint(layout.blueprint());
        let rec = match target {
            RerunTarget::File(path) => builder.save(path).map_err(|source| RerunError::File {
                path: path.clone(),
                source,
            })?,
            RerunTarget::Connect(address) => {
                let url = RerunTarget::url(address);
                check_listening(address, &url)?;
                builder
                    .connect_grpc_opts(&url)
                    .map_err(|source| RerunError::Connect {
                        address: address.clone(),
                        source,
                    })?
            }
        };
        let mut recording = Self::prepared(rec);
        if let RerunTarget::Connect(address) = target {
            recording.viewer = Some(address.clone());
        }
        Ok(recording)
    }

    /// A recording over a stream the caller built (another sink: a spawned viewer, memory),
    /// with the views of `layout` sent as its blueprint, active at once as [`Recording::open`]
    /// makes it.
    pub fn from_stream(rec: RecordingStream, layout: Layout) -> Self {
        if let Err(e) = layout.blueprint().send(
            &rec,
            rerun::blueprint::BlueprintActivation {
                make_active: true,
                make_default: true,
            },
        ) {
            tracing::warn!(error = %e, "rerun: the default blueprint was not sent");
        }
        Self::prepared(rec)
    }

    /// The static parts every recording starts with.
    fn prepared(rec: RecordingStream) -> Self {
        log_static(&rec, paths::WORLD, &ViewCoordinates::RIGHT_HAND_Z_UP());
        Self {
            rec,
            viewer: None,
            curves_named: Arc::new(Once::new()),
            counters: Arc::default(),
        }
    }

    /// The underlying stream, for logging more of one's own.
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    /// Logs every tick of `runtime` from now on: the robot's solids now, then per tick its links,
    /// the camera frame, the keypoints, the actions and the guard's verdict (see [`paths`]).
    pub fn attach(&self, runtime: &mut Runtime) {
        if let Some(mut hal) = runtime.world_mut().get_resource_mut::<RobotPlugin>() {
            robot::log_geometry(&self.rec, hal.get().model());
        }
        runtime.world_mut().insert_resource(self.tick_log());
        ticks::add_to_schedule(runtime.schedule_mut());
    }

    /// The tick logger's resource, for a host that adds [`crate::add_to_schedule`] to
    /// its own schedule (log the robot with [`Recording::log_robot`] first).
    pub fn tick_log(&self) -> TickLog {
        TickLog::new(self.rec.clone(), self.counters.clone())
    }

    /// Logs the solids of `model`'s links (static), for a host that attaches the logger itself.
    pub fn log_robot(&self, model: &skil_kinematics::RobotModel) {
        robot::log_geometry(&self.rec, model);
    }

    /// Logs one training step: loss and learning rate, and the validation loss when computed.
    pub fn train_step(&self, progress: &TrainProgress) {
        self.curves_named.call_once(|| {
            for (path, name) in [
                (paths::TRAIN_LOSS, "training loss"),
                (paths::TRAIN_LR, "learning rate"),
                (paths::TRAIN_VAL_LOSS, "validation loss"),
            ] {
                log_static(&self.rec, path, &SeriesLines::new().with_names([name]));
            }
        });
        self.rec
            .set_time_sequence(paths::TRAIN_STEP, progress.step as i64);
        log(
            &self.rec,
            paths::TRAIN_LOSS,
            &Scalars::single(progress.loss),
        );
        if let Some(lr) = progress.lr {
            log(&self.rec, paths::TRAIN_LR, &Scalars::single(lr));
        }
        if let Some(val) = progress.val_loss {
            log(&self.rec, paths::TRAIN_VAL_LOSS, &Scalars::single(val));
        }
    }

    /// A logger of dataset frames with their matched keypoints ([`FrameLog::log`]).
    pub fn frames(&self) -> FrameLog {
        FrameLog {
            rec: self.rec.clone(),
            camera: CameraLog::default(),
        }
    }

    /// Waits until everything logged is written to the file or sent to the viewer (at most
    /// [`VIEWER_WAIT`] for a viewer, which may be gone).
    pub fn finish(&self) -> Result<(), RerunError> {
        match &self.viewer {
            None => self.rec.flush_blocking()?,
            Some(address) => {
                if let Err(source) = self.rec.flush_with_timeout(VIEWER_WAIT) {
                    // The SDK's sending thread waits for the viewer, and dropping the last
                    // handle of the stream joins it: keep one, so that the process can end.
                    std::mem::forget(self.rec.clone());
                    return Err(RerunError::Viewer {
                        address: address.clone(),
                        source,
                    });
                }
            }
        }
        Ok(())
    }
}

/// Refuses a viewer address where nothing listens, before any work: the SDK would otherwise
/// queue the whole run for a viewer that never comes.
fn check_listening(address: &str, url: &str) -> Result<(), RerunError> {
    use std::net::{TcpStream, ToSocketAddrs};
    let authority = url
        .split("://")
        .nth(1)
        .and_then(|rest| rest.split('/').next())
        .unwrap_or(address);
    let addrs: Vec<_> = authority
        .to_socket_addrs()
        .map_err(|e| RerunError::NotListening {
            address: address.to_string(),
            reason: format!("cannot resolve {authority}: {e}"),
        })?
        .collect();
    let wait = std::time::Duration::from_secs(2);
    let mut last = String::from("no address");
    for a in addrs {
        match TcpStream::connect_timeout(&a, wait) {
            Ok(_) => return Ok(()),
            Err(e) => last = format!("{a}: {e}"),
        }
    }
    Err(RerunError::NotListening {
        address: address.to_string(),
        reason: last,
    })
}

/// Logs frames of one episode of a dataset, each with its matched keypoints and their trails
/// (what `skil keypoints --rerun` writes); timelines `episode` and `tick`.
pub struct FrameLog {
    rec: RecordingStream,
    camera: CameraLog,
}

impl FrameLog {
    /// Logs frame `tick` of episode `episode`: the images, the keypoints' `pixels` and their 3-D
    /// `positions` in the base frame.
    pub fn log(
        &mut self,
        episode: usize,
        tick: usize,
        frame: &CameraFrame,
        pixels: &[Pixel],
        positions: &[[f32; 3]],
    ) {
        if tick == 0 {
            self.camera.reset();
        }
        self.rec
            .set_time_sequence(paths::EPISODE_TIMELINE, episode as i64);
        self.rec.set_time_sequence(paths::TICK, tick as i64);
        self.camera.log_frame(&self.rec, frame);
        self.camera
            .log_keypoints(&self.rec, Some(pixels), positions);
    }
}
