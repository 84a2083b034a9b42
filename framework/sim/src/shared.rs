//! [`SimHandle`]: the simulator shared between the runtime, which drives it as its environment,
//! and whoever may read its privileged state — the scripted expert's policy (object frames,
//! contacts) and the drivers that report on an episode (segment labels, which object fell).

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use skil_core::plugin::{
    Environment, EnvironmentCamera, EpisodeSetup, JointBackend, PluginResult, TaskStatus,
};
use skil_core::types::{CameraFrame, RobotDescription};

use crate::env::SimEnvironment;

/// A shared [`SimEnvironment`]. Clones are handles to the same simulator; the runtime holds one
/// as its environment plugin and steps it, the others only read it between the runtime's calls
/// (the runtime is single-threaded, so a lock is never contended).
#[derive(Debug, Clone)]
pub struct SimHandle(Arc<Mutex<SimEnvironment>>);

impl SimHandle {
    /// Shares `env`.
    pub fn new(env: SimEnvironment) -> Self {
        Self(Arc::new(Mutex::new(env)))
    }

    /// The simulator. Its state is the scene's (physics bodies and numbers), which a panic
    /// elsewhere cannot leave half-written in a way readers care about.
    pub fn lock(&self) -> MutexGuard<'_, SimEnvironment> {
        self.0.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl Environment for SimHandle {
    fn reset(&mut self, setup: &EpisodeSetup) -> PluginResult<()> {
        self.lock().reset(setup)
    }

    fn render(&mut self) -> PluginResult<CameraFrame> {
        self.lock().render()
    }

    fn step(&mut self, dt: f64) -> PluginResult<()> {
        self.lock().step(dt)
    }

    fn status(&mut self) -> PluginResult<TaskStatus> {
        self.lock().status()
    }

    fn connect_robot(
        &mut self,
        robot: &RobotDescription,
    ) -> PluginResult<Option<Box<dyn JointBackend>>> {
        self.lock().connect_robot(robot)
    }

    fn camera(&self) -> Option<EnvironmentCamera> {
        Environment::camera(&*self.lock())
    }
}
