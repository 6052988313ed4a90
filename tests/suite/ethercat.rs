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
