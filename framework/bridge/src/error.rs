//! [`BridgeError`]: what went wrong on the wire, named so that a user can find it (the message
//! field, the RPC and its deadline, the server's command and its last words).

use std::time::Duration;

/// An error of the bridge.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// A message broke the protocol: a field is missing, has the wrong length or size, or holds
    /// a non-finite number.
    #[error("{field}: {message}")]
    Wire {
        /// The field's path, e.g. `StepReply.observation.cameras[0].rgb`.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// The server answered a call with an error status.
    #[error("EnvService.{call} failed: {code:?}: {message}")]
    Status {
        /// The RPC.
        call: &'static str,
        /// The gRPC status code.
        code: tonic::Code,
        /// The server's message.
        message: String,
    },
    /// A call got no answer within its deadline (the server hangs or is overloaded).
    #[error("EnvService.{call} got no answer within {:.1} s (the deadline of every call: `call_timeout_s`)", .after.as_secs_f64())]
    Deadline {
        /// The RPC.
        call: &'static str,
        /// The deadline.
        after: Duration,
    },
    /// The connection to the server failed or broke.
    #[error("cannot reach the env server at {address}: {message}")]
    Connect {
        /// `host:port`.
        address: String,
        /// Why.
        message: String,
    },
    /// The server process could not be started, or died.
    #[error("env server `{command}`: {message}")]
    Server {
        /// The launch command, as run.
        command: String,
        /// What happened, with the end of its stderr.
        message: String,
    },
    /// The `[task.params]` of the remote environment are wrong.
    #[error("task.params.{key}: {message}")]
    Param {
        /// The key.
        key: String,
        /// What is wrong.
        message: String,
    },
}

impl BridgeError {
    /// A protocol error at `field`.
    pub fn wire(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Wire {
            field: field.into(),
            message: message.into(),
        }
    }

    /// Whether the error means the server is gone or stuck (so the connection must be rebuilt
    /// before the next episode), rather than a bad message or a refused request.
    pub fn breaks_connection(&self) -> bool {
        match self {
            Self::Deadline { .. } | Self::Connect { .. } | Self::Server { .. } => true,
            Self::Status { code, .. } => matches!(
                code,
                tonic::Code::Unavailable | tonic::Code::Unknown | tonic::Code::Cancelled
            ),
            // A malformed observation leaves the server's episode in an unknown state.
            Self::Wire { .. } => true,
            Self::Param { .. } => false,
        }
    }
}

/// The bridge's results.
pub type BridgeResult<T> = Result<T, BridgeError>;
