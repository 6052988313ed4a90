//! `exobench device-sim` and `exobench keygen`: the simulated Wearable
//! Walker served over UDP, and the session key both sides share.

use std::path::PathBuf;

use anyhow::Context;

use super::{controller_kind, ControllerArg, Outcome};

/// Serve the simulated Wearable Walker over UDP in real time, in the
/// device's wire format: the stand-in for the real exoskeleton. Prints
/// the address it listens on, then, at the end, what it saw.
#[derive(clap::Args)]
pub struct DeviceSimArgs {
    /// Address to listen on (default: the device testbed's
    /// `device.udp.address`; port 0 picks a free one).
    #[arg(long)]
    pub listen: Option<String>,
    /// The simulated testbed.
    #[arg(long, default_value = exobench::defaults::SIM_TESTBED)]
    pub testbed: PathBuf,
    /// Which virtual subject walks.
    #[arg(long, default_value_t = 1)]
    pub subject: u32,
    /// Treadmill speed, km/h.
    #[arg(long, default_value_t = 2.0)]
    pub speed_kmh: f64,
    /// Stop after this many seconds (default: an hour of walking).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Run this controller on the device itself, with the network the
    /// host pushes (commands in onboard mode; `drive --onboard`).
    #[arg(long, value_enum)]
    pub onboard: Option<ControllerArg>,
    /// The session key file (default: the device testbed's
    /// `device.udp.key_file`; `exobench keygen` makes one).
    #[arg(long)]
    pub key: Option<PathBuf>,
}

/// `exobench device-sim`.
pub fn device_sim(args: DeviceSimArgs) -> anyhow::Result<Outcome> {
    let DeviceSimArgs {
        listen,
        testbed,
        subject,
        speed_kmh,
        duration,
        onboard,
        key,
    } = args;
    use exobench::config::testbed::SimTestbed;
    use exobench::sim::device::SimDevice;
    use exobench::transport::guard::{Guard, Limits};
    use exobench::transport::udp::DeviceServer;
    let (sim, device_testbed) = SimTestbed::load(&testbed)?;
    let section = exobench::transport::udp::UdpSection::of(&device_testbed)?;
    let listen = listen.unwrap_or_else(|| section.address.clone());
    let addr: std::net::SocketAddr = listen
        .parse()
        .with_context(|| format!("--listen {listen}: not an address"))?;
    let dt = 1.0 / f64::from(device_testbed.rates.control_hz);
    let mut dev = SimDevice::walking(
        &sim,
        &device_testbed,
        subject,
        speed_kmh,
        duration.unwrap_or(3600.0),
        dt,
    )?;
    let key = section.key(key.as_deref(), &device_testbed)?;
    let server = DeviceServer::bind(addr, key)?;
    let mut guard = Guard::new(Limits::of(&device_testbed));
    println!("{}", server.local_addr());
    use std::io::Write;
    std::io::stdout().flush()?;
    let stop = std::sync::atomic::AtomicBool::new(false);
    let watchdog = f64::from(device_testbed.safety.watchdog_ms) / 1000.0;
    let mut own = onboard.map(|k| {
        exobench::sim::onboard::Onboard::for_testbed(controller_kind(k), &device_testbed, dt)
    });
    let c = server.run_with(
        &mut dev,
        &mut guard,
        dt,
        duration,
        watchdog,
        &stop,
        own.as_mut()
            .map(|o| o as &mut dyn exobench::device::DeviceController),
    )?;
    let r = guard.report();
    eprintln!(
        "device-sim: {} frames sent, {} commands, {} controls, {} dropped ({} from \
         other hosts), {} ticks without commands; {} weight updates taken, {} refused; \
         safety: {} unauthentic, {} replayed, {} commands clamped, {} refused, {} \
         watchdog trips",
        c.frames,
        c.commands,
        c.controls,
        c.dropped,
        c.foreign,
        c.watchdog_ticks,
        c.weight_updates,
        c.weights_refused,
        r.auth_failed,
        r.replayed,
        r.clamped,
        r.refused,
        r.watchdog
    );
    Ok(Outcome::Ok)
}

/// Make a session key file for the device link: 32 random bytes as hex,
/// readable by its owner only. Give the same file to the host and the
/// device (the testbed's `device.udp.key_file`, or `--key`).
#[derive(clap::Args)]
pub struct KeygenArgs {
    /// The key file to create (it must not exist).
    #[arg(long)]
    pub out: PathBuf,
}

/// `exobench keygen`.
pub fn keygen(args: KeygenArgs) -> anyhow::Result<Outcome> {
    let KeygenArgs { out } = args;
    exobench::transport::wire::Key::create(&out)?;
    println!("{}", out.display());
    Ok(Outcome::Ok)
}
