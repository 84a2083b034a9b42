//! The environment half of the boundary, in process: setups, frames, statuses and robots make
//! the round trip intact, the joint backend an environment hands back is driven and destroyed
//! through its own vtable, frames are freed by the plugin, and panics stay on its side.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use crate::host::{CallErrorKind, HostParams, Library};
use crate::{
    AbiParamDoc, CameraFrame, Environment, EnvironmentVTable, EpisodeSetup, Error, Intrinsics,
    JointBackend, Params, PluginDeclaration, Pose, RobotRef, SegmentLabel, Split, TaskStatus,
};

/// How many backends were destroyed.
static BACKENDS_DROPPED: AtomicUsize = AtomicUsize::new(0);

/// A world that renders its last setup into its frame and succeeds once a joint reaches 1.
struct Echo {
    setup: Option<EpisodeSetup>,
    stamp: f64,
    /// 1: render a frame of the wrong size; 2: panic in render.
    broken: u8,
    joints: Arc<Mutex<Vec<f64>>>,
}

struct Joints {
    joints: Arc<Mutex<Vec<f64>>>,
}

impl Drop for Joints {
    fn drop(&mut self) {
        BACKENDS_DROPPED.fetch_add(1, Ordering::SeqCst);
    }
}

impl JointBackend for Joints {
    const NAME: &'static str = "echo-joints";
    fn read(&mut self) -> Result<(Vec<f64>, Vec<f64>), Error> {
        let q = self.joints.lock().expect("lock").clone();
        let qd = vec![0.5; q.len()];
        Ok((q, qd))
    }
    fn write(&mut self, targets: &[f64], dt: f64) -> Result<(), Error> {
        if dt <= 0.0 {
            panic!("dt {dt} ≤ 0");
        }
        *self.joints.lock().expect("lock") = targets.to_vec();
        Ok(())
    }
    fn reset(&mut self, positions: &[f64]) -> Result<(), Error> {
        if positions.is_empty() {
            return Err(Error::invalid_input("no positions"));
        }
        *self.joints.lock().expect("lock") = positions.to_vec();
        Ok(())
    }
}

impl Environment for Echo {
    const NAME: &'static str = "echo-world";
    const DESCRIPTION: &'static str = "echoes setups into frames";
    const PARAMS: &'static [AbiParamDoc] = &[AbiParamDoc::new("broken", "integer", "0", "how")];
    type Backend = Joints;

    fn create(mut params: Params<'_>) -> Result<Self, Error> {
        let broken = params.usize("broken", 0)?;
        params.finish()?;
        Ok(Self {
            setup: None,
            stamp: 0.0,
            broken: broken as u8,
            joints: Arc::default(),
        })
    }
    fn reset(&mut self, setup: EpisodeSetup) -> Result<(), Error> {
        self.setup = Some(setup);
        self.stamp = 0.0;
        Ok(())
    }
    fn render(&mut self) -> Result<CameraFrame, Error> {
        let setup = self
            .setup
            .ok_or_else(|| Error::new("render before reset"))?;
        if self.broken == 2 {
            panic!("render exploded");
        }
        let (width, height) = (3u32, 2u32);
        let n = 6 - usize::from(self.broken == 1);
        Ok(CameraFrame {
            width,
            height,
            rgb: (0..3 * n as u8).collect(),
            depth: vec![setup.seed as f32; n],
            segmentation: (setup.split == Split::Test).then(|| vec![7; n]),
            labels: (setup.split == Split::Test).then(|| {
                vec![SegmentLabel {
                    object: "cup".into(),
                    part: "handle".into(),
                }]
            }),
            intrinsics: Intrinsics {
                fx: 10.0,
                fy: 11.0,
                cx: 1.0,
                cy: 0.5,
            },
            camera_to_base: Pose::new([0.1, 0.2, 0.3], [0.0, 0.0, 0.6, 0.8]),
            stamp: self.stamp + f64::from(setup.situation) + setup.instance.unwrap_or(0) as f64,
        })
    }
    fn step(&mut self, dt: f64) -> Result<(), Error> {
        if dt < 0.0 {
            return Err(Error::new(format!("negative dt {dt}")));
        }
        self.stamp += dt;
        Ok(())
    }
    fn status(&mut self) -> Result<TaskStatus, Error> {
        let q = self.joints.lock().expect("lock");
        Ok(TaskStatus {
            success: q.contains(&1.0),
            failed: q.iter().any(|x| *x < 0.0),
        })
    }
    fn connect_robot(&mut self, robot: RobotRef<'_>) -> Result<Option<Joints>, Error> {
        if robot.home_arm.is_empty() {
            return Ok(None);
        }
        if robot.urdf != "<robot name=\"r\"/>" || robot.tcp_link != "tip" {
            return Err(Error::new(format!("unexpected robot {robot:?}")));
        }
        *self.joints.lock().expect("lock") = robot.home_arm.to_vec();
        Ok(Some(Joints {
            joints: Arc::clone(&self.joints),
        }))
    }
}

static VTABLE: EnvironmentVTable = EnvironmentVTable::of::<Echo>();

static DECLARATION: PluginDeclaration = PluginDeclaration::new(
    "echo-world",
    "an environment of the skil-abi tests",
    "0",
    core::ptr::null(),
    core::ptr::null(),
    core::ptr::null(),
    core::ptr::null(),
    &VTABLE,
);

fn library() -> Library {
    // SAFETY: a static declaration of this test binary.
    unsafe { Library::from_declaration(&DECLARATION, "in-process") }.expect("loads")
}

fn robot(home_arm: &[f64]) -> RobotRef<'_> {
    RobotRef {
        urdf: "<robot name=\"r\"/>",
        urdf_source: "<r>",
        tcp_link: "tip",
        home_arm,
        home_hand: &[],
        home_width: Some(0.02),
        control_period: 0.1,
    }
}

fn setup(split: Split) -> EpisodeSetup {
    EpisodeSetup {
        seed: 42,
        split,
        situation: 2,
        instance: Some(5),
    }
}

#[test]
fn setups_and_frames_cross_intact() {
    let lib = library();
    assert!(lib.robot().is_none() && lib.policy().is_none());
    let factory = lib.environment().expect("environment");
    assert_eq!(factory.info().name, "echo-world");
    assert_eq!(factory.info().params[0].name, "broken");
    let mut env = factory.create(&HostParams::new()).expect("create");
    let err = env.render().unwrap_err();
    assert_eq!(err.message, "render before reset");
    env.reset(&setup(Split::Train)).expect("reset");
    env.step(0.25).expect("step");
    let f = env.render().expect("render");
    assert_eq!((f.width, f.height), (3, 2));
    assert_eq!(f.rgb, (0..18).collect::<Vec<u8>>());
    assert_eq!(f.depth, vec![42.0; 6]);
    assert_eq!((f.segmentation, f.labels), (None, None));
    assert_eq!(
        (
            f.intrinsics.fx,
            f.intrinsics.fy,
            f.intrinsics.cx,
            f.intrinsics.cy
        ),
        (10.0, 11.0, 1.0, 0.5)
    );
    assert_eq!(
        f.camera_to_base,
        Pose::new([0.1, 0.2, 0.3], [0.0, 0.0, 0.6, 0.8])
    );
    // Stamp 0.25 + situation 2 + instance 5.
    assert_eq!(f.stamp, 7.25);
    env.reset(&setup(Split::Test)).expect("reset");
    let f = env.render().expect("render");
    assert_eq!(f.segmentation, Some(vec![7; 6]));
    assert_eq!(
        f.labels,
        Some(vec![SegmentLabel {
            object: "cup".into(),
            part: "handle".into()
        }])
    );
    let err = env.step(-1.0).unwrap_err();
    assert_eq!(
        (err.kind, err.message.as_str()),
        (CallErrorKind::Failed, "negative dt -1")
    );
}

#[test]
fn malformed_frames_and_panics_are_errors_of_the_call() {
    let factory = library().environment().expect("environment");
    let mut params = HostParams::new();
    params.push("broken", crate::host::HostParam::Integer(1));
    let mut env = factory.create(&params).expect("create");
    env.reset(&setup(Split::Test)).expect("reset");
    // The shim refuses to send a frame whose buffers do not match its size.
    let err = env.render().unwrap_err();
    assert_eq!(err.kind, CallErrorKind::Failed);
    assert!(
        err.message.contains("a 3×2 frame needs 18 RGB bytes"),
        "{err}"
    );
    let mut params = HostParams::new();
    params.push("broken", crate::host::HostParam::Integer(2));
    let mut env = factory.create(&params).expect("create");
    env.reset(&setup(Split::Train)).expect("reset");
    let err = env.render().unwrap_err();
    assert_eq!(err.to_string(), "panicked: render exploded");
    // The instance keeps working after the caught panic.
    env.step(0.1).expect("step after a panic");
}

#[test]
fn the_environment_hands_back_a_joint_backend_that_moves_its_world() {
    let mut env = library()
        .environment()
        .expect("environment")
        .create(&HostParams::new())
        .expect("create");
    // No arm joints: the environment keeps the HAL's backend.
    assert!(env.connect_robot(&robot(&[])).expect("connect").is_none());
    let dropped = BACKENDS_DROPPED.load(Ordering::SeqCst);
    let mut backend = env
        .connect_robot(&robot(&[0.1, 0.2]))
        .expect("connect")
        .expect("a backend");
    assert_eq!(backend.name(), "echo-joints");
    assert_eq!(
        backend.read().expect("read"),
        (vec![0.1, 0.2], vec![0.5, 0.5])
    );
    assert_eq!(
        env.status().expect("status"),
        TaskStatus {
            success: false,
            failed: false
        }
    );
    backend.write(&[1.0, 0.3], 0.1).expect("write");
    assert!(env.status().expect("status").success);
    backend.reset(&[-0.5, 0.0]).expect("reset");
    assert!(env.status().expect("status").failed);
    let err = backend.reset(&[]).unwrap_err();
    assert_eq!(
        (err.kind, err.message.as_str()),
        (CallErrorKind::InvalidInput, "no positions")
    );
    let err = backend.write(&[0.0, 0.0], 0.0).unwrap_err();
    assert_eq!(err.to_string(), "panicked: dt 0 ≤ 0");
    assert_eq!(
        backend.read().expect("read after a panic").0,
        vec![-0.5, 0.0]
    );
    // Dropping the host's handle destroys the plugin's backend, once.
    drop(backend);
    assert_eq!(BACKENDS_DROPPED.load(Ordering::SeqCst), dropped + 1);
    // A robot the environment refuses is an error naming it.
    let mut r = robot(&[0.1]);
    r.tcp_link = "elsewhere";
    let err = env.connect_robot(&r).unwrap_err();
    assert!(err.message.contains("elsewhere"), "{err}");
}
