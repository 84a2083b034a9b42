//! What can go wrong when opening or writing a recording.

use std::path::PathBuf;

/// An error of a [`crate::Recording`].
#[derive(Debug, thiserror::Error)]
pub enum RerunError {
    /// The `.rrd` file could not be created.
    #[error("cannot create the rerun recording {path}: {source}")]
    File {
        /// The file.
        path: PathBuf,
        /// What the SDK reported.
        source: rerun::RecordingStreamError,
    },
    /// The viewer address is not a rerun proxy URL, or the stream could not be started.
    #[error(
        "cannot stream to the rerun viewer at {address} (expected e.g. \
         rerun+http://127.0.0.1:9876/proxy or 127.0.0.1:9876): {source}"
    )]
    Connect {
        /// The address as given.
        address: String,
        /// What the SDK reported.
        source: rerun::RecordingStreamError,
    },
    /// Nothing listens at the viewer's address.
    #[error(
        "no rerun viewer listens at {address} ({reason}): start one with `rerun` (its gRPC \
         port is 9876), or record into a file with --rerun FILE.rrd"
    )]
    NotListening {
        /// The address as given.
        address: String,
        /// Why connecting failed.
        reason: String,
    },
    /// The viewer did not take the recording's data in time (is it running at that address?).
    #[error(
        "the rerun viewer at {address} did not take the recording within {}s (is `rerun` \
         running there?): {source}",
        crate::recording::VIEWER_WAIT.as_secs()
    )]
    Viewer {
        /// The address as given.
        address: String,
        /// What the SDK reported.
        source: rerun::sink::SinkFlushError,
    },
    /// Data waiting to be written could not be flushed to the file or viewer.
    #[error("cannot finish the rerun recording: {0}")]
    Flush(#[from] rerun::sink::SinkFlushError),
    /// The robot model could not place its links for a configuration.
    #[error("robot links for the recording: {0}")]
    Kinematics(#[from] skil_kinematics::KinematicsError),
}
