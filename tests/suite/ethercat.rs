//! The EtherCAT transport against an independent emulator: KickCAT's
//! `network_simulator` (`../shared/third_party/kickcat`), emulating
//! Ingenia EVS-NET CiA 402 drives (real ESC registers, SII EEPROM, CoE
//! mailbox, AL states) on one end of a veth pair, inside a network
//! namespace this test makes, with exobench's MainDevice on the other end.
//! What the drives should say comes from the vendor's ESI
//! (`ecat402-drive.xml`), not from exobench.

use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;
use std::time::Duration;

fn kickcat_src() -> PathBuf {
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
struct Bus {
    netns: String,
    sim: Option<Child>,
}

const MAIN_SIDE: &str = "ecat_m";

impl Bus {
    /// `drives` emulated drives, or `None` after printing why not.
    fn start(drives: usize) -> Option<Bus> {
        if unsafe { libc::geteuid() } != 0 {
            eprintln!(
                "skipped: the EtherCAT tests need root (a network namespace and raw sockets)"
            );
            return None;
        }
        let bin = match simulator() {
            Ok(b) => b.clone(),
            Err(why) => {
                eprintln!("skipped: no EtherCAT emulator: {why}");
                return None;
            }
        };
        static N: AtomicUsize = AtomicUsize::new(0);
        let netns = format!(
            "exb_ecat_{}_{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        );
        let mut bus = Bus { netns, sim: None };
        let ip = |args: &[&str]| Command::new("ip").args(args).output();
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
            match ip(step) {
                Ok(o) if o.status.success() => {}
                Ok(o) => {
                    eprintln!(
                        "skipped: `ip {}` failed: {}",
                        step.join(" "),
                        String::from_utf8_lossy(&o.stderr).trim()
                    );
                    return None;
                }
                Err(e) => {
                    eprintln!("skipped: `ip` did not run ({e}): install iproute2");
                    return None;
                }
            }
        }
        let configs = kickcat_src().join("simulation/slave_configs");
        let mut cmd = Command::new("ip");
        // Line-buffered, so its start line comes through the pipe at once.
        cmd.args(["netns", "exec", &bus.netns, "stdbuf", "-oL"])
            .arg(&bin)
            .args(["-i", "ecat_s", "-s"]);
        for _ in 0..drives {
            cmd.arg("ecat402-drive.json");
        }
        let mut child = cmd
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
    fn exobench(&self, args: &[&str]) -> Output {
        Command::new("ip")
            .args(["netns", "exec", &self.netns])
            .arg(env!("CARGO_BIN_EXE_exobench"))
            .args(args)
            .output()
            .unwrap()
    }

    /// Ends the simulator: the bus is lost.
    fn kill(&mut self) {
        if let Some(mut c) = self.sim.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Drop for Bus {
    fn drop(&mut self) {
        self.kill();
        let _ = Command::new("ip")
            .args(["netns", "del", &self.netns])
            .output();
    }
}

/// The objects the ESI's default RxPDO (0x1600) and TxPDO (0x1A00) map.
const RX_1600: [(u64, u64); 4] = [(0x6040, 16), (0x607A, 32), (0x60FF, 32), (0x6060, 8)];
const TX_1A00: [(u64, u64); 4] = [(0x6041, 16), (0x6064, 32), (0x606C, 32), (0x6061, 8)];

fn entries(pdo: &serde_json::Value) -> Vec<(u64, u64)> {
    pdo["entries"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| (e["index"].as_u64().unwrap(), e["bits"].as_u64().unwrap()))
        .collect()
}

#[test]
fn the_scan_lists_the_emulated_drives_with_their_identity_and_pdo_maps() {
    let Some(bus) = Bus::start(4) else { return };
    let out = bus.exobench(&["ethercat", "scan", MAIN_SIDE, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let found: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(found.len(), 4);
    for (i, d) in found.iter().enumerate() {
        assert_eq!(d["position"], i);
        assert_eq!(d["address"], 0x1000 + i as u64);
        // The ESI: Ingenia (0x029c), EVS-NET, product 0x03b11002.
        assert_eq!(d["vendor"], 0x029c);
        assert_eq!(d["product"], 0x03b1_1002);
        assert_eq!(d["name"], "EVS-NET-01");
        assert_eq!(d["state"], "PreOp");
        assert_eq!(d["rx_pdos"][0]["index"], 0x1600);
        assert_eq!(entries(&d["rx_pdos"][0]), RX_1600);
        assert_eq!(d["tx_pdos"][0]["index"], 0x1A00);
        assert_eq!(entries(&d["tx_pdos"][0]), TX_1A00);
    }
    // As text: each entry with its standard name.
    let text = bus.exobench(&["ethercat", "scan", MAIN_SIDE]);
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(
        text.starts_with("4 SubDevices\n#0 0x1000 EVS-NET-01: vendor 0x0000029c"),
        "{text}"
    );
    for line in [
        "0x6040:00 16 bit  controlword",
        "0x6064:00 32 bit  position actual value",
    ] {
        assert_eq!(text.matches(line).count(), 4, "{line}\n{text}");
    }
}

#[test]
fn a_bus_that_does_not_answer_is_an_error_naming_the_interface() {
    let Some(mut bus) = Bus::start(1) else { return };
    bus.kill();
    let out = bus.exobench(&["ethercat", "scan", MAIN_SIDE]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("EtherCAT bus ecat_m: no answer"), "{err}");
    let out = bus.exobench(&["ethercat", "scan", "no_such_if"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no_such_if: there is no such network interface"),
        "{err}"
    );
}

/// One emulated bus at a time: each session cycles at 1 kHz, and two at
/// once on a 2-core machine would measure each other.
static SESSIONS: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The drives of the emulated bus, as a lab's testbed declares them: the
/// Ingenia identity from the ESI, the emulator's rated torque (0x6076 =
/// 1000 mN.m), 2^17 counts per revolution through the Wearable Walker's
/// 73.3:1 transmission. `limits` goes into each drive's `limits:`.
fn drives(limits: &str, product: &str) -> String {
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

/// The Wearable Walker's testbed at 1 kHz on the emulated bus, the
/// sensors the drives do not have from `replay`.
fn ecat_testbed(
    dir: &std::path::Path,
    drives: &str,
    replay: &std::path::Path,
    torque_nm: f64,
) -> PathBuf {
    let walker = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds/wearable_walker.yaml"),
    )
    .unwrap();
    let text = walker
        .replace("  control_hz: 100\n", "  control_hz: 1000\n")
        .replace("  torque_limit_nm: 40.0\n", &format!("  torque_limit_nm: {torque_nm}\n"))
        .replace(
            "\ndevice:\n",
            &format!(
                "\ndevice:\n  ethercat:\n    interface: {MAIN_SIDE}\n    \
                 # The emulator on a loaded 2-core machine: a frame's round trip\n    \
                 # reaches milliseconds.\n    frame_timeout_ms: 20\n    replay: {}\n    drives:\n{drives}",
                replay.display()
            ),
        );
    assert!(text.contains("ethercat:") && text.contains("control_hz: 1000"));
    super::common::write(dir, "walker_ecat.yaml", &text)
}

/// A recording of the simulated walker to take the insoles, cuffs and
/// ankles from (10 s on the virtual clock).
fn walk_recording(dir: &std::path::Path) -> PathBuf {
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

/// `exobench drive` on the emulated bus.
fn drive_args(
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
        a.push("--arm".into());
    }
    a
}

impl Bus {
    fn exobench_owned(&self, args: &[String]) -> Output {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        self.exobench(&a)
    }
}

/// Actuated joint k's standardized index.
const JOINT: [usize; 4] = [0, 1, 3, 4];

#[test]
fn a_session_in_cst_moves_the_emulated_motors_with_the_torque_and_scores() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(bus) = Bus::start(4) else { return };
    let dir = super::common::tmp();
    let walk = walk_recording(dir.path());
    let limits = "max_current_permille: 500, software_position_limits: true, quick_stop_option: 2";
    let tb = ecat_testbed(dir.path(), &drives(limits, "0x03b11002"), &walk, 40.0);
    let rec = dir.path().join("ecat.mcap");
    let out = bus.exobench_owned(&drive_args(&tb, &rec, "10", true));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("the session's duration was reached"), "{err}");
    assert!(err.contains("link: cycles "), "{err}");
    assert!(err.contains("period error p50"), "{err}");

    // The recording: 10 000 ticks at 1 kHz, every one a fresh frame from the bus.
    let r = exobench::replay::ReplayDevice::open(&rec).unwrap();
    let ticks = r.ticks();
    assert!(ticks.len() >= 9_990, "{} ticks", ticks.len());
    let fresh = ticks.iter().filter(|t| t.fresh).count();
    assert!(fresh as f64 > 0.99 * ticks.len() as f64, "{fresh} fresh");
    // Once every drive is enabled (the arm's few cycles of shutdown, switch
    // on, enable operation), the torque it reports applying has the sign of
    // a steady command a few cycles before (the command goes out with the
    // next cycle; the emulated ESC passes it on a cycle or two later; its
    // report includes its friction's share of each velocity step, about 2 %),
    // and stays within the host's limit. Commands are in thousandths of
    // rated torque: 0.0733 N.m at the joint.
    let enabled = exobench::device::STATUS_ARMED;
    let quantum = 1e-3 * 73.3 + 1e-9;
    let (mut n, mut same) = (0usize, 0usize);
    for w in ticks.windows(6) {
        for k in 0..4 {
            let (cmd, applied) = (w[0].command[k], w[5].frame.torque[k]);
            assert!(
                applied.abs() <= 1.05 * 40.0,
                "joint {k}: {applied} N.m applied"
            );
            let steady = w[..5]
                .iter()
                .all(|t| (t.command[k] - cmd).abs() < 0.2 * cmd.abs());
            if w[0].frame.status & enabled != 0 && steady && cmd.abs() > 3.0 * quantum {
                n += 1;
                same += usize::from(applied.signum() == cmd.signum());
            }
        }
    }
    assert!(
        n > 1000 && same as f64 >= 0.99 * n as f64,
        "{same} of {n} torques applied had the command's sign"
    );
    // Position and velocity change with the torque's sign.
    let lag = 3;
    let mut moved = [0usize; 4];
    let mut pushed = [0usize; 4];
    for w in ticks.windows(lag + 1) {
        for k in 0..4 {
            let cmd = w[0].command[k];
            if cmd.abs() > 2.0 * quantum {
                pushed[k] += 1;
                if w[lag].frame.qd[JOINT[k]].signum() == cmd.signum() {
                    moved[k] += 1;
                }
            }
        }
    }
    for k in 0..4 {
        assert!(pushed[k] > 200, "joint {k}: {} ticks pushed", pushed[k]);
        assert!(
            moved[k] as f64 > 0.8 * pushed[k] as f64,
            "joint {k}: the velocity had the torque's sign in {} of {} ticks",
            moved[k],
            pushed[k]
        );
        let q: Vec<f64> = ticks.iter().map(|t| t.frame.q[JOINT[k]]).collect();
        let span =
            q.iter().cloned().fold(f64::MIN, f64::max) - q.iter().cloned().fold(f64::MAX, f64::min);
        assert!(span > 1e-3, "joint {k} moved {span} rad");
    }
    // The sensors the drives lack came from the replay: the insoles walk.
    let heel: Vec<f64> = ticks.iter().map(|t| t.frame.fsr[0]).collect();
    assert!(heel.iter().cloned().fold(0.0, f64::max) > 100.0);
    // And it scored live.
    let pi = dir.path().join("ecat_pi");
    assert!(
        std::fs::read_dir(&pi).map(|d| d.count()).unwrap_or(0) > 0,
        "no PI files in {}",
        pi.display()
    );

    // The limits the testbed names were written: the drives hold them.
    let scan = bus.exobench(&["ethercat", "scan", MAIN_SIDE, "--json"]);
    let found: Vec<serde_json::Value> = serde_json::from_slice(&scan.stdout).unwrap();
    for (k, d) in found.iter().enumerate() {
        let value = |index: u64, sub: u64| {
            d["drive"]
                .as_array()
                .unwrap()
                .iter()
                .find(|o| o["index"] == index && o["sub"] == sub)
                .unwrap()["value"]
                .clone()
        };
        assert_eq!(value(0x6073, 0), 500, "drive {k}");
        assert_eq!(value(0x605A, 0), 2, "drive {k}");
        // The hip's range −30°…125°, the knee's −5°…125°, in counts.
        let (lo, hi) = if k % 2 == 0 {
            (-30.0f64, 125.0f64)
        } else {
            (-5.0, 125.0)
        };
        let c = |deg: f64| (deg.to_radians() / (std::f64::consts::TAU / (131072.0 * 73.3))).round();
        let dir = if k % 2 == 0 { 1.0 } else { -1.0 };
        let (a, b) = (dir * c(lo), dir * c(hi));
        assert_eq!(value(0x607D, 1).as_f64().unwrap(), a.min(b), "drive {k}");
        assert_eq!(value(0x607D, 2).as_f64().unwrap(), a.max(b), "drive {k}");
        // Neither is in the emulated drive's dictionary.
        assert!(value(0x6072, 0).is_null() && value(0x6080, 0).is_null());
    }
}

#[test]
fn no_torque_reaches_a_drive_before_the_arm_and_none_past_the_limit() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(bus) = Bus::start(4) else { return };
    let dir = super::common::tmp();
    let walk = walk_recording(dir.path());
    // Disarmed: the drives switched on, no torque, nothing moves.
    let tb = ecat_testbed(dir.path(), &drives("", "0x03b11002"), &walk, 40.0);
    let rec = dir.path().join("disarmed.mcap");
    let out = bus.exobench_owned(&drive_args(&tb, &rec, "2", false));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = exobench::replay::ReplayDevice::open(&rec).unwrap();
    let first = r.ticks()[0].frame;
    for t in r.ticks() {
        for k in 0..4 {
            assert_eq!(t.frame.torque[k], 0.0);
            assert_eq!(t.command[k], 0.0);
            assert_eq!(
                t.frame.q[JOINT[k]], first.q[JOINT[k]],
                "joint {k} moved disarmed"
            );
        }
        assert_eq!(t.mode, Some(exobench::device::Mode::Off));
    }
    // Armed, with a 0.15 N.m limit (2 thousandths of rated at the joint)
    // the controller asks past: every torque sent and applied is within it.
    let tb = ecat_testbed(dir.path(), &drives("", "0x03b11002"), &walk, 0.15);
    let rec = dir.path().join("limited.mcap");
    let out = bus.exobench_owned(&drive_args(&tb, &rec, "4", true));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let r = exobench::replay::ReplayDevice::open(&rec).unwrap();
    let mut at_limit = 0;
    let mut largest = 0.0f64;
    for t in r.ticks() {
        for k in 0..4 {
            assert!(t.command[k].abs() <= 0.15 + 1e-9, "{}", t.command[k]);
            // What the drive applies: the host's limit in whole thousandths.
            assert!(t.frame.torque[k].abs() <= 0.1467, "{}", t.frame.torque[k]);
            largest = largest.max(t.command[k].abs());
            if t.command[k].abs() > 0.1499 {
                at_limit += 1;
            }
        }
    }
    // The controller saturates at the testbed's limit, and the layers
    // under it hold it too.
    assert!(
        at_limit > 100,
        "{at_limit} commands at the limit (largest {largest} N.m)"
    );
}

#[test]
fn a_testbed_that_does_not_match_the_bus_is_refused_before_anything_moves() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(bus) = Bus::start(4) else { return };
    let dir = super::common::tmp();
    let walk = walk_recording(dir.path());
    let cases = [
        // A wrong identity.
        (
            drives("", "0x03b11003"),
            "#0 0x1000 EVS-NET-01: is vendor 0x0000029c product 0x03b11002",
        ),
        // A limit the drive's dictionary lacks: it stays out of OP.
        (
            drives("max_torque: true", "0x03b11002"),
            "0x6072:00 (max torque)",
        ),
        (
            drives("max_motor_speed: 3000", "0x03b11002"),
            "0x6080:00 (max motor speed)",
        ),
        // A drive the bus does not have.
        (
            drives("", "0x03b11002").replace("position: 3", "position: 4"),
            "at position 4, but the bus has 4 SubDevices",
        ),
    ];
    for (d, want) in cases {
        let tb = ecat_testbed(dir.path(), &d, &walk, 40.0);
        let rec = dir.path().join("refused.mcap");
        let out = bus.exobench_owned(&drive_args(&tb, &rec, "2", true));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{want}: {err}");
        assert!(err.contains(want), "wanted `{want}` in: {err}");
        assert!(!rec.exists(), "a recording was started");
    }
    // Nothing was left beyond PRE-OP.
    let scan = bus.exobench(&["ethercat", "scan", MAIN_SIDE, "--json"]);
    let found: Vec<serde_json::Value> = serde_json::from_slice(&scan.stdout).unwrap();
    assert!(found.iter().all(|d| d["state"] == "PreOp"));
}

/// A session that loses its bus at 2 s, by `lose`: it ends with exit 1
/// within the tolerance, zero torque and quick stop, a safety event naming
/// the SubDevices lost.
fn loses_its_bus(lose: impl FnOnce(&mut Bus)) {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(mut bus) = Bus::start(4) else { return };
    let dir = super::common::tmp();
    let walk = walk_recording(dir.path());
    let tb = ecat_testbed(dir.path(), &drives("", "0x03b11002"), &walk, 40.0);
    let rec = dir.path().join("lost.mcap");
    let args = drive_args(&tb, &rec, "20", true);
    let child = Command::new("ip")
        .args(["netns", "exec", &bus.netns])
        .arg(env!("CARGO_BIN_EXE_exobench"))
        .args(&args)
        .stderr(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    lose(&mut bus);
    let t = std::time::Instant::now();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        t.elapsed() < Duration::from_secs(5),
        "ended {:?} after",
        t.elapsed()
    );
    assert!(
        err.contains("#0 0x1000 EVS-NET-01, #1 0x1001 EVS-NET-01, #2 0x1002 EVS-NET-01, #3 0x1003 EVS-NET-01 stopped answering"),
        "{err}"
    );
    // The recording was finished and holds the fault path.
    let r = exobench::replay::ReplayDevice::open(&rec).unwrap();
    let ticks = r.ticks();
    let stopped = r
        .operator_script()
        .unwrap()
        .iter()
        .find(|(_, q)| *q == exobench::driver::safety::Request::Stop)
        .map(|(t, _)| *t as usize)
        .expect("the stop is recorded");
    assert!(stopped > 1500, "stopped early, at tick {stopped}");
    // The third cycle in a row without an answer (the testbed's default
    // tolerance) takes the fault path, and its tick sends zero torque.
    let run = ticks[..=stopped]
        .iter()
        .rev()
        .take_while(|t| !t.fresh)
        .count();
    assert_eq!(
        run, 3,
        "{run} ticks without a frame up to the stop at {stopped}"
    );
    assert_eq!(ticks.len(), stopped + 1, "ticks after the stop");
    // The stop is recorded with the SubDevices lost.
    let faults = r.device_faults();
    assert_eq!(faults.len(), 1, "{faults:?}");
    assert_eq!(faults[0].0 as usize, stopped);
    assert_eq!(faults[0].1, 0b1111 << 24, "{:#x}", faults[0].1);
    for t in &ticks[stopped..] {
        assert!(t.command.iter().all(|c| *c == 0.0));
    }
}

#[test]
fn a_pulled_cable_ends_the_session_in_the_fault_path() {
    loses_its_bus(|bus| {
        let o = Command::new("ip")
            .args(["-n", &bus.netns, "link", "set", MAIN_SIDE, "down"])
            .output()
            .unwrap();
        assert!(o.status.success());
    });
}

#[test]
fn a_bus_that_dies_ends_the_session_in_the_fault_path() {
    loses_its_bus(Bus::kill);
}
