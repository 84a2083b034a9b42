//! [`EnvClient`]: a blocking client of `EnvService` with a deadline on every call. The runtime's
//! systems are synchronous, so the client owns a single-threaded tokio runtime and blocks on it.

use std::time::Duration;

use tonic::transport::{Channel, Endpoint};

use crate::error::{BridgeError, BridgeResult};
use crate::proto::{self, env_service_client::EnvServiceClient};

/// Largest message either side accepts (several camera images of a large frame).
pub const MAX_MESSAGE_BYTES: usize = 64 << 20;

/// HTTP/2 flow-control window the client grants the server: a whole observation of several
/// cameras arrives without waiting for window updates.
pub const WINDOW_BYTES: u32 = 16 << 20;

/// A connection to one env server.
#[derive(Debug)]
pub struct EnvClient {
    runtime: tokio::runtime::Runtime,
    inner: EnvServiceClient<Channel>,
    address: String,
    timeout: Duration,
}

impl EnvClient {
    /// Connects to `address` (`host:port`); every later call must answer within `timeout`.
    pub fn connect(address: &str, timeout: Duration) -> BridgeResult<Self> {
        let fail = |message: String| BridgeError::Connect {
            address: address.to_string(),
            message,
        };
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| fail(format!("cannot start the I/O runtime: {e}")))?;
        let endpoint = Endpoint::from_shared(format!("http://{address}"))
            .map_err(|e| fail(format!("not an address: {e}")))?
            .connect_timeout(timeout)
            .tcp_nodelay(true)
            // HTTP/2's default 64 KiB windows would make the server wait for a window update
            // about every 64 KiB of a frame's images: a few round trips per step.
            .initial_stream_window_size(WINDOW_BYTES)
            .initial_connection_window_size(WINDOW_BYTES);
        let channel = runtime
            .block_on(endpoint.connect())
            .map_err(|e| fail(source_chain(&e)))?;
        let inner = EnvServiceClient::new(channel)
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES);
        Ok(Self {
            runtime,
            inner,
            address: address.to_string(),
            timeout,
        })
    }

    /// The server's address.
    pub fn address(&self) -> &str {
        &self.address
    }

    /// `Describe`.
    pub fn describe(&mut self) -> BridgeResult<proto::EnvDescription> {
        let mut c = self.inner.clone();
        self.call("Describe", async move {
            c.describe(proto::DescribeRequest {}).await
        })
    }

    /// `Reset`.
    pub fn reset(&mut self, request: proto::ResetRequest) -> BridgeResult<proto::StepReply> {
        let mut c = self.inner.clone();
        self.call("Reset", async move { c.reset(request).await })
    }

    /// `Step`.
    pub fn step(&mut self, request: proto::StepRequest) -> BridgeResult<proto::StepReply> {
        let mut c = self.inner.clone();
        self.call("Step", async move { c.step(request).await })
    }

    /// `ExpertAction`.
    pub fn expert_action(&mut self) -> BridgeResult<proto::ExpertActionReply> {
        let mut c = self.inner.clone();
        self.call("ExpertAction", async move {
            c.expert_action(proto::ExpertActionRequest {}).await
        })
    }

    /// Runs one call under the deadline.
    fn call<T>(
        &self,
        call: &'static str,
        future: impl Future<Output = Result<tonic::Response<T>, tonic::Status>>,
    ) -> BridgeResult<T> {
        let timeout = self.timeout;
        match self
            .runtime
            .block_on(async { tokio::time::timeout(timeout, future).await })
        {
            Ok(Ok(reply)) => Ok(reply.into_inner()),
            Ok(Err(status)) => Err(BridgeError::Status {
                call,
                code: status.code(),
                message: status.message().to_string(),
            }),
            Err(_) => Err(BridgeError::Deadline {
                call,
                after: timeout,
            }),
        }
    }
}

/// An error with its sources, `a: b: c` (tonic's transport errors hide the cause otherwise).
fn source_chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cur = c.source();
    }
    s
}
