//! Helpers shared by the test modules.

use std::path::PathBuf;

/// `../shared/data` beside the checkout, or `None` (with a message) when a
/// user's clone does not have it.
pub fn shared_data() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    if p.join("eurobench").is_dir() {
        Some(p)
    } else {
        super::skip::skip(
            "../shared/data beside the checkout (the project's recordings)",
            "only the project's CI and developers have it",
        );
        None
    }
}

/// A fresh temporary folder, removed with everything in it when dropped.
/// (Not the `tempfile` crate: its `rustix` turns on `bitflags/std`, and that
/// feature, unified into the test build only, made `cargo test --release`
/// compile polars a second time.)
pub struct TempDir(PathBuf);

impl TempDir {
    /// The folder.
    pub fn path(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A fresh temporary folder: a name no other test or process has.
pub fn tmp() -> TempDir {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let base = std::env::temp_dir();
    loop {
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let p = base.join(format!("exobench-test-{}-{n}", std::process::id()));
        // create_dir fails on an existing folder, so each name is taken once.
        match std::fs::create_dir(&p) {
            Ok(()) => return TempDir(p),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => panic!("temporary folder {}: {e}", p.display()),
        }
    }
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write(dir: &std::path::Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write fixture");
    p
}

/// Asserts `|a - b| <= tol` with a message naming `what`.
pub fn assert_close(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b} (tolerance {tol})");
}

/// Ingest options writing to `out`, no salvage, no force, 1 s minimum segment.
pub fn ingest_opts(out: &std::path::Path) -> exobench::ingest::IngestOptions {
    exobench::ingest::IngestOptions {
        out: out.to_path_buf(),
        salvage: false,
        force: false,
        min_segment_s: 1.0,
    }
}

/// `exobench drive --arm --controller fsm` against the UDP device at
/// `addr` for `seconds`, with the session `key`, recorded to `record`, run
/// from the checkout.
pub fn drive_udp(
    key: &std::path::Path,
    addr: std::net::SocketAddr,
    seconds: &str,
    record: &std::path::Path,
) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "drive",
            "--arm",
            "--controller",
            "fsm",
            "--duration",
            seconds,
        ])
        .arg("--key")
        .arg(key)
        .arg("--device")
        .arg(format!("udp:{addr}"))
        .arg("--record")
        .arg(record)
        .output()
        .unwrap()
}

/// A session key for the device link, made by `exobench keygen` in `dir`.
pub fn keygen(dir: &std::path::Path) -> PathBuf {
    let key = dir.join("lab.key");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
        .args(["keygen", "--out"])
        .arg(&key)
        .output()
        .expect("run keygen");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    key
}

/// `exobench device-sim` on a free loopback port with `key`, for `seconds`:
/// the process (kill it when done) and the address it printed.
pub fn device_sim(
    key: &std::path::Path,
    seconds: u32,
) -> (std::process::Child, std::net::SocketAddr) {
    use std::io::BufRead;
    let mut sim = std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["device-sim", "--listen", "127.0.0.1:0", "--duration"])
        .arg(seconds.to_string())
        .arg("--key")
        .arg(key)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start device-sim");
    let mut line = String::new();
    std::io::BufReader::new(sim.stdout.take().expect("its stdout"))
        .read_line(&mut line)
        .expect("its address");
    let addr = line
        .trim()
        .parse()
        .unwrap_or_else(|_| panic!("device-sim printed {line:?}"));
    (sim, addr)
}

/// `device` behind the host-side safety layer with `t`'s limits and
/// watchdog, armed at its first good frame (as `drive --arm`).
pub fn armed<D: exobench::device::Device>(
    device: D,
    t: &exobench::config::testbed::Testbed,
) -> exobench::driver::safety::Safety<D> {
    use exobench::driver::safety::{Safety, SafetyConfig};
    Safety::new(device, SafetyConfig::of(t).armed_at_start())
}

/// As [`armed`], with the watchdog at `seconds`.
pub fn armed_with_watchdog<D: exobench::device::Device>(
    device: D,
    t: &exobench::config::testbed::Testbed,
    seconds: f64,
) -> exobench::driver::safety::Safety<D> {
    use exobench::driver::safety::{Safety, SafetyConfig};
    Safety::new(
        device,
        SafetyConfig::of(t).armed_at_start().with_watchdog(seconds),
    )
}
