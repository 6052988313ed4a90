//! The guardian of a session that commands torque over ROS 2: a process
//! of its own, on its own DDS participant, that publishes zero torque on
//! the command topic as soon as the session's process is gone, however it
//! went (SIGKILL, a panic, the OOM killer), then exits.
//!
//! A lab's forward command controller keeps its last command for ever
//! (ros2_controllers issue 95 asks for a timeout; none exists yet), so a
//! session that dies between two commands would leave that torque on a
//! person's joints. The guardian learns of the death from a pipe: the
//! session holds its write end, and writes to it once, `live`, with its
//! first torque command; the kernel closes it when the session's process
//! ends, and the guardian's read returns. A session that never commanded
//! torque leaves nothing to zero, and its guardian publishes nothing.
//!
//! The guardian is the session's own program started again with
//! [`GUARDIAN_ENV`] set (`main` hands over to [`serve_if_asked`] before
//! anything else). It leaves the session's process group (`setsid`), so a
//! Ctrl-C at the terminal reaches the session alone, which ends with its
//! own zero command. It publishes with the session's QoS on the same
//! topic, as the session's message type and in the controller's joint
//! order, five zeros 10 ms apart, stamped with the wall clock.

use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use serde::{Deserialize, Serialize};

use super::command::{CommandEncoder, CommandType};
use super::dds::{Graph, RawMessage};
use crate::error::{Error, Result};

/// The environment variable that makes the program a guardian; its value
/// is the [`Watch`] as JSON.
pub const GUARDIAN_ENV: &str = "EXOBENCH_ROS2_GUARDIAN";

/// How long the session waits for its guardian to say it is ready.
const READY_WAIT: Duration = Duration::from_secs(10);

/// What a guardian watches over.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Watch {
    /// The ROS 2 domain.
    pub domain: u16,
    /// The network interface, as the session's.
    pub interface: Option<String>,
    /// The node the ROS tools see it as (the session's, `_guardian` added).
    pub node: super::node::NodeName,
    /// The command topic.
    pub topic: String,
    /// Its message type (`std_msgs/msg/Float64MultiArray`).
    pub msg_type: String,
    /// The command's deadline QoS, s: the session's control period.
    pub deadline_s: f64,
    /// The controller's joints in its order (the zero command's size).
    pub joints: Vec<String>,
}

/// The session's side: the guardian's process, its stdin the pipe whose
/// end tells it the session is gone.
pub struct Guardian {
    child: Child,
}

impl Guardian {
    /// Starts the guardian of `watch` and waits until its writer is up.
    pub fn spawn(watch: &Watch) -> Result<Guardian> {
        let exe = std::env::current_exe().map_err(|e| guard_error(format!("its program: {e}")))?;
        let spec = serde_json::to_string(watch).map_err(|e| guard_error(e.to_string()))?;
        let mut cmd = Command::new(exe);
        cmd.env(GUARDIAN_ENV, spec)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        {
            use std::os::unix::process::CommandExt;
            // SAFETY: setsid is async-signal-safe, and nothing else runs
            // between fork and exec.
            unsafe {
                cmd.pre_exec(|| {
                    libc::setsid();
                    Ok(())
                });
            }
        }
        let mut child = cmd
            .spawn()
            .map_err(|e| guard_error(format!("cannot start it: {e}")))?;
        let out = child.stdout.take().expect("piped");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut line = String::new();
            let _ = BufReader::new(out).read_line(&mut line);
            let _ = tx.send(line);
        });
        let said = match rx.recv_timeout(READY_WAIT) {
            Ok(l) if l.trim() == "ready" => return Ok(Guardian { child }),
            Ok(l) => format!("it did not start (`{}`)", l.trim()),
            Err(_) => format!("it was not ready within {} s", READY_WAIT.as_secs()),
        };
        let _ = child.kill();
        let _ = child.wait();
        Err(guard_error(said))
    }

    /// Its process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The pipe's write end, for the thread that publishes the commands.
    pub fn pipe(&mut self) -> Option<Pipe> {
        self.child.stdin.take().map(|p| Pipe { p, said: false })
    }
}

/// The write end of a guardian's pipe: closed with this process.
pub struct Pipe {
    p: std::process::ChildStdin,
    said: bool,
}

impl Pipe {
    /// Tells the guardian that torque is being commanded (once; a short
    /// write to a pipe does not block).
    pub fn live(&mut self) {
        if !self.said {
            self.said = true;
            let _ = self.p.write_all(b"live\n");
        }
    }
}

impl Drop for Guardian {
    fn drop(&mut self) {
        // The pipe closed is the session's end: the guardian publishes its
        // zeros (after the session's own) and exits, reaped here.
        drop(self.child.stdin.take());
        let _ = self.child.wait();
    }
}

fn guard_error(m: String) -> Error {
    Error::io(
        std::path::Path::new("ros2"),
        std::io::Error::other(format!("the command topic's guardian: {m}")),
    )
}

/// In a guardian's process ([`GUARDIAN_ENV`] set): watches, then returns
/// the exit status; `None` in any other process.
pub fn serve_if_asked() -> Option<i32> {
    let spec = std::env::var(GUARDIAN_ENV).ok()?;
    Some(match serve(&spec) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("ros2 guardian: {e}");
            1
        }
    })
}

fn serve(spec: &str) -> Result<()> {
    let w: Watch = serde_json::from_str(spec).map_err(|e| guard_error(e.to_string()))?;
    let graph = Graph::join(w.domain, w.interface.as_deref())?;
    let writer = graph.command_writer(&w.topic, &w.msg_type, w.deadline_s)?;
    graph.announce(&w.node)?;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "ready");
    let _ = out.flush();
    drop(out);
    // Blocks until the session's process is gone.
    let mut said = String::new();
    let _ = std::io::stdin().lock().read_to_string(&mut said);
    if !said.lines().any(|l| l == "live") {
        return Ok(());
    }
    let kind = CommandType::of(&w.msg_type).unwrap_or(CommandType::MultiArray);
    let mut enc = CommandEncoder::new(kind, &w.joints);
    let zeros = vec![0.0; w.joints.len()];
    for _ in 0..5 {
        // Stamped now: the session's clock is gone with it.
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        let msg = RawMessage(enc.encode(now, &zeros).to_vec());
        let _ = writer.write(msg, None);
        std::thread::sleep(Duration::from_millis(10));
    }
    // A reliable writer's last samples need a moment to reach the readers.
    std::thread::sleep(Duration::from_millis(100));
    Ok(())
}
