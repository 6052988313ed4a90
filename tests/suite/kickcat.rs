//! The harness of the EtherCAT tests and bench: KickCAT's
//! `network_simulator` (`../shared/third_party/kickcat`), built once under
//! `target/kickcat`, emulating Ingenia EVS-NET CiA 402 drives on one end
//! of a veth pair inside a network namespace of its own; exobench runs in
//! the namespace on the other end. Also the testbed a lab would write for
//! that bus. `benches/ethercat.rs` includes this file.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;
use std::time::Duration;

/// KickCAT's trimmed source, beside the checkout.
pub fn kickcat_src() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/third_party/kickcat")
}

/// The simulator, built once per test run under `target/kickcat`, or why
/// it cannot be.
fn simulator() -> &'static Result<PathBuf, String> {
    static BUILT: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    BUILT.get_or_init(|| {
        let src = kickcat_src();
        if !src.join("build.sh").exists() {
            return Err(format!("{} is absent", src.display()));
        }
        let out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/kickcat");
        let bin = out.join("simulation/network_simulator");
        if bin.exists() {
            return Ok(bin);
        }
        for tool in ["cmake", "g++"] {
            if Command::new(tool).arg("--version").output().is_err() {
                return Err(format!("{tool} is not installed (apt-get install cmake g++ nlohmann-json3-dev libtinyxml2-dev)"));
            }
        }
        let built = Command::new("sh")
            .arg(src.join("build.sh"))
            .arg(&out)
            .output()
            .map_err(|e| format!("build.sh did not run: {e}"))?;
        if !built.status.success() || !bin.exists() {
            return Err(format!(
                "KickCAT's build failed: {}",
                String::from_utf8_lossy(&built.stdout)
            ));
        }
        Ok(bin)
    })
}

/// Emulated drives on a veth pair in a namespace of their own; stopped
/// and removed on drop, however the test ends.
pub struct Bus {
    pub netns: String,
    sim: Option<Child>,
    /// The drive configurations written for it, removed with it.
    configs: Vec<PathBuf>,
}

pub const MAIN_SIDE: &str = "ecat_m";

impl Bus {
    /// `drives` emulated drives, or `None` after printing why not.
    pub fn start(drives: usize) -> Option<Bus> {
        Bus::start_with(&vec![None; drives], 0)
    }

    /// One emulated drive per entry, in bus order: the plain Ingenia drive,
    /// or one with the behaviours of that JSON text's keys (KickCAT's
    /// README, "Drive behaviours"), written beside the bus; every drive
    /// taking `op_delay_ms` from SAFE-OP to OP (`KICKCAT_SIM_OP_DELAY_MS`:
    /// from the first OP request with valid outputs, as a real drive's
    /// application does).
    pub fn start_with(drives: &[Option<&str>], op_delay_ms: u32) -> Option<Bus> {
        if unsafe { libc::geteuid() } != 0 {
            super::skip::skip(
                "root (a network namespace and raw sockets)",
                "run the tests as root",
            );
            return None;
        }
        let bin = match simulator() {
            Ok(b) => b.clone(),
            Err(why) => {
                super::skip::skip(
                    &format!("KickCAT's EtherCAT emulator ({why})"),
                    "apt-get install cmake g++ nlohmann-json3-dev libtinyxml2-dev",
                );
                return None;
            }
        };
        static N: AtomicUsize = AtomicUsize::new(0);
        let netns = format!(
            "exb_ecat_{}_{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        );
        let mut bus = Bus {
            netns,
            sim: None,
            configs: Vec::new(),
        };
        let steps: [&[&str]; 4] = [
            &["netns", "add", &bus.netns],
            &[
                "-n", &bus.netns, "link", "add", MAIN_SIDE, "type", "veth", "peer", "name",
                "ecat_s",
            ],
            &["-n", &bus.netns, "link", "set", MAIN_SIDE, "up"],
            &["-n", &bus.netns, "link", "set", "ecat_s", "up"],
        ];
        for step in steps {
            if !super::skip::setup("ip", step, "network namespaces", "apt-get install iproute2") {
                return None;
            }
        }
        let configs = kickcat_src().join("simulation/slave_configs");
        let mut cmd = Command::new("ip");
        // Line-buffered, so its start line comes through the pipe at once.
        cmd.args(["netns", "exec", &bus.netns, "stdbuf", "-oL"])
            .arg(&bin)
            .args(["-i", "ecat_s", "-s"]);
        for (k, d) in drives.iter().enumerate() {
            match d {
                None => cmd.arg("ecat402-drive.json"),
                Some(keys) => {
                    let esi = configs.join("ecat402-drive.xml");
                    let json = format!(
                        "{{\"esi\": \"{}\", \"ds402_motor\": true, {keys}}}",
                        esi.display()
                    );
                    let p = std::env::temp_dir().join(format!("{}_drive_{k}.json", bus.netns));
                    std::fs::write(&p, json).unwrap();
                    bus.configs.push(p.clone());
                    cmd.arg(p)
                }
            };
        }
        let mut child = cmd
            .env("KICKCAT_SIM_OP_DELAY_MS", op_delay_ms.to_string())
            .current_dir(&configs)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("the simulator starts");
        // It says so once it has loaded the drives' ESI and opened its
        // socket; then it answers frames. Its output is drained after.
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(stdout)
                .lines()
                .map_while(Result::ok)
            {
                if line.starts_with("Start EtherCAT network simulator") {
                    let _ = tx.send(());
                }
            }
        });
        bus.sim = Some(child);
        // Built and permitted, it must start: not a skip.
        if let Err(e) = rx.recv_timeout(Duration::from_secs(30)) {
            let how = bus.sim.as_mut().and_then(|c| c.try_wait().ok().flatten());
            panic!("the simulator did not start within 30 s ({e}; exit {how:?})");
        }
        // The line comes just before its loop starts.
        std::thread::sleep(Duration::from_millis(100));
        Some(bus)
    }

    /// `exobench ARGS` run inside the namespace.
    pub fn exobench(&self, args: &[&str]) -> Output {
        Command::new("ip")
            .args(["netns", "exec", &self.netns])
            .arg(env!("CARGO_BIN_EXE_exobench"))
            .args(args)
            .output()
            .unwrap()
    }

    /// Ends the simulator: the bus is lost.
    pub fn kill(&mut self) {
        if let Some(mut c) = self.sim.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Drop for Bus {
    fn drop(&mut self) {
        self.kill();
        for p in &self.configs {
            let _ = std::fs::remove_file(p);
        }
        let _ = Command::new("ip")
            .args(["netns", "del", &self.netns])
            .output();
    }
}

/// One emulated bus at a time: each session cycles at 1 kHz, and two at
/// once on a 2-core machine would measure each other.
pub static SESSIONS: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The drives of the emulated bus, as a lab's testbed declares them: the
/// Ingenia identity from the ESI, the emulator's rated torque (0x6076 =
/// 1000 mN.m), 2^17 counts per revolution through the Wearable Walker's
/// 73.3:1 transmission. `limits` goes into each drive's `limits:`.
pub fn drives(limits: &str, product: &str) -> String {
    let mut s = String::new();
    for (k, joint) in ["l_hip", "l_knee", "r_hip", "r_knee"].iter().enumerate() {
        s += &format!(
            "      - joint: {joint}\n        subdevice: {{ position: {k} }}\n        \
             identity: {{ vendor: 0x029c, product: {product} }}\n        counts_per_rev: 131072\n        \
             gear_ratio: 73.3\n        rated_torque_mnm: 1000\n        direction: {}\n        \
             limits: {{ {limits} }}\n",
            if k % 2 == 0 { 1 } else { -1 }
        );
    }
    s
}

/// `testbeds/wearable_walker_ethercat.yaml` on the emulated bus: its
/// interface, the emulator's frame timeout, `replay` for the sensors the
/// drives do not have, the host's torque limit, and `drives` for its own.
pub fn ecat_testbed(
    dir: &std::path::Path,
    drives: &str,
    replay: &std::path::Path,
    torque_nm: f64,
) -> PathBuf {
    let file =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds/wearable_walker_ethercat.yaml");
    let text = std::fs::read_to_string(file).unwrap();
    let start = text.find("    drives:\n").expect("the file's drives");
    let end = text
        .find("\n# How this device's recordings")
        .expect("its ingest map");
    let text = format!("{}    drives:\n{drives}{}", &text[..start], &text[end..]);
    let swaps = [
        (
            "    interface: eth1\n",
            format!("    interface: {MAIN_SIDE}\n"),
        ),
        (
            "    frame_timeout_ms: 2\n",
            "    frame_timeout_ms: 20\n".to_owned(),
        ),
        (
            "    replay: walk.mcap\n",
            format!("    replay: {}\n", replay.display()),
        ),
        (
            "  torque_limit_nm: 40.0\n",
            format!("  torque_limit_nm: {torque_nm}\n"),
        ),
    ];
    let mut text = text;
    for (from, to) in swaps {
        assert!(text.contains(from), "the EtherCAT testbed has no `{from}`");
        text = text.replace(from, &to);
    }
    let p = dir.join("walker_ecat.yaml");
    std::fs::write(&p, text).unwrap();
    p
}

/// A recording of the simulated walker to take the insoles, cuffs and
/// ankles from (10 s on the virtual clock).
pub fn walk_recording(dir: &std::path::Path) -> PathBuf {
    let rec = dir.join("walk.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_exobench"))
        .args([
            "drive",
            "--sim",
            "--fast",
            "--duration",
            "10",
            "--no-panel",
            "--record",
        ])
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

/// `exobench drive` on the emulated bus (armed: on a bench).
pub fn drive_args(
    testbed: &std::path::Path,
    rec: &std::path::Path,
    seconds: &str,
    arm: bool,
) -> Vec<String> {
    let mut a: Vec<String> = [
        "drive",
        "--device",
        &format!("ethercat:{MAIN_SIDE}"),
        "--no-panel",
        "--duration",
        seconds,
        "--testbed",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.push(testbed.display().to_string());
    a.push("--record".into());
    a.push(rec.display().to_string());
    if arm {
        // The replay fills the insoles and cuffs: a bench, nobody wearing it.
        a.push("--arm".into());
        a.push("--bench".into());
    }
    a
}

impl Bus {
    pub fn exobench_owned(&self, args: &[String]) -> Output {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        self.exobench(&a)
    }
}
