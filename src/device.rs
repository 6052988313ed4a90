//! The hardware boundary: one [`Device`] trait, implemented by each
//! transport to a real device ([`crate::transport::registry`] lists them:
//! [`crate::transport::udp::UdpDevice`], in the
//! [`crate::transport::wire`] format), by the simulated device
//! ([`crate::sim::device::SimDevice`]) and by the replay of a recording
//! ([`crate::replay::ReplayDevice`]). Whatever the device, the driver runs
//! it behind one host-side safety layer ([`crate::driver::safety::Safety`]):
//! arming, clamps, the watchdog and the latched stop. Only the transports
//! touch the network: the UDP device and the simulated device served
//! behind the same format (`exobench device-sim`), the EtherCAT bus, and a
//! lab's ROS 2 topics.
//!
//! Time comes from an injected [`Clock`], so the driver runs in real time
//! against hardware and as fast as possible, deterministically, against the
//! simulator.

use crate::error::Result;

/// Number of actuated joints: l_hip, l_knee, r_hip, r_knee.
pub const ACTUATED: usize = 4;

/// Status flag: the device reports a fault.
pub const STATUS_FAULT: u32 = 1;
/// Status flag: a joint is at its range limit.
pub const STATUS_AT_LIMIT: u32 = 2;
/// Status flag: the device is armed (torque allowed).
pub const STATUS_ARMED: u32 = 4;
/// Status flag: the device's own emergency stop is latched.
pub const STATUS_ESTOP: u32 = 8;
/// Status flag: the device's watchdog has tripped since the last arm.
pub const STATUS_WATCHDOG: u32 = 16;
/// Status flag: a link's challenge to a host not yet bound, which carries
/// no sensor data (every value zero); the host answers it to bind.
pub const STATUS_CHALLENGE: u32 = 32;

/// One sensor frame from the device.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorFrame {
    /// Sequence number, increasing by one per frame.
    pub seq: u64,
    /// Device time, s.
    pub time: f64,
    /// Joint angles, rad: l_hip, l_knee, l_ankle, r_hip, r_knee, r_ankle.
    pub q: [f64; 6],
    /// Joint velocities, rad/s, same order.
    pub qd: [f64; 6],
    /// FSR forces, N: left heel, met1, met5, toe, then right.
    pub fsr: [f64; 8],
    /// Cuff wrenches (force x, y, z in N, torque x, y, z in N.m) for
    /// l_thigh, l_shin, r_thigh, r_shin.
    pub wrench: [[f64; 6]; 4],
    /// Measured joint torques, N.m, actuated joints.
    pub torque: [f64; ACTUATED],
    /// Status flags.
    pub status: u32,
}

/// Operating mode of a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Motors off.
    #[default]
    Off,
    /// Torque control.
    Torque,
    /// Torque from the device's own controller and estimator
    /// ([`crate::sim::onboard::Onboard`]), fed network weights by the host: the
    /// command's torques are ignored.
    Onboard,
}

impl Mode {
    /// As recorded and sent: 0 off, 1 torque, 2 onboard.
    pub fn code(self) -> u8 {
        match self {
            Mode::Off => 0,
            Mode::Torque => 1,
            Mode::Onboard => 2,
        }
    }

    /// From [`Mode::code`]; anything else is off.
    pub fn from_code(c: u8) -> Mode {
        match c {
            1 => Mode::Torque,
            2 => Mode::Onboard,
            _ => Mode::Off,
        }
    }
}

/// One command to the device.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Sequence number.
    pub seq: u64,
    /// Host time when sent, s.
    pub time: f64,
    /// Joint torques, N.m, actuated joints.
    pub torque: [f64; ACTUATED],
    /// Mode.
    pub mode: Mode,
}

/// What a session saw of safety: the link's and the device's counters
/// since the session started (zero for a device without them), the
/// device's status flags, and the host-side safety layer's counts and
/// state ([`crate::driver::safety::Safety`]). The driver records every change, with its
/// tick, for audit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SafetyCounters {
    /// Frames the host refused from the link: not authentic, malformed,
    /// or failing the transport's own check (the UDP link's tag, a
    /// fieldbus frame's counter).
    pub host_rejected: u64,
    /// Well-formed frames the host dropped as old: replays, another
    /// session's, out of order or out of the window.
    pub host_stale: u64,
    /// Frames the device refused: not authentic, malformed, or not from
    /// its host.
    pub device_rejected: u64,
    /// Well-formed frames the device dropped as old (replays).
    pub device_stale: u64,
    /// Commands the device clamped to its torque or rate limit.
    pub device_clamped: u64,
    /// Commands the device refused (not finite, or not armed).
    pub device_refused: u64,
    /// The device's watchdog trips.
    pub device_watchdog: u64,
    /// The device's status flags (armed, emergency stop, watchdog, fault).
    pub status: u32,
    /// Host side: commands clamped to the torque or rate limit.
    pub host_clamped: u64,
    /// Host side: commands with a torque not finite (sent as zero).
    pub host_non_finite: u64,
    /// Host side: frames not taken (a value not finite).
    pub host_bad_frames: u64,
    /// Host side: stops latched.
    pub host_stops: u64,
    /// Host side: the layer's state ([`crate::driver::safety::State::code`]).
    pub host_state: u32,
    /// The states of a fieldbus's drives, 4 bits each, drive k at bit 4k
    /// (a CiA 402 drive's [`crate::transport::ethercat::cia402::State::code`]);
    /// 0 for a device without them.
    pub drive_states: u32,
    /// The fault the device reported ([`DeviceFault::code`]; 0: none).
    pub device_fault: u64,
}

/// A fault the device reports with what it concerns, beyond its status
/// flags: the safety layer stops on it and records it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeviceFault {
    /// A drive reports a fault: its actuated joint (0..4) and its error
    /// code (CiA 402 0x603F).
    Drive {
        /// The actuated joint.
        joint: u8,
        /// The drive's error code.
        code: u16,
    },
    /// Units of the link stopped answering: bit k for unit k (an EtherCAT
    /// SubDevice's bus position).
    Lost(u64),
    /// A drive left operation enabled without being asked, with no fault
    /// (safe torque off, its own quick stop, undervoltage): its actuated
    /// joint and the statusword it showed.
    LeftEnabled {
        /// The actuated joint.
        joint: u8,
        /// The drive's statusword (CiA 402 0x6041).
        statusword: u16,
        /// The state it says, by its name in the drive's manual.
        state: &'static str,
    },
    /// A drive not in operation enabled in cyclic synchronous torque when
    /// it must be: not there in time after the arm, or in another mode
    /// (CiA 402 0x6061) while enabled.
    Mode {
        /// The actuated joint.
        joint: u8,
        /// The mode it says it runs (0x6061).
        mode: i8,
        /// Its state, by its name in the drive's manual.
        state: &'static str,
    },
}

impl DeviceFault {
    /// As recorded in [`SafetyCounters::device_fault`]: a drive's fault as
    /// `1 + joint` in bits 0–7 and its code in bits 8–23; a drive that
    /// left operation enabled as `0x11 + joint` in bits 0–7 and its
    /// statusword in bits 8–23; one not enabled in CST as `0x21 + joint`
    /// and its mode (0x6061) in bits 8–15; units lost as their mask in bits 24 and up
    /// (40 units; a recording's f64 holds it exactly for the first 29).
    pub fn code(self) -> u64 {
        match self {
            DeviceFault::Drive { joint, code } => 1 + u64::from(joint) + (u64::from(code) << 8),
            DeviceFault::LeftEnabled {
                joint, statusword, ..
            } => 0x11 + u64::from(joint) + (u64::from(statusword) << 8),
            DeviceFault::Mode { joint, mode, .. } => {
                0x21 + u64::from(joint) + (u64::from(mode as u8) << 8)
            }
            DeviceFault::Lost(mask) => mask << 24,
        }
    }
}

/// The specific error codes of IEC 61800-7-201 (CiA 402) a drive reports
/// most, by their meaning.
const DRIVE_ERRORS: [(u16, &str); 30] = [
    (0x0000, "no error"),
    (0x2110, "short circuit or earth leakage, input side"),
    (0x2220, "continuous over-current inside the device"),
    (0x2310, "continuous over-current"),
    (0x2320, "short circuit or earth leakage, output side"),
    (0x2330, "earth leakage, output side"),
    (0x2340, "short circuit, output side"),
    (0x3110, "mains over-voltage"),
    (0x3120, "mains under-voltage"),
    (0x3130, "mains phase failure"),
    (0x3210, "DC link over-voltage"),
    (0x3220, "DC link under-voltage"),
    (0x3230, "load error"),
    (0x3310, "output over-voltage"),
    (0x4110, "ambient temperature too high"),
    (0x4210, "device temperature too high"),
    (0x4220, "device temperature too low"),
    (0x5530, "EEPROM"),
    (0x6010, "software reset (watchdog)"),
    (0x6320, "parameter error"),
    (0x7121, "motor blocked"),
    (0x7300, "sensor"),
    (0x7305, "incremental sensor 1 fault"),
    (0x7310, "speed"),
    (0x7320, "position"),
    (0x7500, "communication"),
    (0x8130, "life guard or heartbeat error"),
    (0x8611, "following error"),
    (0x8612, "reference limit"),
    (0x8A00, "position controller"),
];

/// What a drive's error code (CiA 402 0x603F, or an EMCY's) means: its
/// name where IEC 61800-7-201 gives the code one, else its CiA 301 code
/// group's, and "device specific" for 0xFF00 and up (the drive's manual
/// says).
pub fn drive_error_name(code: u16) -> String {
    if let Some((_, name)) = DRIVE_ERRORS.iter().find(|(c, _)| *c == code) {
        return (*name).to_owned();
    }
    let group = match code >> 8 {
        0x00 => "error reset or no error",
        0x10..=0x1F => "generic error",
        0x21 => "current, device input side",
        0x22 => "current inside the device",
        0x23 => "current, device output side",
        0x20..=0x2F => "current",
        0x31 => "mains voltage",
        0x32 => "voltage inside the device",
        0x33 => "output voltage",
        0x30..=0x3F => "voltage",
        0x41 => "ambient temperature",
        0x42 => "device temperature",
        0x40..=0x4F => "temperature",
        0x50..=0x5F => "device hardware",
        0x61 => "internal software",
        0x62 => "user software",
        0x63 => "data set",
        0x60..=0x6F => "device software",
        0x70..=0x7F => "additional modules",
        0x81 => "communication",
        0x82 => "protocol error",
        0x80..=0x8F => "monitoring",
        0x90..=0x9F => "external error",
        0xF0..=0xFE => "additional functions",
        0xFF => return "device specific: see the drive's manual".to_owned(),
        _ => "a code no group defines",
    };
    format!("{group}: code not specific")
}

impl std::fmt::Display for DeviceFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            DeviceFault::Drive { joint, code } => write!(
                f,
                "the {} drive's fault, error code {code:#06x} ({})",
                crate::names::ACTUATED_JOINTS
                    .get(usize::from(joint))
                    .unwrap_or(&"?"),
                drive_error_name(code)
            ),
            DeviceFault::LeftEnabled {
                joint,
                statusword,
                state,
            } => write!(
                f,
                "the {} drive left operation enabled unasked: statusword {statusword:#06x}, \
                 {state} (safe torque off, its own quick stop or undervoltage)",
                crate::names::ACTUATED_JOINTS
                    .get(usize::from(joint))
                    .unwrap_or(&"?"),
            ),
            DeviceFault::Mode { joint, mode, state } => write!(
                f,
                "the {} drive is not enabled in cyclic synchronous torque: 0x6061 (modes of \
                 operation display) = {mode}, {state}",
                crate::names::ACTUATED_JOINTS
                    .get(usize::from(joint))
                    .unwrap_or(&"?"),
            ),
            DeviceFault::Lost(mask) => {
                let units: Vec<String> = (0..64)
                    .filter(|k| mask & (1 << k) != 0)
                    .map(|k| format!("#{k}"))
                    .collect();
                write!(f, "no answer from {}", units.join(", "))
            }
        }
    }
}

/// Why an armed device applies no torque yet: the first drive not in
/// operation enabled in its torque mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Holding {
    /// The actuated joint, 0..4 (l_hip, l_knee, r_hip, r_knee); `None`
    /// where it is not known (a replay, from the recorded status).
    pub joint: Option<u8>,
    /// Its drive's state (`switched on`).
    pub state: &'static str,
    /// The mode its drive shows (CiA 402 0x6061).
    pub mode: i8,
}

impl std::fmt::Display for Holding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.joint {
            Some(j) => write!(
                f,
                "the {} drive is not yet enabled in its torque mode ({}, mode {})",
                crate::names::ACTUATED_JOINTS[usize::from(j) % ACTUATED],
                self.state,
                self.mode
            ),
            None => write!(f, "a drive was not yet enabled ({})", self.state),
        }
    }
}

/// The device: sensor frames in, torque commands out.
pub trait Device {
    /// The next sensor frame, or `None` when none has arrived (a real device
    /// may be late; the driver's watchdog decides what that means).
    fn read(&mut self) -> Result<Option<SensorFrame>>;
    /// Sends a command.
    fn write(&mut self, cmd: &Command) -> Result<()>;
    /// Whether the device has no more frames to give (a finished replay or
    /// simulated trial).
    fn finished(&self) -> bool;
    /// Arms the device when the operator arms the session (a device that
    /// takes torque only when armed); the safety layer calls it.
    fn arm(&mut self) -> Result<()> {
        Ok(())
    }
    /// Disarms the device at the end of a session (after the zero command):
    /// a device that needs arming takes no torque until armed again.
    fn disarm(&mut self) -> Result<()> {
        Ok(())
    }
    /// The device's own emergency stop (latched on a device that has one; a
    /// CiA 402 drive's quick stop); at least zero torque.
    fn emergency_stop(&mut self) -> Result<()> {
        self.write(&Command::default())
    }
    /// The link's safety counters (none for a device in process).
    fn safety(&self) -> SafetyCounters {
        SafetyCounters::default()
    }
    /// A fault to stop for, with what it concerns (a drive and its code,
    /// units lost); `None`: none.
    fn fault(&self) -> Option<DeviceFault> {
        None
    }
    /// For a device on a clock of its own (an EtherCAT bus on distributed
    /// clocks): when its next cycle is due, s from now, read right after
    /// [`Device::read`]; the driver's schedule follows it. `None`: the
    /// host's clock.
    fn next_cycle_in(&self) -> Option<f64> {
        None
    }
    /// Starts the device's cycle, just before the first tick (a fieldbus
    /// whose drives watch for its frames goes to OP here).
    fn start(&mut self) -> Result<()> {
        Ok(())
    }
    /// The device's own estimator, for a device that runs one and takes
    /// its network from the host ([`Mode::Onboard`]); `None`: it has none.
    fn onboard(&mut self) -> Option<&mut dyn OnboardEstimator> {
        None
    }
    /// The link's own counters by name, for the session's report (none for
    /// a device in process). Called once, at the end.
    fn link_report(&self) -> Vec<(&'static str, u64)> {
        Vec::new()
    }
    /// Armed, but applying no torque yet (CiA 402 drives still on their
    /// way to operation enabled), with the first drive that is not: the
    /// safety layer sends zero and ramps from zero once it applies, never
    /// from a command it did not apply; the tick counts as not armed.
    fn holding(&self) -> Option<Holding> {
        None
    }
    /// The operator leaves a stop: a latch of the device's own that the
    /// operator may clear (a drive that left operation enabled unasked) is
    /// cleared, with nothing enabled until the next arm. A fault of the
    /// drive itself stays.
    fn reset(&mut self) {}
}

impl<D: Device + ?Sized> Device for Box<D> {
    fn read(&mut self) -> Result<Option<SensorFrame>> {
        (**self).read()
    }
    fn write(&mut self, cmd: &Command) -> Result<()> {
        (**self).write(cmd)
    }
    fn finished(&self) -> bool {
        (**self).finished()
    }
    fn arm(&mut self) -> Result<()> {
        (**self).arm()
    }
    fn disarm(&mut self) -> Result<()> {
        (**self).disarm()
    }
    fn emergency_stop(&mut self) -> Result<()> {
        (**self).emergency_stop()
    }
    fn safety(&self) -> SafetyCounters {
        (**self).safety()
    }
    fn fault(&self) -> Option<DeviceFault> {
        (**self).fault()
    }
    fn start(&mut self) -> Result<()> {
        (**self).start()
    }
    fn next_cycle_in(&self) -> Option<f64> {
        (**self).next_cycle_in()
    }
    fn onboard(&mut self) -> Option<&mut dyn OnboardEstimator> {
        (**self).onboard()
    }
    fn link_report(&self) -> Vec<(&'static str, u64)> {
        (**self).link_report()
    }
    fn holding(&self) -> Option<Holding> {
        (**self).holding()
    }
    fn reset(&mut self) {
        (**self).reset()
    }
}

/// The device's own controller, on the device side of a link (its
/// firmware; [`crate::sim::onboard::Onboard`] stands in for the Wearable
/// Walker's): it makes the torque from each frame with the network the host
/// last pushed, for commands in [`Mode::Onboard`].
pub trait DeviceController {
    /// The command for this frame, numbered `seq`.
    fn command(&mut self, frame: &SensorFrame, seq: u64) -> Command;
    /// Its output back to zero (another mode took over): a later start
    /// ramps up from zero.
    fn zero(&mut self);
    /// Takes a network (layer sizes, weights on raw values) as update
    /// `update`; false when refused (wrong shape, not finite, older).
    fn set_weights(&mut self, update: u64, sizes: Vec<usize>, weights: Vec<f64>) -> bool;
}

/// A device that runs the phase estimator itself, on a network the host
/// pushes to it (the reference's design: the Wearable Walker's compiled
/// controller with the network inside).
pub trait OnboardEstimator {
    /// Sends a network (layer sizes, weights on raw values) as update
    /// number `update`; false when the link cannot carry it. Not for the
    /// tick: called between ticks.
    fn push_weights(&mut self, update: u64, sizes: &[usize], weights: &[f64]) -> Result<bool>;
}

/// Time source of the driver.
pub trait Clock {
    /// Seconds since the clock's start.
    fn now(&self) -> f64;
    /// Waits until `t` (returns at once if `t` has passed).
    fn wait_until(&mut self, t: f64);
    /// Whether time is virtual (then nothing that depends on wall time may
    /// reach a recording, which must be the same bytes every run).
    fn is_virtual(&self) -> bool {
        false
    }
}

/// A clock that jumps to whatever time is waited for: the simulator runs as
/// fast as it can and every run is identical.
#[derive(Debug, Clone, Copy, Default)]
pub struct VirtualClock {
    t: f64,
}

impl Clock for VirtualClock {
    fn now(&self) -> f64 {
        self.t
    }
    fn wait_until(&mut self, t: f64) {
        self.t = self.t.max(t);
    }
    fn is_virtual(&self) -> bool {
        true
    }
}

/// Wall-clock time, for the real device and real-time simulation.
#[derive(Debug, Clone, Copy)]
pub struct RealClock {
    /// CLOCK_MONOTONIC at the start, ns.
    start: i128,
}

/// CLOCK_MONOTONIC now, ns.
fn monotonic_ns() -> i128 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut t) };
    i128::from(t.tv_sec) * 1_000_000_000 + i128::from(t.tv_nsec)
}

impl Default for RealClock {
    fn default() -> Self {
        RealClock {
            start: monotonic_ns(),
        }
    }
}

impl Clock for RealClock {
    fn now(&self) -> f64 {
        (monotonic_ns() - self.start) as f64 * 1e-9
    }
    /// Sleeps to the absolute deadline (`clock_nanosleep` with
    /// `TIMER_ABSTIME`): the wake-up does not drift with the time spent
    /// computing how long to sleep, and a signal only resumes the sleep.
    fn wait_until(&mut self, t: f64) {
        if !(t.is_finite() && t > self.now()) {
            return;
        }
        let at = self.start + (t * 1e9) as i128;
        let deadline = libc::timespec {
            tv_sec: (at / 1_000_000_000) as libc::time_t,
            tv_nsec: (at % 1_000_000_000) as libc::c_long,
        };
        loop {
            // SAFETY: a valid timespec; no remainder is asked for (absolute).
            let r = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &deadline,
                    std::ptr::null_mut(),
                )
            };
            if r != libc::EINTR {
                break;
            }
        }
    }
}
