//! [`ServerProcess`]: an env server that skil starts itself (`task.params.launch`), in its own
//! process group so that stopping it also stops whatever it started, with the end of its output
//! kept for error messages.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read};
use std::os::unix::process::CommandExt;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::error::{BridgeError, BridgeResult};

/// Lines of the server's output kept for messages.
const TAIL_LINES: usize = 20;

/// How long a failed call waits for the server's exit status before reporting without it.
const EXIT_WAIT: Duration = Duration::from_millis(500);

/// How long a server may take to exit after SIGTERM before it is killed.
const STOP_GRACE: Duration = Duration::from_secs(3);

/// A running env server started from a command line.
#[derive(Debug)]
pub struct ServerProcess {
    command: String,
    child: Child,
    tail: Arc<Mutex<VecDeque<String>>>,
}

impl ServerProcess {
    /// Starts `template` with `{port}` replaced by `port`. The command line is split like a
    /// POSIX shell would (quotes, escapes) but run without one.
    pub fn spawn(template: &str, port: u16) -> BridgeResult<Self> {
        let command = template.replace("{port}", &port.to_string());
        let fail = |message: String| BridgeError::Server {
            command: command.clone(),
            message,
        };
        let words = shlex::split(&command)
            .filter(|w| !w.is_empty())
            .ok_or_else(|| fail("cannot split the command line (unbalanced quotes?)".into()))?;
        let mut child = Command::new(&words[0])
            .args(&words[1..])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0)
            .spawn()
            .map_err(|e| fail(format!("cannot start `{}`: {e}", words[0])))?;
        let tail = Arc::new(Mutex::new(VecDeque::new()));
        if let Some(out) = child.stdout.take() {
            keep_tail(out, tail.clone());
        }
        if let Some(err) = child.stderr.take() {
            keep_tail(err, tail.clone());
        }
        tracing::info!(%command, pid = child.id(), "started the env server");
        Ok(Self {
            command,
            child,
            tail,
        })
    }

    /// The command line as run.
    pub fn command(&self) -> &str {
        &self.command
    }

    /// The exit status, once the server has exited.
    pub fn exited(&mut self) -> Option<ExitStatus> {
        self.child.try_wait().ok().flatten()
    }

    /// The last lines the server printed, oldest first.
    pub fn output_tail(&self) -> String {
        let tail = self.tail.lock().unwrap_or_else(|e| e.into_inner());
        tail.iter().cloned().collect::<Vec<_>>().join("\n")
    }

    /// An error that says the server exited (with its status and last output) or, while it
    /// still runs, `message`.
    pub fn failure(&mut self, message: &str) -> BridgeError {
        // A dying server's connection breaks a moment before the process can be reaped.
        let t0 = Instant::now();
        while self.exited().is_none() && t0.elapsed() < EXIT_WAIT {
            std::thread::sleep(Duration::from_millis(10));
        }
        let message = match self.exited() {
            Some(status) => format!("{message}: the server exited ({status})"),
            None => message.to_string(),
        };
        let tail = self.output_tail();
        BridgeError::Server {
            command: self.command.clone(),
            message: if tail.is_empty() {
                message
            } else {
                format!("{message}; its last output:\n{tail}")
            },
        }
    }

    /// Stops the server's process group: SIGTERM, then SIGKILL after a grace period.
    pub fn stop(&mut self) {
        if self.exited().is_some() {
            return;
        }
        let group = -(self.child.id() as i32);
        // SAFETY: kill(2) on our own child's process group; no memory is shared.
        unsafe { libc::kill(group, libc::SIGTERM) };
        let t0 = Instant::now();
        while t0.elapsed() < STOP_GRACE {
            if self.exited().is_some() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        // SAFETY: as above.
        unsafe { libc::kill(group, libc::SIGKILL) };
        let _ = self.child.wait();
    }
}

impl Drop for ServerProcess {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Reads `stream` line by line on a thread, logging each line and keeping the last ones.
fn keep_tail(stream: impl Read + Send + 'static, tail: Arc<Mutex<VecDeque<String>>>) {
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines().map_while(Result::ok) {
            tracing::debug!(target: "skil_bridge::server", "{line}");
            let mut t = tail.lock().unwrap_or_else(|e| e.into_inner());
            if t.len() == TAIL_LINES {
                t.pop_front();
            }
            t.push_back(line);
        }
    });
}

/// A TCP port on 127.0.0.1 that was free a moment ago, for a server skil starts.
pub fn free_port() -> BridgeResult<u16> {
    std::net::TcpListener::bind(("127.0.0.1", 0))
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .map_err(|e| BridgeError::Connect {
            address: "127.0.0.1:0".into(),
            message: format!("no free port: {e}"),
        })
}
