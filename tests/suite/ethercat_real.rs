//! EtherCAT drives that behave like real ones, against KickCAT's emulator
//! with its drive behaviours on: a bus slow to reach OP.

use super::kickcat::{drive_args, drives, ecat_testbed, walk_recording, Bus, SESSIONS};

/// The emulated Ingenia drive's product code.
const PRODUCT: &str = "0x03b11002";

/// What one `drive` session said, and its recording (in a folder of its
/// own, removed with it), with the bus it ran on and the guard that kept
/// it the only session (dropped last).
struct Run {
    out: std::process::Output,
    err: String,
    rec: std::path::PathBuf,
    _dir: super::common::TempDir,
    _bus: Bus,
    _one: std::sync::MutexGuard<'static, ()>,
}

/// One armed `drive` session of `seconds` on an emulated bus of `drives`
/// (see [`Bus::start_with`]), one session at a time: the Wearable Walker's
/// testbed at 1 kHz with the drives `drive_yaml` declares, its text passed
/// through `edit`; `None` where the bus cannot run here (said so).
fn session_on(
    drives: &[Option<&str>],
    op_delay_ms: u32,
    seconds: &str,
    drive_yaml: &str,
    edit: impl Fn(String) -> String,
) -> Option<Run> {
    let one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let bus = Bus::start_with(drives, op_delay_ms)?;
    let dir = super::common::tmp();
    let walk = walk_recording(dir.path());
    let tb = ecat_testbed(dir.path(), drive_yaml, &walk, 40.0);
    std::fs::write(&tb, edit(std::fs::read_to_string(&tb).unwrap())).unwrap();
    let rec = dir.path().join("session.mcap");
    let out = bus.exobench_owned(&drive_args(&tb, &rec, seconds, true));
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    Some(Run {
        out,
        err,
        rec,
        _dir: dir,
        _bus: bus,
        _one: one,
    })
}

/// [`session_on`] with the plain testbed: no OP delay, the drives as
/// [`drives`] declares them.
fn armed(drives_with: &[Option<&str>], seconds: &str) -> Option<Run> {
    session_on(drives_with, 0, seconds, &drives("", PRODUCT), |t| t)
}

/// The first line of `drive`'s report, after what it said as the session
/// started (each drive's cycle and limits, SYNC0, the bench).
fn first_reported(err: &str) -> &str {
    err.lines()
        .find(|l| {
            l.starts_with("drive: ")
                && !l.contains(" drive limits: ")
                && !l.contains(" drive cycle: ")
                && !l.starts_with("drive: SYNC0 ")
                && !l.starts_with("drive: on a bench: ")
        })
        .unwrap_or("")
}

/// `drive` exited 1 with the stop's `cause` first in its report.
fn stopped_first(r: &Run, cause: &str) {
    assert_eq!(r.out.status.code(), Some(1), "{}", r.err);
    let first = first_reported(&r.err);
    assert!(
        first.starts_with("drive: stopped at tick ") && first.contains(cause),
        "{}",
        r.err
    );
}

/// The link report's count of exchanges before OP, from `drive`'s output.
fn before_op(err: &str) -> u64 {
    let at = err
        .find("exchanges before OP ")
        .unwrap_or_else(|| panic!("no count of exchanges before OP: {err}"));
    err[at + "exchanges before OP ".len()..]
        .split(|c: char| !c.is_ascii_digit())
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{err}"))
}

/// A bus whose drives take 300 ms, then 800 ms, from SAFE-OP to OP: the
/// session waits for OP with process data flowing, judging no working
/// counter before it, then runs its 1 s armed, every tick recorded.
#[test]
fn a_bus_slow_to_reach_op_starts_and_runs() {
    for delay_ms in [300u32, 800] {
        let started = std::time::Instant::now();
        let Some(r) = session_on(&[None; 4], delay_ms, "1", &drives("", PRODUCT), |t| t) else {
            return;
        };
        let (out, err, rec) = (&r.out, &r.err, &r.rec);
        let took = started.elapsed().as_secs_f64();
        assert!(out.status.success(), "{delay_ms} ms: {err}");
        assert!(err.contains("the session's duration was reached"), "{err}");
        // The wait took at least the delay: one exchange a millisecond or so.
        let n = before_op(err);
        assert!(
            n >= u64::from(delay_ms) / 10,
            "{delay_ms} ms: {n} exchanges before OP"
        );
        assert!(took >= 1.0 + f64::from(delay_ms) / 1000.0, "{took} s");
        let ticks = exobench::replay::ReplayDevice::open(rec)
            .unwrap()
            .ticks()
            .len();
        assert!(ticks >= 990, "{delay_ms} ms: {ticks} ticks");
    }
}

/// An OP that never comes within `op_timeout_ms` (500 ms, the drives
/// taking 3 s): `drive` exits 1 naming each SubDevice still short of OP
/// with its AL state and AL status code; nothing was armed.
#[test]
fn an_op_that_never_comes_names_each_subdevice_short_of_it() {
    let op_in_half_a_second =
        |t: String| t.replace("op_timeout_ms: 10000\n", "op_timeout_ms: 500\n");
    let drive_yaml = drives("", PRODUCT);
    let Some(r) = session_on(&[None; 4], 3000, "1", &drive_yaml, op_in_half_a_second) else {
        return;
    };
    let (out, err) = (&r.out, &r.err);
    eprintln!("{err}");
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("not in OP") && err.contains("op_timeout_ms"),
        "{err}"
    );
    for k in 0..4 {
        assert!(
            err.contains(&format!("#{k} ")),
            "SubDevice {k} not named: {err}"
        );
    }
    assert!(
        err.contains("SAFE-OP") || err.contains("Safe"),
        "no AL state: {err}"
    );
    assert!(err.contains("AL status 0x"), "no AL status code: {err}");
}

/// Safe torque off on the l_hip drive 1 s into an armed session, released
/// 0.5 s later: the drive's departure from operation enabled, which
/// exobench did not ask for, latches the host's stop at its cycle, named
/// in an event with the joint, the statusword and the state; no drive is
/// enabled again and no torque goes out until the session's end, though
/// the drive would follow the controlword again after the release.
#[test]
fn safe_torque_off_latches_the_stop_and_no_drive_is_enabled_again() {
    let sto = r#""drive_sto_after_s": 1.0, "drive_sto_hold_s": 0.5"#;
    let Some(r) = armed(&[Some(sto), None, None, None], "3") else {
        return;
    };
    let (out, err, rec) = (&r.out, &r.err, &r.rec);
    // A stop on the device's word: exit 1, its cause first.
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        first_reported(err).starts_with("drive: stopped at tick "),
        "{err}"
    );
    assert!(
        err.contains("the l_hip drive left operation enabled unasked: statusword 0x")
            && err.contains("switch on disabled"),
        "{err}"
    );
    assert!(err.contains("1 stops"), "{err}");
    let r = exobench::replay::ReplayDevice::open(rec).unwrap();
    let faults = r.device_faults();
    assert_eq!(faults.len(), 1, "{faults:?}");
    let (at, code) = faults[0];
    assert_eq!(code & 0xFF, 0x11, "the l_hip drive: {code:#x}");
    assert_eq!((code >> 8) & 0x4F, 0x40, "switch on disabled: {code:#x}");
    let ticks = r.ticks();
    let at = at as usize;
    // Armed and torque before; from the departure on, zero torque to every
    // joint, motors off, and no drive applying any, to the end.
    assert!(ticks[..at]
        .iter()
        .any(|t| t.mode == Some(exobench::device::Mode::Torque)));
    let after = &ticks[at..];
    assert!(after.len() > 1500, "{} ticks after the stop", after.len());
    for t in after {
        assert_eq!(t.command, [0.0; 4], "tick at {}", t.host_time);
        assert_ne!(t.mode, Some(exobench::device::Mode::Torque));
        assert_eq!(
            t.frame.status & exobench::device::STATUS_ARMED,
            0,
            "{}",
            t.host_time
        );
    }
    // The release came 0.5 s after the departure; the drives stayed off.
    let late = &after[after.len() / 2..];
    assert!(
        late.iter().all(|t| t.frame.torque == [0.0; 4]),
        "torque applied after the release"
    );
}

/// A drive fault (0x2310, continuous over-current, on the r_knee drive 1 s
/// into an armed session) ends like any stop: zero torque from its cycle,
/// the session runs to its end with its summary, recording and PI files,
/// and `drive` exits 1 with the cause first, its code named; shutting the
/// faulted drive down at the end is no second error.
#[test]
fn a_drive_fault_ends_the_session_like_any_stop_with_its_cause_first() {
    let fault = r#""drive_fault_after_s": 1.0"#;
    let Some(r) = armed(&[None, None, None, Some(fault)], "2.5") else {
        return;
    };
    let (err, rec) = (&r.err, &r.rec);
    stopped_first(
        &r,
        "the r_knee drive's fault, error code 0x2310 (continuous over-current)",
    );
    assert!(!err.contains("error:"), "a second error: {err}");
    assert!(err.contains("the session's duration was reached"), "{err}");
    let scores = err
        .split("PI files in ")
        .nth(1)
        .and_then(|s| s.lines().next())
        .unwrap_or_else(|| panic!("no PI files: {err}"));
    let n = std::fs::read_dir(scores.trim()).unwrap().count();
    assert!(n > 5, "{n} PI files in {scores}");
    let r = exobench::replay::ReplayDevice::open(rec).unwrap();
    let (at, code) = r.device_faults()[0];
    assert_eq!(code, 1 + 3 + (0x2310 << 8), "{code:#x}");
    let ticks = r.ticks();
    assert!(ticks.len() >= 2400, "{} ticks", ticks.len());
    assert!(ticks[at as usize..].iter().all(|t| t.command == [0.0; 4]));
}

/// Error codes by name: IEC 61800-7-201's own, else their CiA 301 group,
/// and the device-specific range as such.
#[test]
fn drive_error_codes_are_named_by_the_standard_or_their_group() {
    use exobench::device::drive_error_name;
    assert_eq!(drive_error_name(0x2310), "continuous over-current");
    assert_eq!(drive_error_name(0x3220), "DC link under-voltage");
    assert_eq!(
        drive_error_name(0x2399),
        "current, device output side: code not specific"
    );
    assert_eq!(drive_error_name(0x4399), "temperature: code not specific");
    assert_eq!(drive_error_name(0x8199), "communication: code not specific");
    assert!(drive_error_name(0xFF42).starts_with("device specific"));
}

/// A drive without cyclic synchronous torque (its modes 8 and 9 only): its
/// 0x6061 never says 10, so it is never enabled; 1 s after the arm the
/// stop names it, its 0x6061 and its state, `drive` exits 1, and no joint
/// was given any torque, the other drives' neither.
#[test]
fn a_drive_without_cst_is_a_stop_naming_it_and_no_joint_gets_torque() {
    let no_cst = r#""drive_modes": [8, 9]"#;
    let Some(r) = armed(&[None, Some(no_cst), None, None], "2") else {
        return;
    };
    let rec = &r.rec;
    stopped_first(
        &r,
        "the l_knee drive is not enabled in cyclic synchronous torque: 0x6061 (modes of operation display) = ",
    );
    let r = exobench::replay::ReplayDevice::open(rec).unwrap();
    let (at, code) = r.device_faults()[0];
    assert_eq!(code & 0xFF, 0x21 + 1, "{code:#x}");
    let ticks = r.ticks();
    // The stop came about 1 s after the arm, and no drive ever applied torque.
    let t = ticks[at as usize].host_time - ticks[0].host_time;
    assert!((0.9..1.5).contains(&t), "stopped {t} s in");
    assert!(
        ticks.iter().all(|t| t.frame.torque == [0.0; 4]),
        "a drive applied torque"
    );
    assert!(ticks
        .iter()
        .all(|t| t.frame.status & exobench::device::STATUS_ARMED == 0));
}

/// The joint velocity's slope against the derivative of the joint angle,
/// over the actuated joints of a recording (central differences 20 ms
/// wide): 1 when the velocity is in the angle's units.
fn velocity_slope(rec: &std::path::Path) -> f64 {
    let ticks = exobench::replay::ReplayDevice::open(rec)
        .unwrap()
        .ticks()
        .to_vec();
    let (mut num, mut den) = (0.0, 0.0);
    for w in ticks.windows(21) {
        let (a, m, b) = (&w[0].frame, &w[10].frame, &w[20].frame);
        let dt = b.time - a.time;
        if dt <= 0.0 {
            continue;
        }
        for j in exobench::transport::ethercat::section::ACTUATED_INDEX {
            let d = (b.q[j] - a.q[j]) / dt;
            num += m.qd[j] * d;
            den += d * d;
        }
    }
    assert!(den > 0.1, "the joints hardly moved: {den}");
    num / den
}

/// Drives that report 0x606C in rpm of their 2^17-count encoder
/// (`drive_velocity_divisor` 2184.533, as many drives do by default; a
/// hundredth of the emulator's friction, so the joints move tens of rpm):
/// with `velocity_unit: rpm` the recorded joint velocity equals the
/// derivative of the recorded joint angle within 5 %; taken for counts per
/// second, as before, it is 2184 times too small.
#[test]
fn a_drive_velocity_in_rpm_is_scaled_as_the_testbed_declares() {
    // Less friction than the emulator's default, so the joints move fast
    // enough for whole rpm to tell their velocity.
    let rpm = r#""drive_velocity_divisor": 2184.533, "motor_friction": 1e-5"#;
    let mut slopes = Vec::new();
    for unit in ["rpm", "counts_per_s"] {
        let d = drives("", PRODUCT).replace(
            "        limits: {",
            &format!("        velocity_unit: {unit}\n        limits: {{"),
        );
        let Some(r) = session_on(&[Some(rpm); 4], 0, "3", &d, |t| t) else {
            return;
        };
        let (out, err, rec) = (&r.out, &r.err, &r.rec);
        assert!(out.status.success(), "{unit}: {err}");
        slopes.push(velocity_slope(rec));
    }
    eprintln!("velocity against the angle's derivative, rpm and counts/s declared: {slopes:?}");
    assert!(
        (slopes[0] - 1.0).abs() <= 0.05,
        "rpm declared: slope {}",
        slopes[0]
    );
    assert!(
        slopes[1] < 0.01,
        "counts per second declared: slope {}",
        slopes[1]
    );
}

/// Every limit the drive's dictionary has is on unless opted out, and the
/// session prints what each drive took; channels from a replay arm only on
/// a bench: with `--bench` the recording says so, and `--arm` without it
/// is refused before anything is recorded, naming the channels.
#[test]
fn limits_are_on_unless_opted_out_and_replayed_channels_arm_only_on_a_bench() {
    let opted = drives("opt_out: [sm_watchdog, quick_stop_option]", PRODUCT);
    let Some(r) = session_on(&[None; 4], 0, "1", &opted, |t| t) else {
        return;
    };
    assert!(r.out.status.success(), "{}", r.err);
    let line = "drive: l_hip drive limits: 0x6073 546‰, 0x607D -800631..3335964 counts, \
                0x6007 3; not in its dictionary: 0x6072 or 0x60E0/0x60E1 (max torque), 0x6080 \
                (max motor speed); opted out: sm_watchdog, quick_stop_option";
    assert!(r.err.contains(line), "{}", r.err);
    let replayed = "angle.l_ankle, velocity.l_ankle, angle.r_ankle, velocity.r_ankle, \
                    fsr.* (8), wrench.* (24)";
    assert!(
        r.err.contains(&format!(
            "drive: on a bench: channels from a replay ({replayed})"
        )),
        "{}",
        r.err
    );
    let md = exobench::replay::ReplayDevice::open(&r.rec)
        .unwrap()
        .metadata()
        .clone();
    assert_eq!(md["bench"], format!("replayed: {replayed}"));
    // Each drive's cycle and limits.
    assert_eq!(
        md["device_notes"].lines().count(),
        8,
        "{}",
        md["device_notes"]
    );
    assert!(md["device_notes"].contains(&line["drive: ".len()..]));

    // Armed without `--bench`: refused (a usage error), nothing recorded.
    let tb = r._dir.path().join("walker_ecat.yaml");
    let rec = r._dir.path().join("off_bench.mcap");
    let args: Vec<String> = drive_args(&tb, &rec, "1", true)
        .into_iter()
        .filter(|a| a != "--bench")
        .collect();
    let out = r._bus.exobench_owned(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("arming with channels from a replay ({replayed})"))
            && err.contains("give --bench"),
        "{err}"
    );
    assert!(!rec.exists(), "a recording was started");
}

/// SYNC0 goes only where the section says: to the SubDevices it names, or
/// to those whose ESI asks for it; the ESC's activation register 0x0981,
/// read back, and the drive told its sync mode, agree. Each case is a
/// disarmed 0.3 s session (nothing moves).
#[test]
fn sync0_goes_only_to_the_subdevices_named_or_whose_esi_asks_for_it() {
    let esi = super::kickcat::kickcat_src().join("simulation/slave_configs/ecat402-drive.xml");
    let labels = [
        "#0 0x1000 EVS-NET-01",
        "#1 0x1001 EVS-NET-01",
        "#2 0x1002 EVS-NET-01",
        "#3 0x1003 EVS-NET-01",
    ];
    let cases = [
        ("{ sync0: [{ position: 1 }] }".to_owned(), vec![1]),
        (
            format!("{{ sync0: [], esi: [{}] }}", esi.display()),
            vec![0, 1, 2, 3],
        ),
    ];
    for (dc, want) in cases {
        let with_dc = |t: String| {
            t.replacen(
                "    drives:\n",
                &format!("    distributed_clocks: {dc}\n    drives:\n"),
                1,
            )
            .replacen("frame_timeout_ms: 20\n", "frame_timeout_ms: 100\n", 1)
        };
        let one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
        let Some(bus) = Bus::start_with(&[None; 4], 0) else {
            return;
        };
        let dir = super::common::tmp();
        let walk = walk_recording(dir.path());
        let tb = ecat_testbed(dir.path(), &drives("", PRODUCT), &walk, 40.0);
        std::fs::write(&tb, with_dc(std::fs::read_to_string(&tb).unwrap())).unwrap();
        let rec = dir.path().join("dc.mcap");
        let out = bus.exobench_owned(&drive_args(&tb, &rec, "0.3", false));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{dc}: {err}");
        let on: Vec<&str> = want.iter().map(|&p| labels[p]).collect();
        let off: Vec<&str> = (0..4)
            .filter(|p| !want.contains(p))
            .map(|p| labels[p])
            .collect();
        let mut line = format!("drive: SYNC0 (0x0981 = 0x03) on {}", on.join(", "));
        if !off.is_empty() {
            line += &format!("; not on {}", off.join(", "));
        }
        assert!(
            err.contains(&format!("{line}\n")),
            "{dc}: wanted {line} in {err}"
        );
        for (k, joint) in ["l_hip", "l_knee", "r_hip", "r_knee"].iter().enumerate() {
            let told = format!(
                "drive: {joint} drive cycle: 0x60C2 1×10^-3 s{}\n",
                if want.contains(&k) {
                    ", 0x1C32:01 2 (DC SYNC0), 0x1C33:01 2 (DC SYNC0)"
                } else {
                    ""
                }
            );
            assert!(err.contains(&told), "{dc}: wanted {told} in {err}");
        }
        drop((bus, one));
    }
}

/// An ESI that is not one is an error naming the file and the line.
#[test]
fn an_esi_that_is_not_xml_names_its_file_and_line() {
    let dir = super::common::tmp();
    let p = dir.path().join("drive.xml");
    std::fs::write(
        &p,
        "<EtherCATInfo>\n  <Vendor><Id>#x029c</Id></Vendor>\n  <Device>\n</EtherCATInfo>\n",
    )
    .unwrap();
    let e = exobench::transport::ethercat::esi::asking_for_sync0(&p)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("drive.xml:4:") && e.contains("not an ESI (XML)"),
        "{e}"
    );
    std::fs::write(&p, "<EtherCATInfo><Vendor><Id>#x029c</Id></Vendor><Descriptions><Devices>\n<Device><Type ProductCode=\"#xZZ\">x</Type></Device></Devices></Descriptions></EtherCATInfo>").unwrap();
    let e = exobench::transport::ethercat::esi::asking_for_sync0(&p)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("drive.xml:2") && e.contains("ProductCode"),
        "{e}"
    );
    // The emulated drive's ESI has a DC op mode that activates SYNC0.
    let esi = super::kickcat::kickcat_src().join("simulation/slave_configs/ecat402-drive.xml");
    if !esi.is_file() {
        return super::skip::skip(
            "KickCAT's source beside the checkout (../shared/third_party/kickcat)",
            "the shared folder CI has",
        );
    }
    let found = exobench::transport::ethercat::esi::asking_for_sync0(&esi).unwrap();
    assert!(
        found
            .iter()
            .any(|d| d.describes(0x029c, 0x03b1_1002, 0x0005_0005)),
        "{found:?}"
    );
}

/// A drive slow to enable (its brake releasing for 200 ms after the enable
/// command): until every drive is enabled in CST no torque goes to any,
/// and then the commands ramp from zero at the testbed's rate, not jump to
/// what the controller asked meanwhile. The rate is lowered to 10 N.m/s
/// (0.01 N.m a cycle), so that the ramp shows under Blend's first second.
#[test]
fn torque_after_a_slow_enable_ramps_from_zero() {
    let brake = r#""drive_enable_delay_ms": 200"#;
    let slow_rate = |t: String| {
        t.replace(
            "torque_rate_limit_nm_per_s: 6000.0",
            "torque_rate_limit_nm_per_s: 10.0",
        )
    };
    let drive_yaml = drives("", PRODUCT);
    let Some(r) = session_on(
        &[None, None, None, Some(brake)],
        0,
        "1.5",
        &drive_yaml,
        slow_rate,
    ) else {
        return;
    };
    assert!(r.out.status.success(), "{}", r.err);
    // The summary counts those ticks as not armed, and names the drive.
    let said = "of those ticks armed with a drive not yet enabled (the last: the r_knee \
                drive is not yet enabled in its torque mode (switched on, mode 10))";
    let line = r
        .err
        .lines()
        .find(|l| l.contains(said))
        .unwrap_or_else(|| panic!("{}", r.err));
    let n: u64 = line["drive: safety: ".len()..]
        .split(' ')
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!((190..400).contains(&n), "{line}");
    let replay = exobench::replay::ReplayDevice::open(&r.rec).unwrap();
    let ticks = replay.ticks();
    let armed = exobench::device::STATUS_ARMED;
    let first = ticks
        .iter()
        .position(|t| t.frame.status & armed != 0)
        .expect("every drive enabled");
    let waited = ticks[first].host_time - ticks[0].host_time;
    assert!(waited >= 0.19, "enabled {waited} s after the start");
    for t in &ticks[..first] {
        assert_eq!(t.command, [0.0; 4], "torque before every drive was enabled");
    }
    let mut largest = 0.0f64;
    for w in ticks.windows(2) {
        for k in 0..4 {
            largest = largest.max((w[1].command[k] - w[0].command[k]).abs());
        }
    }
    assert!(largest <= 0.01 + 1e-6, "a step of {largest} N.m");
    let peak = ticks
        .iter()
        .flat_map(|t| t.command)
        .fold(0.0f64, |a, c| a.max(c.abs()));
    assert!(peak > 0.05, "the torque rose to {peak} N.m only");
}

/// An emergency message (EMCY), as ethercrab hands it over in answer to a
/// mailbox request, is named from the same table as 0x603F.
#[test]
fn an_emergency_message_is_named_by_its_code() {
    use ethercrab::error::{Error, MailboxError};
    let e = Error::Mailbox(MailboxError::Emergency {
        error_code: 0x3220,
        error_register: 0x05,
    });
    let said = exobench::transport::ethercat::bus::explain(&e);
    assert_eq!(
        said,
        format!(
            "the SubDevice sent an emergency message (EMCY): error code 0x3220 ({}), error register 0x05",
            exobench::device::drive_error_name(0x3220)
        )
    );
    assert!(
        said.contains("undervoltage") || said.contains("voltage"),
        "{said}"
    );
}
