//! The `PolicyService` server (`skil serve`): a trained policy with its keypoint perception,
//! acting on observations another stack sends — a Python robot driver, a simulator's own loop.
//!
//! The server does for each `Act` what the runtime's `Perceive` and `Decide` do for a tick:
//! it turns the camera observation into descriptors (or takes the client's), appends the frame
//! to the observation window, and asks the policy for the next chunk. `Reset` starts a new
//! window. Calls are served one at a time (the policy is not shared between threads) on a
//! blocking worker, so the I/O reactor stays responsive.

use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use skil_core::plugin::Policy;
use skil_core::types::{
    CameraExtrinsics, CameraIntrinsics, DescriptorFrame, ObsFrame, ObsWindow, SegmentLabels,
};
use skil_runtime::Perception;
use tokio_stream::{Stream, StreamExt};
use tonic::{Request, Response, Status};

use crate::client::MAX_MESSAGE_BYTES;
use crate::convert::{self, CameraSetup, PROTOCOL};
use crate::error::BridgeError;
use crate::proto::{self, policy_service_server::PolicyServiceServer};

/// A policy ready to serve: the policy, the perception that makes its descriptors (when it reads
/// them), and what `Describe` tells clients.
pub struct ServedPolicy {
    /// The policy.
    pub policy: Box<dyn Policy>,
    /// Keypoint perception, for policies that read descriptors.
    pub perception: Option<Box<dyn Perception>>,
    /// What clients are told (the server fills in `protocol`).
    pub description: proto::PolicyDescription,
}

impl std::fmt::Debug for ServedPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServedPolicy")
            .field("description", &self.description)
            .finish_non_exhaustive()
    }
}

/// Builds a [`ServedPolicy`] from a `Load` request (a checkpoint and its spec).
pub type PolicyLoader =
    Box<dyn Fn(&proto::LoadRequest) -> Result<ServedPolicy, String> + Send + Sync>;

/// One served policy and its episode state.
struct Session {
    served: ServedPolicy,
    window: ObsWindow,
    chunks: u64,
}

impl Session {
    fn new(mut served: ServedPolicy) -> Self {
        served.description.protocol = PROTOCOL.to_string();
        let horizon = served.policy.info().obs_horizon.max(1);
        Self {
            served,
            window: ObsWindow::new(horizon),
            chunks: 0,
        }
    }

    fn reset(&mut self) {
        self.served.policy.reset();
        if let Some(p) = self.served.perception.as_mut() {
            p.reset();
        }
        self.window = ObsWindow::new(self.served.policy.info().obs_horizon.max(1));
        self.chunks = 0;
    }

    fn act(&mut self, request: &proto::ActRequest) -> Result<proto::ActionChunk, BridgeError> {
        let d = &self.served.description;
        if request.state.len() != d.state_dim as usize {
            return Err(BridgeError::wire(
                "ActRequest.state",
                format!(
                    "has {} values, the policy reads {}",
                    request.state.len(),
                    d.state_dim
                ),
            ));
        }
        if let Some(i) = request.state.iter().position(|x| !x.is_finite()) {
            return Err(BridgeError::wire(
                format!("ActRequest.state[{i}]"),
                format!("is {}, expected a finite number", request.state[i]),
            ));
        }
        let t0 = Instant::now();
        let descriptors = if d.reads_descriptors {
            Some(self.descriptors(request)?)
        } else {
            None
        };
        let perception_seconds = t0.elapsed().as_secs_f64();
        self.window.push(ObsFrame {
            descriptors,
            robot_state: request.state.clone(),
            stamp: request.time,
            // The wire's camera observation feeds perception only; image policies are not
            // served over the bridge yet.
            camera: None,
        });
        let t1 = Instant::now();
        let chunk = self
            .served
            .policy
            .act(&self.window)
            .map_err(|e| BridgeError::wire("policy", e.to_string()))?;
        let index = self.chunks;
        self.chunks += 1;
        Ok(proto::ActionChunk {
            actions: chunk.as_slice().to_vec(),
            steps: chunk.steps() as u32,
            dim: chunk.dim() as u32,
            observation_time: request.time,
            perception_seconds,
            inference_seconds: t1.elapsed().as_secs_f64(),
            index,
        })
    }

    /// The descriptors of a request: the client's, or perception on its camera observation.
    fn descriptors(&mut self, request: &proto::ActRequest) -> Result<DescriptorFrame, BridgeError> {
        let k = self.served.description.keypoints as usize;
        if let Some(d) = &request.descriptors {
            if d.keypoints as usize != k {
                return Err(BridgeError::wire(
                    "ActRequest.descriptors.keypoints",
                    format!(
                        "is {}, the policy was trained on {k} keypoints",
                        d.keypoints
                    ),
                ));
            }
            return DescriptorFrame::from_raw(k, d.values.clone())
                .map_err(|e| BridgeError::wire("ActRequest.descriptors.values", e.to_string()));
        }
        let camera = request.camera.as_ref().ok_or_else(|| {
            BridgeError::wire(
                "ActRequest.camera",
                "missing: this policy reads keypoint descriptors, so each request needs a camera \
                 observation (rgb and depth) or precomputed descriptors",
            )
        })?;
        let intrinsics = request.intrinsics.as_ref().ok_or_else(|| {
            BridgeError::wire("ActRequest.intrinsics", "missing (needed with camera)")
        })?;
        let desc = &self.served.description;
        let depth_format = camera
            .depth
            .as_ref()
            .map_or(proto::PixelFormat::DepthF32Metres as i32, |i| i.format);
        let setup = CameraSetup {
            name: camera.camera.clone(),
            intrinsics: CameraIntrinsics {
                fx: intrinsics.fx,
                fy: intrinsics.fy,
                cx: intrinsics.cx,
                cy: intrinsics.cy,
                width: desc.image_width,
                height: desc.image_height,
            },
            extrinsics: CameraExtrinsics {
                camera_to_base: convert::pose_from(
                    "ActRequest.camera_to_base",
                    request.camera_to_base.as_ref(),
                )?,
            },
            depth_format: proto::PixelFormat::try_from(depth_format).map_err(|_| {
                BridgeError::wire("ActRequest.camera.depth.format", "is not a pixel format")
            })?,
            segmentation: false,
        };
        let frame = convert::frame_from(
            "ActRequest.camera",
            camera,
            &setup,
            &Arc::new(SegmentLabels::default()),
            request.time,
        )?;
        let perception = self.served.perception.as_mut().ok_or_else(|| {
            BridgeError::wire("ActRequest.camera", "the server has no keypoint perception")
        })?;
        perception
            .perceive(&frame)
            .map_err(|e| BridgeError::wire("ActRequest.camera", format!("perception: {e}")))
    }
}

/// Runs `f` on the loaded session on a blocking worker (the policy is not shared between
/// threads, and its calls must not stall the I/O reactor).
async fn on_session<T: Send + 'static>(
    session: Arc<Mutex<Option<Session>>>,
    f: impl FnOnce(&mut Session) -> Result<T, Status> + Send + 'static,
) -> Result<T, Status> {
    tokio::task::spawn_blocking(move || {
        let mut guard = session.lock().unwrap_or_else(|e| e.into_inner());
        let s = guard
            .as_mut()
            .ok_or_else(|| Status::failed_precondition("no policy is loaded: call Load first"))?;
        f(s)
    })
    .await
    .map_err(|e| Status::internal(format!("the policy worker failed: {e}")))?
}

fn status(e: BridgeError) -> Status {
    match e {
        BridgeError::Wire { .. } | BridgeError::Param { .. } => {
            Status::invalid_argument(e.to_string())
        }
        other => Status::internal(other.to_string()),
    }
}

/// The `PolicyService` implementation.
pub struct PolicyServer {
    session: Arc<Mutex<Option<Session>>>,
    loader: Arc<PolicyLoader>,
}

impl std::fmt::Debug for PolicyServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PolicyServer").finish_non_exhaustive()
    }
}

impl PolicyServer {
    /// A server that loads policies with `loader`, serving `initial` until a client loads
    /// another.
    pub fn new(loader: PolicyLoader, initial: Option<ServedPolicy>) -> Self {
        Self {
            session: Arc::new(Mutex::new(initial.map(Session::new))),
            loader: Arc::new(loader),
        }
    }

    /// Runs `f` on the session on a blocking worker.
    async fn with_session<T: Send + 'static>(
        &self,
        f: impl FnOnce(&mut Session) -> Result<T, Status> + Send + 'static,
    ) -> Result<T, Status> {
        on_session(self.session.clone(), f).await
    }

    /// The tonic service, with the protocol's message size limits.
    pub fn into_service(self) -> PolicyServiceServer<Self> {
        PolicyServiceServer::new(self)
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES)
    }

    /// Serves on `address` until `shutdown` completes.
    pub async fn serve(
        self,
        address: SocketAddr,
        shutdown: impl Future<Output = ()> + Send,
    ) -> Result<(), tonic::transport::Error> {
        tonic::transport::Server::builder()
            .add_service(self.into_service())
            .serve_with_shutdown(address, shutdown)
            .await
    }

    /// Serves on a bound `listener` (port 0 picks a free one) until `shutdown` completes.
    pub async fn serve_with_listener(
        self,
        listener: tokio::net::TcpListener,
        shutdown: impl Future<Output = ()> + Send,
    ) -> Result<(), tonic::transport::Error> {
        let incoming = tokio_stream::wrappers::TcpListenerStream::new(listener);
        tonic::transport::Server::builder()
            .add_service(self.into_service())
            .serve_with_incoming_shutdown(incoming, shutdown)
            .await
    }
}

type ChunkStream = Pin<Box<dyn Stream<Item = Result<proto::ActionChunk, Status>> + Send>>;

#[tonic::async_trait]
impl proto::policy_service_server::PolicyService for PolicyServer {
    async fn load(
        &self,
        request: Request<proto::LoadRequest>,
    ) -> Result<Response<proto::PolicyDescription>, Status> {
        let request = request.into_inner();
        let loader = self.loader.clone();
        let session = self.session.clone();
        tokio::task::spawn_blocking(move || {
            let served = loader(&request).map_err(Status::invalid_argument)?;
            let s = Session::new(served);
            let d = s.served.description.clone();
            *session.lock().unwrap_or_else(|e| e.into_inner()) = Some(s);
            Ok(Response::new(d))
        })
        .await
        .map_err(|e| Status::internal(format!("the loader failed: {e}")))?
    }

    async fn describe(
        &self,
        _request: Request<proto::PolicyDescribeRequest>,
    ) -> Result<Response<proto::PolicyDescription>, Status> {
        self.with_session(|s| Ok(s.served.description.clone()))
            .await
            .map(Response::new)
    }

    async fn reset(
        &self,
        _request: Request<proto::PolicyResetRequest>,
    ) -> Result<Response<proto::PolicyResetReply>, Status> {
        self.with_session(|s| {
            s.reset();
            Ok(proto::PolicyResetReply {})
        })
        .await
        .map(Response::new)
    }

    async fn act(
        &self,
        request: Request<proto::ActRequest>,
    ) -> Result<Response<proto::ActionChunk>, Status> {
        let request = request.into_inner();
        self.with_session(move |s| s.act(&request).map_err(status))
            .await
            .map(Response::new)
    }

    type ActStreamStream = ChunkStream;

    async fn act_stream(
        &self,
        request: Request<tonic::Streaming<proto::ActRequest>>,
    ) -> Result<Response<Self::ActStreamStream>, Status> {
        let mut inbound = request.into_inner();
        let session = self.session.clone();
        let (tx, rx) = tokio::sync::mpsc::channel(4);
        tokio::spawn(async move {
            while let Some(next) = inbound.next().await {
                let reply = match next {
                    Ok(req) => {
                        on_session(session.clone(), move |s| s.act(&req).map_err(status)).await
                    }
                    Err(e) => Err(e),
                };
                let failed = reply.is_err();
                if tx.send(reply).await.is_err() || failed {
                    break;
                }
            }
        });
        Ok(Response::new(Box::pin(
            tokio_stream::wrappers::ReceiverStream::new(rx),
        )))
    }
}
