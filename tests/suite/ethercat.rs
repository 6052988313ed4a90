//! The EtherCAT transport against an independent emulator: KickCAT's
//! `network_simulator` (`../shared/third_party/kickcat`), emulating
//! Ingenia EVS-NET CiA 402 drives (real ESC registers, SII EEPROM, CoE
//! mailbox, AL states) on one end of a veth pair, inside a network
//! namespace this test makes, with exobench's MainDevice on the other end.
//! What the drives should say comes from the vendor's ESI
//! (`ecat402-drive.xml`), not from exobench.

use std::process::{Command, Stdio};
use std::time::Duration;

use super::kickcat::{drive_args, drives, ecat_testbed, walk_recording, Bus, MAIN_SIDE, SESSIONS};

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

/// Actuated joint k's standardized index.
const JOINT: [usize; 4] = [0, 1, 3, 4];

#[test]
fn a_session_in_cst_moves_the_emulated_motors_with_the_torque_and_scores() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(bus) = Bus::start(4) else { return };
    let dir = super::common::tmp();
    let walk = walk_recording(dir.path());
    // Every limit the drive has is set by default; the current's is given.
    let limits = "max_current_permille: 500";
    let tb = ecat_testbed(dir.path(), &drives(limits, "0x03b11002"), &walk, 40.0);
    let rec = dir.path().join("ecat.mcap");
    let out = bus.exobench_owned(&drive_args(&tb, &rec, "10", true));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("the session's duration was reached"), "{err}");
    assert!(
        err.contains("link: exchanges before OP ") && err.contains(", cycles "),
        "{err}"
    );
    assert!(err.contains("period error p50"), "{err}");
    // What each drive's limits came to, printed before the session and kept
    // in its metadata.
    let limits_line = "drive: l_knee drive limits: 0x6073 500‰, 0x607D -3335964..133439 counts, \
                       0x605A 2, 0x6007 3, SM watchdog 50 ms; not in its dictionary: 0x6072 or \
                       0x60E0/0x60E1 (max torque), 0x6080 (max motor speed)";
    assert!(err.contains(limits_line), "{err}");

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
    // As any session's: it replays to the same commands, and ingests into
    // standardized trials.
    let exo = |args: &[&std::ffi::OsStr]| {
        let o = Command::new(env!("CARGO_BIN_EXE_exobench"))
            .args(args)
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(o.status.success(), "{e}");
        e
    };
    let again = dir.path().join("again.mcap");
    let e = exo(&[
        "drive".as_ref(),
        "--replay".as_ref(),
        rec.as_os_str(),
        "--record".as_ref(),
        again.as_os_str(),
        "--testbed".as_ref(),
        tb.as_os_str(),
    ]);
    assert!(e.contains("all identical to the recording"), "{e}");
    let std_dir = dir.path().join("standardized");
    exo(&[
        "ingest".as_ref(),
        rec.as_os_str(),
        "--out".as_ref(),
        std_dir.as_os_str(),
    ]);
    let trials = std::fs::read_dir(&std_dir)
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .ends_with("_jointAngles.csv")
        })
        .count();
    assert!(trials > 0, "no trial ingested");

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
        assert_eq!(value(0x6007, 0), 3, "drive {k}");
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
    // Disarmed: the drives switched on, no torque, nothing moves. Two
    // sensors are the drives' own PDO entries, mapped after the CST ones:
    // the hip drive's secondary encoder as the ankle, the knee drive's
    // analog input as a heel FSR (the emulator holds both at 0).
    let sensors = "    sensors:\n      - { channel: angle.l_ankle, subdevice: { position: 0 }, \
                   object: '0x2051:00', type: i32, scale: 1.0e-5, offset: 0.1 }\n      \
                   - { channel: fsr.l_heel, subdevice: { position: 1 }, object: '0x2082:00', \
                   type: f32, offset: 12.5 }\n";
    let tb = ecat_testbed(
        dir.path(),
        &(drives("", "0x03b11002") + sensors),
        &walk,
        40.0,
    );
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
        assert_eq!(t.frame.torque, [0.0; 4]);
        assert_eq!(t.command, [0.0; 4]);
        for j in JOINT {
            assert_eq!(t.frame.q[j], first.q[j], "joint {j} moved disarmed");
        }
        assert_eq!(t.mode, Some(exobench::device::Mode::Off));
        assert_eq!((t.frame.q[2], t.frame.fsr[0]), (0.1, 12.5));
    }
    // The rest still comes from the replay: the right heel walks.
    assert!(r.ticks().iter().any(|t| t.frame.fsr[4] > 100.0));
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
        // A sensor the drive's dictionary lacks.
        (
            drives("", "0x03b11002")
                + "    sensors:\n      - { channel: angle.l_ankle, subdevice: { position: 0 }, \
                   object: '0x2999:00', type: i32 }\n",
            "l_hip drive: 0x2999:00 (vendor object) is not in its dictionary",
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

/// A bus in memory behind [`ProcessImage`]: 4 drives that follow the
/// CiA 402 controlword as the emulator's do, apply the target torque when
/// enabled, and can be made to fault or to stop answering. The fault path
/// the emulator cannot show (its drives never fault) is tested on it.
mod fake {
    use exobench::transport::ethercat::device::{Exchange, ProcessImage};
    use std::sync::{Arc, Mutex};

    #[derive(Default)]
    pub struct Drives {
        /// Each drive's statusword.
        pub status: [u16; 4],
        /// Each drive's error code (0x603F).
        pub code: [u16; 4],
        /// What each drive was last sent: controlword and target torque.
        pub sent: [(u16, i16); 4],
        /// Cycles to come with a short working counter.
        pub silent: u32,
        /// A drive whose fault a reset does not clear.
        pub stuck: Option<usize>,
        /// Cycles of enable operation each drive takes from switched on to
        /// operation enabled (a brake releasing).
        pub enable_delay: [u32; 4],
        /// Drives that ignore the controlword, their statusword held (safe
        /// torque off).
        pub held: [bool; 4],
        /// A mode a drive shows whatever it is asked (0x6061).
        pub mode: [Option<i8>; 4],
        waited: [u32; 4],
    }

    pub struct Image {
        pub drives: Arc<Mutex<Drives>>,
        sizes: Vec<(usize, usize)>,
    }

    impl Image {
        pub fn new() -> (Image, Arc<Mutex<Drives>>) {
            let d = Arc::new(Mutex::new(Drives {
                status: [0x0040; 4],
                ..Drives::default()
            }));
            (
                Image {
                    drives: d.clone(),
                    sizes: vec![(15, 5); 4],
                },
                d,
            )
        }
    }

    impl ProcessImage for Image {
        fn sizes(&self) -> &[(usize, usize)] {
            &self.sizes
        }
        fn label(&self, k: usize) -> &str {
            ["#0 fake", "#1 fake", "#2 fake", "#3 fake"][k]
        }
        fn expected_wkc(&self) -> u16 {
            12
        }
        fn interface(&self) -> &str {
            "fake0"
        }
        fn request_op(&mut self) -> Result<(), String> {
            Ok(())
        }
        fn exchange(&mut self, outputs: &[u8], inputs: &mut [u8]) -> Result<Exchange, String> {
            let mut d = self.drives.lock().unwrap();
            if d.silent > 0 {
                d.silent -= 1;
                return Ok(Exchange {
                    wkc: 9,
                    not_op: 0b0100,
                    clock: None,
                });
            }
            for k in 0..4 {
                let o = &outputs[5 * k..5 * k + 5];
                let cw = u16::from_le_bytes([o[0], o[1]]);
                let torque = i16::from_le_bytes([o[3], o[4]]);
                let rising_reset = cw & 0x80 != 0 && d.sent[k].0 & 0x80 == 0;
                d.sent[k] = (cw, torque);
                if d.status[k] & 0x4F == 0x08 && rising_reset && d.stuck != Some(k) {
                    d.status[k] = 0x0040;
                    d.code[k] = 0;
                }
                let s = d.status[k];
                let braked = d.waited[k] < d.enable_delay[k];
                if (0x0F, 0x23) == (cw & 0x0F, s & 0x6F) && braked {
                    d.waited[k] += 1;
                } else if s & 0x4F != 0x08 && !d.held[k] {
                    d.waited[k] = 0;
                    d.status[k] = match (cw & 0x0F, s & 0x6F) {
                        (c, _) if c & 0x02 == 0 => 0x0040,
                        // Quick stop (0x605A = 2): to switch on disabled.
                        (c, 0x27) if c & 0x06 == 0x02 => 0x0040,
                        (0x06, _) => 0x0031,
                        (0x07, 0x21 | 0x27) => 0x0033,
                        (0x0F, 0x21 | 0x23) => 0x0037,
                        _ => s,
                    };
                }
                let enabled = d.status[k] & 0x6F == 0x27;
                let i = &mut inputs[15 * k..15 * k + 15];
                i[0..2].copy_from_slice(&d.status[k].to_le_bytes());
                i[10..12].copy_from_slice(&(if enabled { torque } else { 0 }).to_le_bytes());
                i[12..14].copy_from_slice(&d.code[k].to_le_bytes());
                // The mode the outputs ask, unless the drive shows another.
                i[14] = d.mode[k].map_or(o[2], |m| m as u8);
            }
            Ok(Exchange {
                wkc: 12,
                not_op: 0,
                clock: None,
            })
        }
    }
}

type FakeDevice = exobench::transport::ethercat::device::EthercatDevice<fake::Image>;

/// The device over the fake bus, not started.
fn fake_bus() -> (FakeDevice, std::sync::Arc<std::sync::Mutex<fake::Drives>>) {
    use exobench::transport::ethercat::device::{DriveIo, EthercatDevice, Layout};
    use exobench::transport::ethercat::section::Scaling;
    let (image, drives) = fake::Image::new();
    let scaling = Scaling {
        rad_per_count: 1e-6,
        rad_s_per_unit: 1e-6,
        zero: 0,
        nm_per_permille: 0.0733,
    };
    let layout = Layout {
        drives: std::array::from_fn(|k| DriveIo {
            subdevice: k,
            scaling,
            max_permille: 545,
        }),
        sensors: Vec::new(),
        wkc_tolerance: 3,
        op_timeout_s: 10.0,
        enable_timeout_s: 1.0,
    };
    (EthercatDevice::new(image, layout, None).unwrap(), drives)
}

/// The device over the fake bus, started, behind the safety layer armed
/// at its first frame.
fn fake_device() -> (
    exobench::driver::safety::Safety<FakeDevice>,
    std::sync::Arc<std::sync::Mutex<fake::Drives>>,
) {
    use exobench::device::Device;
    let testbed = exobench::config::testbed::Testbed::load(std::path::Path::new(
        exobench::defaults::DEVICE_TESTBED,
    ))
    .unwrap();
    let (mut dev, drives) = fake_bus();
    dev.start().unwrap();
    // Fault reset, shutdown, switch on: every drive switched on, no torque.
    assert!(drives.lock().unwrap().status.iter().all(|s| *s == 0x0033));
    (super::common::armed(dev, &testbed), drives)
}

/// Safe torque off mid-session latches the stop. No drive is enabled again
/// until the operator resets and arms (`Driver::reset_fault`); then torque starts at zero and
/// ramps at the testbed's rate from what the drives applied, not from the
/// command, though one drive took 50 cycles to enable (a brake releasing).
#[test]
fn after_a_stop_only_the_operators_arm_enables_again_and_torque_ramps_from_zero() {
    use exobench::device::{Command, Mode};
    use exobench::driver::safety::{EventKind, State};
    let (mut s, drives) = fake_device();
    drives.lock().unwrap().enable_delay = [0, 0, 0, 50];
    let cmd = Command {
        torque: [30.0, -30.0, 30.0, -30.0],
        mode: Mode::Torque,
        ..Command::default()
    };
    let tick = std::cell::Cell::new(0u64);
    // What each drive was sent, cycle by cycle: (controlword, torque ‰).
    let run = |s: &mut exobench::driver::safety::Safety<_>, n: usize| {
        let mut sent = Vec::with_capacity(n);
        for _ in 0..n {
            let t = tick.get();
            s.read(t as f64 * 1e-3, t).unwrap();
            s.write(&cmd, 1e-3, t as f64 * 1e-3, t).unwrap();
            tick.set(t + 1);
            sent.push(drives.lock().unwrap().sent);
        }
        sent
    };
    // 6000 N.m/s at 1 kHz is 6 N.m a cycle: 82 thousandths of 0.0733 N.m.
    let ramps_from_zero = |sent: &[[(u16, i16); 4]]| {
        let first = sent
            .iter()
            .position(|c| c.iter().any(|&(_, t)| t != 0))
            .expect("torque after the arm");
        // Torque to none until every drive is enabled (the r_knee's brake).
        assert!(first >= 50, "torque at cycle {first}");
        for k in 0..4 {
            let mut prev = 0i16;
            for c in &sent[first..] {
                assert!(
                    (c[k].1 - prev).abs() <= 83,
                    "joint {k}: {prev} → {}",
                    c[k].1
                );
                prev = c[k].1;
            }
            assert_eq!(prev.abs(), 409, "joint {k} reaches 30 N.m");
        }
    };
    // While the r_knee's brake releases, the panel's line says which drive
    // keeps the session from torque.
    let mut first = run(&mut s, 20);
    assert_eq!(
        s.operator().state_line(),
        "ARMED, the r_knee drive not yet enabled (s or space: stop)"
    );
    first.extend(run(&mut s, 180));
    assert_eq!(s.operator().state_line(), "ARMED (s or space: stop)");
    assert!(s.counts().holding_ticks >= 50, "{:?}", s.counts());
    ramps_from_zero(&first);
    // Safe torque off on the l_knee drive: switch on disabled, no fault.
    {
        let mut d = drives.lock().unwrap();
        d.status[1] = 0x0040;
        d.held[1] = true;
    }
    run(&mut s, 1);
    assert_eq!(s.state(), State::Stopped);
    assert!(s
        .events()
        .iter()
        .any(|e| matches!(e.kind, EventKind::Device(_)) && e.to_string().contains("l_knee")));
    // Released: the stop holds, and no drive is told to enable.
    drives.lock().unwrap().held[1] = false;
    let idle = run(&mut s, 300);
    assert_eq!(s.state(), State::Stopped);
    for c in &idle[5..] {
        assert!(
            c.iter().all(|&(cw, t)| cw & 0x0F != 0x0F && t == 0),
            "{c:?}"
        );
    }
    // The operator's reset and arm (`Driver::reset_fault`): every drive
    // walked up again, torque from zero.
    s.reset(tick.get() as f64 * 1e-3, tick.get());
    s.operator().arm();
    ramps_from_zero(&run(&mut s, 300));
    assert_eq!(s.state(), State::Armed);
}

/// A drive that shows another mode mid-session, while enabled, is a stop
/// naming it and its mode: zero torque to every joint from that cycle.
#[test]
fn a_mode_change_mid_session_is_a_stop_naming_the_drive() {
    use exobench::device::{Command, Mode};
    use exobench::driver::safety::State;
    let (mut s, drives) = fake_device();
    let cmd = Command {
        torque: [3.0, -3.0, 3.0, -3.0],
        mode: Mode::Torque,
        ..Command::default()
    };
    let step = |s: &mut exobench::driver::safety::Safety<_>, t: u64| {
        s.read(t as f64 * 1e-3, t).unwrap();
        s.write(&cmd, 1e-3, t as f64 * 1e-3, t).unwrap();
    };
    for t in 0..50 {
        step(&mut s, t);
    }
    assert_eq!(s.state(), State::Armed);
    assert!(drives.lock().unwrap().sent.iter().all(|&(_, t)| t != 0));
    // The r_hip drive now runs cyclic synchronous velocity (9).
    drives.lock().unwrap().mode[2] = Some(9);
    step(&mut s, 50);
    assert_eq!(s.state(), State::Stopped);
    let said: Vec<String> = s.events().iter().map(|e| e.to_string()).collect();
    assert!(
        said.iter().any(|e| e.contains("the r_hip drive")
            && e.contains("0x6061 (modes of operation display) = 9")),
        "{said:?}"
    );
    step(&mut s, 51);
    assert!(drives.lock().unwrap().sent.iter().all(|&(_, t)| t == 0));
}

#[test]
fn a_drive_fault_stops_every_joint_within_a_cycle_and_is_recorded_with_its_code() {
    use exobench::device::{Command, Mode};
    use exobench::driver::safety::{EventKind, State};
    use exobench::transport::ethercat::cia402;
    let (mut s, drives) = fake_device();
    let cmd = Command {
        torque: [5.0, -5.0, 5.0, -5.0],
        mode: Mode::Torque,
        ..Command::default()
    };
    // Armed at the first frame: shutdown → switch on → enable operation.
    let mut tick = 0u64;
    let mut step = |s: &mut exobench::driver::safety::Safety<_>| {
        let f = s.read(tick as f64 * 1e-3, tick).unwrap();
        s.write(&cmd, 1e-3, tick as f64 * 1e-3, tick).unwrap();
        tick += 1;
        f
    };
    for _ in 0..5 {
        step(&mut s);
    }
    assert_eq!(s.device().states(), [cia402::State::Enabled; 4]);
    let f = step(&mut s).unwrap();
    assert_eq!(drives.lock().unwrap().sent[0], (0x000F, 68)); // 5 N.m in 0.0733 N.m steps
    assert!((f.torque[0] - 68.0 * 0.0733).abs() < 1e-9);
    // The r_hip drive faults with an overcurrent (0x2310).
    {
        let mut d = drives.lock().unwrap();
        d.status[2] = 0x0008;
        d.code[2] = 0x2310;
    }
    let f = step(&mut s).unwrap();
    assert!(f.status & exobench::device::STATUS_FAULT != 0);
    assert_eq!(s.state(), State::Stopped);
    let events: Vec<String> = s.events().iter().map(|e| e.to_string()).collect();
    assert!(
        s.events().iter().any(|e| e.kind
            == EventKind::Device(exobench::device::DeviceFault::Drive {
                joint: 2,
                code: 0x2310
            })),
        "{events:?}"
    );
    assert!(
        events
            .iter()
            .any(|e| e.contains("the r_hip drive's fault, error code 0x2310")),
        "{events:?}"
    );
    // The next cycle carries it: zero torque everywhere, quick stop for
    // the drives still enabled, the faulted one's power stage off (no
    // fault reset during a session).
    step(&mut s);
    let sent = drives.lock().unwrap().sent;
    assert_eq!(sent, [(0x0002, 0), (0x0002, 0), (0x0000, 0), (0x0002, 0)]);
    // And it stays so, whatever the controller asks.
    for _ in 0..20 {
        step(&mut s);
    }
    assert!(drives.lock().unwrap().sent.iter().all(|(_, t)| *t == 0));
    assert_eq!(
        drives.lock().unwrap().status[2],
        0x0008,
        "reset during the session"
    );
    let c = s.counters();
    assert_eq!(c.device_fault, 1 + 2 + (0x2310 << 8));
}

#[test]
fn a_short_working_counter_takes_the_fault_path_after_the_tolerance() {
    use exobench::device::{Command, Device, DeviceFault, Mode};
    use exobench::driver::safety::State;
    let (mut s, drives) = fake_device();
    let cmd = Command {
        torque: [5.0; 4],
        mode: Mode::Torque,
        ..Command::default()
    };
    for tick in 0..10 {
        s.read(tick as f64 * 1e-3, tick).unwrap();
        s.write(&cmd, 1e-3, tick as f64 * 1e-3, tick).unwrap();
    }
    // Two cycles short: tolerated (the testbed's tolerance is 3). The
    // cycles, short or not, allocate nothing.
    drives.lock().unwrap().silent = 2;
    let before = super::counting::allocs();
    for tick in 10..14 {
        s.read(tick as f64 * 1e-3, tick).unwrap();
        s.write(&cmd, 1e-3, tick as f64 * 1e-3, tick).unwrap();
    }
    assert_eq!(super::counting::allocs(), before, "the cycles allocated");
    assert_eq!(s.state(), State::Armed);
    assert!(drives.lock().unwrap().sent.iter().all(|(_, t)| *t == 68));
    // Three in a row: the fault path, naming the SubDevice not in OP.
    drives.lock().unwrap().silent = 3;
    for tick in 14..17 {
        assert_eq!(s.read(tick as f64 * 1e-3, tick).unwrap(), None);
        s.write(&cmd, 1e-3, tick as f64 * 1e-3, tick).unwrap();
    }
    assert_eq!(s.state(), State::Stopped);
    assert_eq!(s.device().fault(), Some(DeviceFault::Lost(0b0100)));
    // The next cycle sends the quick stop and ends the session.
    let e = s.read(0.017, 17).unwrap_err().to_string();
    assert!(
        e.contains("EtherCAT bus fake0: #2 fake stopped answering (3 cycles in a row"),
        "{e}"
    );
    assert_eq!(drives.lock().unwrap().sent, [(0x0002, 0); 4]);
}

#[test]
fn a_section_that_is_wrong_is_an_error_naming_its_field_before_the_bus_is_touched() {
    let dir = super::common::tmp();
    let walk = dir.path().join("absent.mcap");
    let good = drives("", "0x03b11002");
    let cases = [
        (
            good.replace("joint: l_knee", "joint: l_ankle"),
            "field `device.ethercat.drives[1].joint`: `l_ankle` is not an actuated joint",
        ),
        (
            good.replace("joint: r_knee", "joint: l_hip"),
            "field `device.ethercat.drives[3].joint`: l_hip has two drives",
        ),
        (
            good.replace("direction: -1", "direction: 2"),
            "field `device.ethercat.drives[1].direction`: must be 1 or -1",
        ),
        (
            good.replace("subdevice: { position: 0 }", "subdevice: { position: 0, alias: 3 }"),
            "field `device.ethercat.drives[0].subdevice`: give one of `position` and `alias`",
        ),
        (
            good.replacen("limits: {  }", "limits: { quick_stop_option: 6 }", 1),
            "field `device.ethercat.drives[0].limits.quick_stop_option`: must be 0 to 3",
        ),
        (
            good.replacen("limits: {  }", "limits: { opt_out: [max_speed] }", 1),
            "unknown variant `max_speed`",
        ),
        (
            good.replace("product: 0x03b11002", "product: 0xZZ"),
            "`0xZZ` is not a number",
        ),
        (
            good.clone() + "    sensors:\n      - { channel: angle.l_hip, subdevice: { position: 0 }, object: '0x2051:00', type: i32 }\n",
            "field `device.ethercat.sensors[0].channel`: angle.l_hip comes from its joint's drive",
        ),
        // The replay is read before the bus is opened; the error names
        // the key that gave it.
        (good, "field `device.ethercat.replay`: "),
    ];
    for (d, want) in cases {
        let tb = ecat_testbed(dir.path(), &d, &walk, 40.0);
        let out = Command::new(env!("CARGO_BIN_EXE_exobench"))
            .args(drive_args(&tb, &dir.path().join("x.mcap"), "1", true))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{want}: {err}");
        assert!(err.contains(want), "wanted `{want}` in: {err}");
        assert!(err.contains("walker_ecat.yaml"), "{err}");
    }
}

/// A frame lost while commissioning (the emulator never sees the bus's
/// third frame, early in the bring-up) times the bring-up out; exobench
/// closes the bus, brings it up again from INIT, and the session runs, its
/// link report counting two bring-ups.
#[test]
fn a_frame_lost_while_commissioning_brings_the_bus_up_again() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(bus) = Bus::start(4) else { return };
    // nftables on the emulator's side of the pair, in the bus's namespace:
    // drop EtherCAT frame number 3 (and, a million frames on, the next).
    for rule in [
        "add table netdev lose",
        "add chain netdev lose in { type filter hook ingress device ecat_s priority 0 ; }",
        "add rule netdev lose in ether type 0x88a4 numgen inc mod 1000000 == 2 drop",
    ] {
        let args: Vec<&str> = ["netns", "exec", &bus.netns, "nft"]
            .into_iter()
            .chain(rule.split(' '))
            .collect();
        if !super::skip::setup(
            "ip",
            &args,
            "nftables' netdev tables",
            "apt-get install nftables",
        ) {
            return;
        }
    }
    let dir = super::common::tmp();
    let walk = walk_recording(dir.path());
    let tb = ecat_testbed(dir.path(), &drives("", "0x03b11002"), &walk, 40.0);
    let rec = dir.path().join("again.mcap");
    let out = bus.exobench_owned(&drive_args(&tb, &rec, "1", true));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let link = err.lines().find(|l| l.starts_with("drive: link:")).unwrap();
    assert!(link.ends_with(", bring-ups 2"), "{link}");
    let r = exobench::replay::ReplayDevice::open(&rec).unwrap();
    assert!(r.ticks().len() >= 990, "{} ticks", r.ticks().len());
}

#[test]
fn on_distributed_clocks_the_cycle_follows_sync0() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(bus) = Bus::start(4) else { return };
    let dir = super::common::tmp();
    let walk = walk_recording(dir.path());
    let tb = ecat_testbed(dir.path(), &drives("", "0x03b11002"), &walk, 40.0);
    // Bringing up distributed clocks sends hundreds of frames more, and
    // with the whole suite running a round trip has passed the testbed's
    // 20 ms here, which ends ethercrab's TX/RX loop (issue 293): a wider
    // margin, as the EtherCAT guide advises.
    let text = std::fs::read_to_string(&tb)
        .unwrap()
        .replacen(
            "    drives:\n",
            "    distributed_clocks: { sync0_shift_us: 500 }\n    drives:\n",
            1,
        )
        .replacen("frame_timeout_ms: 20\n", "frame_timeout_ms: 100\n", 1);
    assert!(text.contains("frame_timeout_ms: 100\n"));
    std::fs::write(&tb, text).unwrap();
    let rec = dir.path().join("dc.mcap");
    let out = bus.exobench_owned(&drive_args(&tb, &rec, "3", true));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    // Every cycle's place after SYNC0 is measured, so it went through the
    // distributed clocks' exchange (FRMW of the reference's system time).
    let link = err.lines().find(|l| l.starts_with("drive: link:")).unwrap();
    let field = |name: &str| -> f64 {
        let at = link
            .find(name)
            .unwrap_or_else(|| panic!("no `{name}` in {link}"));
        link[at + name.len()..]
            .trim_start()
            .split(|c: char| !c.is_ascii_digit())
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    // Locked to SYNC0, each frame goes out 500 µs after the pulse, or
    // later when its tick is late; one more than 500 µs late wraps into the
    // next cycle's start, which a loaded machine makes common. Free-running,
    // the offsets would spread evenly over the whole 1 ms: p10 near 100 µs
    // and p50 near 500 µs.
    let p10 = field("frame after SYNC0 p10 ns");
    let p50 = field("frame after SYNC0 p50 ns");
    assert!(p10 >= 150e3 && (520e3..1e6).contains(&p50), "{link}");
    // SYNC0 went to the drives, as the ESC's activation register says, and
    // each drive was told the cycle and the sync mode.
    assert!(
        err.contains(
            "drive: SYNC0 (0x0981 = 0x03) on #0 0x1000 EVS-NET-01, #1 0x1001 EVS-NET-01, \
             #2 0x1002 EVS-NET-01, #3 0x1003 EVS-NET-01\n"
        ),
        "{err}"
    );
    assert!(
        err.contains(
            "drive: l_hip drive cycle: 0x60C2 1×10^-3 s, 0x1C32:01 2 (DC SYNC0), 0x1C33:01 2 (DC SYNC0)\n"
        ),
        "{err}"
    );
    let r = exobench::replay::ReplayDevice::open(&rec).unwrap();
    assert!(r.ticks().len() >= 2990, "{} ticks", r.ticks().len());
    let fresh = r.ticks().iter().filter(|t| t.fresh).count();
    assert!(
        fresh as f64 > 0.99 * r.ticks().len() as f64,
        "{fresh} fresh"
    );
}

#[test]
fn a_drive_in_fault_is_reset_before_the_session_and_one_that_stays_so_stops_it() {
    use exobench::device::Device;
    // A fault left from before: reset on the rising edge, then switched on.
    let (mut dev, drives) = fake_bus();
    {
        let mut d = drives.lock().unwrap();
        d.status[1] = 0x0008;
        d.code[1] = 0x7500;
    }
    dev.start().unwrap();
    assert!(drives.lock().unwrap().status.iter().all(|s| *s == 0x0033));
    // A fault that stays: the session does not start, and says which drive.
    let (mut dev, drives) = fake_bus();
    {
        let mut d = drives.lock().unwrap();
        d.status[1] = 0x0008;
        d.code[1] = 0x7500;
        d.stuck = Some(1);
    }
    let e = dev.start().unwrap_err().to_string();
    assert!(
        e.contains("#1 fake: the l_knee drive is fault (statusword 0x0008, error code 0x7500: communication), not switched on"),
        "{e}"
    );
    // The others were never enabled.
    assert!(drives
        .lock()
        .unwrap()
        .sent
        .iter()
        .all(|(cw, t)| *cw != 0x000F && *t == 0));
}

#[test]
fn each_transport_runs_at_the_rates_it_can() {
    let dir = super::common::tmp();
    let walk = dir.path().join("absent.mcap");
    let tb = ecat_testbed(dir.path(), &drives("", "0x03b11002"), &walk, 40.0);
    // 2 kHz, and the replay left out so the section stands alone.
    let text = std::fs::read_to_string(&tb)
        .unwrap()
        .replace("control_hz: 1000", "control_hz: 2000")
        .replace(&format!("    replay: {}\n", walk.display()), "");
    let sensors: String = exobench::transport::ethercat::section::slots()
        .iter()
        .filter(|(n, _)| !n.ends_with("hip") && !n.ends_with("knee"))
        .map(|(n, _)| {
            format!(
                "      - {{ channel: {n}, subdevice: {{ position: 0 }}, object: '0x2051:00', type: i32 }}\n"
            )
        })
        .collect();
    let text = text.replacen(
        "    drives:\n",
        &format!("    sensors:\n{sensors}    drives:\n"),
        1,
    );
    std::fs::write(&tb, text).unwrap();
    let run = |device: &str| {
        let o = Command::new(env!("CARGO_BIN_EXE_exobench"))
            .args([
                "drive",
                "--device",
                device,
                "--no-panel",
                "--arm",
                "--duration",
                "1",
            ])
            .arg("--testbed")
            .arg(&tb)
            .arg("--record")
            .arg(dir.path().join("r.mcap"))
            .output()
            .unwrap();
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = run("udp:127.0.0.1:9");
    assert!(
        e.contains("field `rates.control_hz`: 2000 Hz: the udp transport runs at most 1000 Hz"),
        "{e}"
    );
    // EtherCAT takes it: what stops it is the interface, not the rate.
    let e = run("ethercat:exb_no_such_if");
    assert!(e.contains("EtherCAT bus exb_no_such_if"), "{e}");
    assert!(!e.contains("control_hz"), "{e}");
}
