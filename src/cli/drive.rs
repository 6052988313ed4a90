//! `exobench drive`: a live session, the controller in the loop against a
//! device over UDP, the simulator or a replay.

use std::path::PathBuf;

use anyhow::Context;

use super::{controller_kind, ControllerArg, Outcome};

/// Drive a device with a controller in the loop and record the session
/// (MCAP): the real device or `device-sim` over UDP, the simulated
/// device in process, or the replay of a recorded session.
#[derive(clap::Args)]
pub struct DriveArgs {
    /// A real device: `SCHEME` or `SCHEME:ADDRESS`, e.g. `udp:10.0.0.2:50010`
    /// (default: the testbed's only `device:` section, at its address).
    #[arg(long, conflicts_with_all = ["sim", "replay"])]
    pub device: Option<String>,
    /// Arm at the first good frame: torque from the start. Without it the
    /// session starts disarmed (zero torque, motors off) until the
    /// panel's `a` key; `s` or space is the stop, as Ctrl-C.
    #[arg(long)]
    pub arm: bool,
    /// On a bench, with nobody wearing the device: allows arming when a
    /// replay fills some of the device's channels (the EtherCAT section's
    /// `replay`). Recorded in the session's metadata, and shown on the
    /// panel and in the live view.
    #[arg(long)]
    pub bench: bool,
    /// With `--device ros2`: the network interface DDS keeps to
    /// (default: the testbed's `device.ros2.interface`, else as
    /// ROS_AUTOMATIC_DISCOVERY_RANGE says).
    #[arg(long)]
    pub ros2_interface: Option<String>,
    /// With `--device ros2`: the node the ROS tools see (`exobench`,
    /// `/lab/exobench`; default: the testbed's `device.ros2.node`, else
    /// exobench). Its guardian is the same name with `_guardian`.
    #[arg(long)]
    pub node_name: Option<String>,
    /// The simulated device in process, in real time (or `--fast`).
    #[arg(long, conflicts_with = "replay")]
    pub sim: bool,
    /// With `--sim`: as fast as possible on a virtual clock.
    #[arg(long, requires = "sim")]
    pub fast: bool,
    /// With `--sim`: the simulated testbed.
    #[arg(long, default_value = exobench::defaults::SIM_TESTBED)]
    pub sim_testbed: PathBuf,
    /// With `--sim`: which virtual subject walks.
    #[arg(long, default_value_t = 1)]
    pub subject: u32,
    /// With `--sim`: treadmill speed, km/h.
    #[arg(long, default_value_t = 2.0)]
    pub speed_kmh: f64,
    /// Replay a recorded session, or a standardized trial (its prefix or
    /// one of its files): its frames through the estimator and
    /// controller, the commands compared with the recorded ones.
    #[arg(long)]
    pub replay: Option<PathBuf>,
    /// The device testbed.
    #[arg(long, default_value = exobench::defaults::DEVICE_TESTBED)]
    pub testbed: PathBuf,
    /// The controller (default: a replay's recorded one, else blend).
    #[arg(long, value_enum)]
    pub controller: Option<ControllerArg>,
    /// A model file for φ̂ (default: a replay's recorded model, else the insoles' phase).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// The session recording.
    #[arg(long)]
    pub record: PathBuf,
    /// Seconds to drive (default: a whole replay, else 10).
    #[arg(long)]
    pub duration: Option<f64>,
    /// The scores' files, the panel and the live view.
    #[command(flatten)]
    pub view: super::ViewArgs,
    /// φ̂ from the online trainer, retrained every 20 s beside the tick
    /// (starting from --model when it is an MLP).
    #[arg(long)]
    pub online: bool,
    /// The device runs the estimator and controller itself; the host
    /// pushes the network's weights (`device-sim --onboard`).
    #[arg(long)]
    pub onboard: bool,
    /// The session key file for a device over UDP (default: the
    /// testbed's `device.udp.key_file`; `exobench keygen` makes one).
    #[arg(long)]
    pub key: Option<PathBuf>,
    /// Run the tick (and the transport's I/O thread) at this SCHED_FIFO
    /// priority, 1 to 99 (root or CAP_SYS_NICE).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    pub rt_priority: Option<i32>,
    /// Lock the process's memory (mlockall), so no page fault lands in a tick.
    #[arg(long)]
    pub lock_memory: bool,
    /// Pin the tick (and the transport's I/O thread) to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Refuse to start when the OS refuses any of --rt-priority,
    /// --lock-memory and --cpu (else each refusal is reported).
    #[arg(long)]
    pub require_rt: bool,
}

/// `exobench drive`.
pub fn drive(args: DriveArgs) -> anyhow::Result<Outcome> {
    let DriveArgs {
        device,
        arm,
        bench,
        ros2_interface,
        node_name,
        sim,
        fast,
        sim_testbed,
        subject,
        speed_kmh,
        replay,
        testbed,
        controller,
        model,
        record,
        duration,
        view,
        online,
        onboard,
        key,
        rt_priority,
        lock_memory,
        cpu,
        require_rt,
    } = args;
    use exobench::session::{DriveOptions, Source};
    let source = if sim {
        Source::Sim {
            testbed: sim_testbed,
            subject,
            speed_kmh,
            fast,
        }
    } else if let Some(p) = replay {
        Source::Replay(p)
    } else {
        Source::Device(device)
    };
    let controller = controller.map(controller_kind);
    let panel = view.panel();
    let computed = matches!(source, Source::Replay(_) | Source::Sim { fast: true, .. });
    if !arm && !panel && !computed {
        eprintln!(
            "drive: disarmed, with no panel to arm from: nothing moves (give --arm to arm at the \
             first good frame)"
        );
    }
    session(&DriveOptions {
        source,
        testbed,
        controller,
        model,
        record,
        duration,
        scores: view.scores.clone(),
        panel,
        foxglove: view.foxglove,
        foxglove_access: view.access()?,
        online,
        onboard,
        secret: key,
        arm,
        bench,
        ros2_interface,
        ros2_node: node_name,
        operator: None,
        real_time: exobench::session::rt::RealTime {
            priority: rt_priority,
            lock_memory,
            cpu,
            required: require_rt,
        },
    })
}

/// `exobench drive`: one session through [`exobench::session::drive`];
/// Ctrl-C (or SIGTERM) ends it with zero torque and a finished recording.
fn session(opts: &exobench::session::DriveOptions) -> anyhow::Result<Outcome> {
    use exobench::driver::SessionEnd;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing the Ctrl-C handler")?;
    }
    let r = exobench::session::drive(opts, &stop).map_err(|e| {
        // The library says why; the flag is the command line's word.
        let bench = matches!(e, exobench::Error::BenchOnly { .. });
        let e = anyhow::Error::new(e);
        if bench {
            e.context("give --bench, on a bench with nobody wearing the device")
        } else {
            e
        }
    })?;
    // A stop on the device's fault is the session's outcome: its cause
    // first, then everything a session reports (its recording and scores
    // are written all the same).
    let fault = r.safety_events.iter().find_map(|e| match e.kind {
        exobench::driver::safety::EventKind::Device(d) => Some((e.tick, e.time, d)),
        _ => None,
    });
    if let Some((tick, time, d)) = fault {
        eprintln!("drive: stopped at tick {tick} ({time:.3} s): {d}");
    }
    let s = &r.stats;
    let why = match r.end {
        SessionEnd::DeviceFinished => "the device finished",
        SessionEnd::Ticks => "the session's duration was reached",
        SessionEnd::Stopped => "stopped (signal)",
    };
    eprintln!(
        "drive: {} ({}{}); {} ticks, {} without a new frame, {} missed deadlines, watchdog tripped \
         {} times ({} ticks at zero torque); {} ticks recorded, {} dropped",
        why,
        r.controller.kind.name(),
        r.model
            .as_ref()
            .map(|m| format!(", φ̂ from {}", m.display()))
            .unwrap_or_default(),
        s.ticks,
        s.no_frame,
        s.missed_deadlines,
        s.watchdog_trips,
        s.fault_ticks,
        r.recording.ticks,
        r.recording.dropped,
    );
    let us = |x: f64| x * 1e6;
    eprintln!(
        "drive: tick work p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs; start lateness p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        us(s.compute.quantile(0.5)),
        us(s.compute.quantile(0.99)),
        us(s.compute.max()),
        us(s.lateness.quantile(0.5)),
        us(s.lateness.quantile(0.99)),
        us(s.lateness.max()),
    );
    eprintln!(
        "drive: period error p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs; {} late ticks (started a period or more after due)",
        us(s.period_error.quantile(0.5)),
        us(s.period_error.quantile(0.99)),
        us(s.period_error.quantile(0.999)),
        us(s.period_error.max()),
        s.missed_deadlines,
    );
    for line in &r.real_time {
        eprintln!("drive: real time: {line}");
    }
    if !r.link.is_empty() {
        let counts: Vec<String> = r.link.iter().map(|(k, v)| format!("{k} {v}")).collect();
        eprintln!("drive: link: {}", counts.join(", "));
    }
    let c = &r.safety;
    eprintln!(
        "drive: safety: armed {} times, {} ticks not armed, {} stops ({} by the watchdog, {} by \
         a device fault), {} commands clamped, {} not finite, {} frames not finite",
        c.armed,
        c.unarmed_ticks,
        c.stops,
        c.watchdog,
        c.device_faults,
        c.clamped,
        c.non_finite,
        c.bad_frames
    );
    if let Some(h) = c.last_holding {
        // Armed, but counted as not: a drive was on its way to enabled.
        eprintln!(
            "drive: safety: {} of those ticks armed with a drive not yet enabled (the last: {h})",
            c.holding_ticks
        );
    }
    for e in &r.safety_events {
        eprintln!("drive: safety event: {e}");
    }
    let h = &r.headline;
    let nan = |x: Option<f64>| x.unwrap_or(f64::NAN);
    eprintln!(
        "scores: accuracy {:.2} % (last 5 s {:.2} %), RMSE {:.3} (last 5 s {:.3}); cuff force RMS {:.1} N; \
         transition peak torque rate {:.0} N.m/s; {} PI files in {}{}",
        nan(h.cumulative_accuracy),
        nan(h.window_accuracy),
        nan(h.cumulative_rmse),
        nan(h.window_rmse),
        nan(h.cuff_force_rms),
        nan(h.transition_peak_rate),
        r.scores.len(),
        r.scores_dir.display(),
        if r.unscored > 0 {
            format!(" ({} ticks not scored: the scorer fell behind)", r.unscored)
        } else {
            String::new()
        }
    );
    println!("{}", r.recording.path.display());
    if let Some(c) = r.replay {
        match c.first {
            None => eprintln!(
                "replay: {} commands compared, all identical to the recording",
                c.compared
            ),
            Some(d) => eprintln!(
                "replay: {} of {} commands differ from the recording (RMS {:.6} N.m, largest {:.6} N.m); first at {d}",
                c.differing, c.compared, c.rms_nm(), c.max_abs_nm
            ),
        }
    }
    Ok(if fault.is_some() {
        Outcome::Failed
    } else {
        Outcome::Ok
    })
}
