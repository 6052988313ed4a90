//! The ROS 2 tests' harness (the benches include it too): Eclipse Cyclone
//! DDS through its Python binding (`tests/ros2/peer.py`) as the lab's
//! nodes, and exobench beside it, in a network namespace of the harness's
//! own whose only interface is `lo`, multicast on, so discovery and data
//! stay inside it.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// One ROS 2 session at a time: each runs in real time at 100 Hz.
pub static SESSIONS: std::sync::Mutex<()> = std::sync::Mutex::new(());

pub fn peer_script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ros2/peer.py")
}

/// A network namespace with `lo` up and multicast on it, removed on drop.
pub struct Domain {
    pub netns: String,
}

impl Domain {
    /// The namespace, or `None` after printing why not.
    pub fn start() -> Option<Domain> {
        if unsafe { libc::geteuid() } != 0 {
            super::skip::skip(
                "root (a network namespace of its own)",
                "run the tests as root",
            );
            return None;
        }
        let py = Command::new("python3")
            .args(["-c", "import cyclonedds.domain, mcap_ros2.decoder"])
            .output();
        match py {
            Ok(o) if o.status.success() => {}
            Ok(o) => {
                super::skip::skip(
                    &format!(
                        "Cyclone DDS's Python binding ({})",
                        String::from_utf8_lossy(&o.stderr)
                            .lines()
                            .last()
                            .unwrap_or("")
                    ),
                    "pip install cyclonedds==11.0.1 mcap mcap-ros2-support",
                );
                return None;
            }
            Err(e) => {
                super::skip::skip(&format!("python3 ({e})"), "apt-get install python3");
                return None;
            }
        }
        static N: AtomicUsize = AtomicUsize::new(0);
        let d = Domain {
            netns: format!(
                "exb_ros2_{}_{}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ),
        };
        let steps: [&[&str]; 4] = [
            &["netns", "add", &d.netns],
            &["-n", &d.netns, "link", "set", "lo", "up"],
            &["-n", &d.netns, "link", "set", "lo", "multicast", "on"],
            &["-n", &d.netns, "route", "add", "224.0.0.0/4", "dev", "lo"],
        ];
        for step in steps {
            if !super::skip::setup("ip", step, "network namespaces", "apt-get install iproute2") {
                return None;
            }
        }
        Some(d)
    }

    pub fn command(&self, program: &str) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.netns, program]);
        c
    }

    /// `exobench live --ros2 ARGS` started inside the namespace; returns
    /// once it says it is watching.
    pub fn live(&self, args: &[&str]) -> Watcher {
        self.live_with(args, &[])
    }

    /// [`Domain::live`] with environment variables `env` set.
    pub fn live_with(&self, args: &[&str], env: &[(&str, &str)]) -> Watcher {
        let mut child = self
            .command(env!("CARGO_BIN_EXE_exobench"))
            .args(["live", "--ros2"])
            .args(args)
            .envs(env.iter().copied())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let stderr = child.stderr.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let lines = std::thread::spawn(move || {
            let mut all = String::new();
            for l in BufReader::new(stderr).lines().map_while(Result::ok) {
                if l.starts_with("live: watching") {
                    let _ = tx.send(());
                }
                all.push_str(&l);
                all.push('\n');
            }
            all
        });
        rx.recv_timeout(Duration::from_secs(30))
            .expect("exobench live starts watching within 30 s");
        Watcher {
            child,
            lines: Some(lines),
            peak_rss_kib: 0,
            cpu_ticks: 0,
        }
    }

    /// `exobench live --ros2` on `record` with the Wearable Walker's
    /// testbed, ending 2 s after the last message, no panel, and `extra`.
    pub fn watch(&self, record: &Path, extra: &[&str]) -> Watcher {
        self.watch_until_idle(record, "2", extra)
    }

    /// [`Domain::watch`], ending `idle_s` after the last message.
    pub fn watch_until_idle(&self, record: &Path, idle_s: &str, extra: &[&str]) -> Watcher {
        let tb = testbed();
        let mut args = vec![
            "--testbed",
            tb.to_str().unwrap(),
            "--record",
            record.to_str().unwrap(),
            "--idle-timeout",
            idle_s,
            "--no-panel",
        ];
        args.extend_from_slice(extra);
        self.live(&args)
    }

    /// The peer in `mode` (`publish`, `drive`) on `recording`, inside the
    /// namespace.
    pub fn peer(&self, mode: &str, recording: &Path) -> Command {
        let mut c = self.command("python3");
        c.arg(peer_script()).arg(mode).arg(recording);
        c
    }

    /// The peer, publishing `recording` with `args`; waits for its end.
    pub fn publish(&self, recording: &Path, args: &[&str]) -> Output {
        self.peer("publish", recording).args(args).output().unwrap()
    }
}

impl Drop for Domain {
    fn drop(&mut self) {
        let _ = Command::new("ip")
            .args(["netns", "del", &self.netns])
            .output();
    }
}

/// A running `exobench live`.
pub struct Watcher {
    child: Child,
    lines: Option<std::thread::JoinHandle<String>>,
    peak_rss_kib: u64,
    cpu_ticks: u64,
}

impl Watcher {
    /// Waits for its end (its idle timeout), sampling its resident memory;
    /// its exit status, stdout and stderr.
    pub fn wait(self, within: Duration) -> (Option<i32>, String, String) {
        let (c, o, e, _) = self.wait_measured(within);
        (c, o, e)
    }

    /// CPU time it used until the last sample before its end, s (clock
    /// ticks of 10 ms).
    pub fn cpu_s(&self) -> f64 {
        self.cpu_ticks as f64 / 100.0
    }

    /// [`Watcher::wait`], with its peak resident memory, KiB.
    pub fn wait_measured(self, within: Duration) -> (Option<i32>, String, String, u64) {
        let (c, o, e, k, _) = self.wait_measured_cpu(within);
        (c, o, e, k)
    }

    /// [`Watcher::wait_measured`], with the CPU time it used, s.
    pub fn wait_measured_cpu(
        mut self,
        within: Duration,
    ) -> (Option<i32>, String, String, u64, f64) {
        let end = Instant::now() + within;
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            if Instant::now() > end {
                let _ = self.child.kill();
                panic!("exobench live did not end within {within:?}");
            }
            let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id()));
            if let Some(kib) = status.ok().and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("VmRSS:"))
                    .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
            }) {
                self.peak_rss_kib = self.peak_rss_kib.max(kib);
            }
            // utime + stime, fields 14 and 15 (after the name's parenthesis).
            let stat = std::fs::read_to_string(format!("/proc/{}/stat", self.child.id()));
            if let Some(t) = stat.ok().and_then(|s| {
                let f: Vec<u64> = s
                    .rsplit_once(')')?
                    .1
                    .split_whitespace()
                    .skip(11)
                    .take(2)
                    .filter_map(|x| x.parse().ok())
                    .collect();
                (f.len() == 2).then(|| f[0] + f[1])
            }) {
                self.cpu_ticks = self.cpu_ticks.max(t);
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        let mut out = String::new();
        use std::io::Read;
        self.child
            .stdout
            .take()
            .unwrap()
            .read_to_string(&mut out)
            .unwrap();
        let err = self.lines.take().unwrap().join().unwrap();
        let cpu = self.cpu_s();
        (status.code(), out, err, self.peak_rss_kib, cpu)
    }
}

impl Drop for Watcher {
    /// However the test ends, the process does not outlive it.
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A simulated walk of `secs` s recorded by exobench: the lab's topics
/// the peer publishes.
pub fn walk(dir: &Path, secs: u32) -> PathBuf {
    let rec = dir.join("walk.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_exobench"))
        .args(["drive", "--sim", "--fast", "--no-panel", "--duration"])
        .arg(secs.to_string())
        .arg("--record")
        .arg(&rec)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    rec
}

/// The nine lab topics of the Wearable Walker's testbed.
pub const LAB_TOPICS: [&str; 9] = [
    "/joint_states",
    "/exo/torque_command",
    "/insole/left",
    "/insole/right",
    "/cuff/l_thigh",
    "/cuff/l_shin",
    "/cuff/r_thigh",
    "/cuff/r_shin",
    "/exo/phase",
];

pub fn testbed() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("testbeds/wearable_walker.yaml")
}

/// The line of `report` about `topic`.
pub fn topic_line<'a>(report: &'a str, topic: &str) -> &'a str {
    let key = format!("live: topic {topic} (");
    report
        .lines()
        .find(|l| l.starts_with(&key))
        .unwrap_or_else(|| panic!("no line for {topic} in {report}"))
}

/// The number before `what` in `line` ("1000 messages").
pub fn count(line: &str, what: &str) -> f64 {
    let at = line
        .find(&format!(" {what}"))
        .unwrap_or_else(|| panic!("no `{what}` in {line}"));
    line[..at]
        .rsplit([' ', ','])
        .next()
        .unwrap()
        .parse()
        .unwrap()
}
