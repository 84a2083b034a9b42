//! Asynchronous inference: perception and the policy on a worker thread, off the control tick,
//! so that a tick at 10 or 100 Hz never waits for a 90 ms backbone (`Runtime::with_async_inference`).
//!
//! **Hand-over.** Every tick appends its observation (camera frame, robot state) to a history
//! of the last `T_o` ticks. Whenever the worker is idle it is given that history — the window
//! the policy was trained on, frames one tick apart — and the tick it was taken at. The tick
//! keeps executing the queued actions meanwhile. When a chunk arrives it replaces the queue,
//! time-aligned: a chunk planned at tick `t0` that arrives at tick `t1` has its first
//! `t1 − t0` actions (for ticks already past) dropped, and the rest are executed from now on.
//! The newest chunk always wins (LeRobot's asynchronous inference calls this aggregation with
//! "latest only"). While the queue is empty — at the start of an episode, or when inference
//! takes longer than a chunk lasts — no action is decided and the guard holds the last safe
//! command.
//!
//! Replies of an earlier episode are recognised by their episode number and dropped.

use std::collections::VecDeque;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

use bevy_ecs::prelude::*;
use skil_core::plugin::Policy;
use skil_core::types::{
    ActionChunk, CameraFrame, DescriptorFrame, ObsFrame, ObsWindow, RobotState,
};

use crate::state::Perception;

/// One tick's observation, before perception.
#[derive(Debug, Clone)]
pub(crate) struct RawObservation {
    pub tick: u64,
    pub stamp: f64,
    pub frame: Option<Arc<CameraFrame>>,
    pub state: RobotState,
}

enum Job {
    Reset,
    Act {
        episode: u64,
        tick: u64,
        history: Vec<RawObservation>,
    },
}

/// A chunk the worker computed.
pub(crate) struct Done {
    pub episode: u64,
    pub tick: u64,
    pub chunk: Result<ActionChunk, String>,
    pub seconds: f64,
}

/// The worker and the tick's side of the hand-over.
#[derive(Resource)]
pub struct InferenceWorker {
    jobs: Option<Sender<Job>>,
    // In a mutex only because a resource must be `Sync`; the tick is its one reader.
    done: Mutex<Receiver<Done>>,
    thread: Option<JoinHandle<()>>,
    in_flight: bool,
    episode: u64,
    horizon: usize,
    history: VecDeque<RawObservation>,
}

impl std::fmt::Debug for InferenceWorker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InferenceWorker")
            .field("in_flight", &self.in_flight)
            .field("episode", &self.episode)
            .finish_non_exhaustive()
    }
}

impl InferenceWorker {
    /// Moves `policy` and `perception` onto a worker thread.
    pub(crate) fn spawn(
        mut policy: Box<dyn Policy>,
        mut perception: Option<Box<dyn Perception>>,
    ) -> Self {
        let horizon = policy.info().obs_horizon.max(1);
        let (jobs, job_rx) = mpsc::channel::<Job>();
        let (done_tx, done) = mpsc::channel::<Done>();
        let thread = std::thread::Builder::new()
            .name("skil-inference".into())
            .spawn(move || {
                // Descriptors of the frames of the last window, by tick: consecutive windows
                // share all but their newest frames.
                let mut cache: VecDeque<(u64, Option<DescriptorFrame>)> = VecDeque::new();
                while let Ok(job) = job_rx.recv() {
                    match job {
                        Job::Reset => {
                            policy.reset();
                            if let Some(p) = perception.as_mut() {
                                p.reset();
                            }
                            cache.clear();
                        }
                        Job::Act {
                            episode,
                            tick,
                            history,
                        } => {
                            let t0 = Instant::now();
                            let chunk = act(
                                policy.as_mut(),
                                perception.as_deref_mut(),
                                &mut cache,
                                horizon,
                                &history,
                            );
                            let reply = Done {
                                episode,
                                tick,
                                chunk,
                                seconds: t0.elapsed().as_secs_f64(),
                            };
                            if done_tx.send(reply).is_err() {
                                return;
                            }
                        }
                    }
                }
            })
            .expect("the inference thread starts");
        Self {
            jobs: Some(jobs),
            done: Mutex::new(done),
            thread: Some(thread),
            in_flight: false,
            episode: 0,
            horizon,
            history: VecDeque::new(),
        }
    }

    /// Starts a new episode: the worker resets the policy and perception, and replies still on
    /// their way are dropped when they arrive.
    pub(crate) fn reset(&mut self) {
        self.episode += 1;
        self.history.clear();
        if let Some(jobs) = &self.jobs {
            let _ = jobs.send(Job::Reset);
        }
    }

    /// Appends this tick's observation to the history.
    pub(crate) fn observe(&mut self, observation: RawObservation) {
        if self.history.len() == self.horizon {
            self.history.pop_front();
        }
        self.history.push_back(observation);
    }

    /// The newest reply of this episode, if one arrived; marks the worker idle.
    pub(crate) fn take_done(&mut self) -> Option<Done> {
        let mut newest = None;
        let done = self.done.get_mut().unwrap_or_else(|e| e.into_inner());
        while let Ok(d) = done.try_recv() {
            self.in_flight = false;
            if d.episode == self.episode {
                newest = Some(d);
            }
        }
        newest
    }

    /// Gives the worker the history when it is idle; returns whether a job was sent.
    pub(crate) fn request(&mut self, tick: u64) -> bool {
        if self.in_flight || self.history.is_empty() {
            return false;
        }
        let Some(jobs) = &self.jobs else {
            return false;
        };
        let job = Job::Act {
            episode: self.episode,
            tick,
            history: self.history.iter().cloned().collect(),
        };
        self.in_flight = jobs.send(job).is_ok();
        self.in_flight
    }
}

impl Drop for InferenceWorker {
    fn drop(&mut self) {
        // Closing the channel ends the worker's loop after its current job.
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The chunk for `history`: perception on the frames not yet described, the window, the policy.
fn act(
    policy: &mut dyn Policy,
    mut perception: Option<&mut (dyn Perception + 'static)>,
    cache: &mut VecDeque<(u64, Option<DescriptorFrame>)>,
    horizon: usize,
    history: &[RawObservation],
) -> Result<ActionChunk, String> {
    let mut window = ObsWindow::new(horizon);
    for obs in history {
        let cached = cache
            .iter()
            .find(|(t, _)| *t == obs.tick)
            .map(|(_, d)| d.clone());
        let descriptors = match cached {
            Some(d) => d,
            None => {
                let d = match (perception.as_deref_mut(), &obs.frame) {
                    (Some(p), Some(frame)) => {
                        Some(p.perceive(frame).map_err(|e| format!("perception: {e}"))?)
                    }
                    _ => None,
                };
                cache.push_back((obs.tick, d.clone()));
                while cache.len() > horizon {
                    cache.pop_front();
                }
                d
            }
        };
        window.push(ObsFrame {
            descriptors,
            robot_state: obs.state.vector(),
            stamp: obs.stamp,
            camera: obs.frame.clone(),
        });
        window.set_latest_state(obs.state.clone());
    }
    policy.act(&window).map_err(|e| format!("policy: {e}"))
}
