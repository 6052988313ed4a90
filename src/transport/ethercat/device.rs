//! The bus as a [`Device`]: each read is one cycle of process data (the
//! commands written since the last go out, the drives' statuswords,
//! positions, velocities, torques and error codes and the other sensors
//! come back), its working counter checked; each drive's CiA 402 state
//! machine steps once per cycle. The exchange itself is a
//! [`ProcessImage`]: the bus in OP ([`super::image::BusImage`]), or
//! any other that exchanges the same bytes.
//!
//! Nothing here allocates after [`EthercatDevice::new`].

use std::time::Instant;

use super::cia402::{self, Target};
use super::section::{Kind, Scaling, Slot};
use crate::device::{
    Command, Device, DeviceFault, Mode, SafetyCounters, SensorFrame, ACTUATED, STATUS_ARMED,
    STATUS_ESTOP, STATUS_FAULT,
};
use crate::driver::Latency;
use crate::error::{Error, Result};

/// Output bytes of a drive's RxPDO: controlword 0x6040 (16), modes of
/// operation 0x6060 (8), target torque 0x6071 (16).
pub const DRIVE_OUTPUTS: usize = 5;
/// Input bytes of a drive's TxPDO before any sensor mapped after them:
/// statusword 0x6041 (16), position 0x6064 (32), velocity 0x606C (32),
/// torque 0x6077 (16), error code 0x603F (16).
pub const DRIVE_INPUTS: usize = 14;
/// Modes of operation: cyclic synchronous torque.
pub const CST: u8 = 10;

/// What one exchange saw.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Exchange {
    /// The working counter of the process data.
    pub wkc: u16,
    /// The SubDevices not in OP, bit k for position k.
    pub not_op: u64,
    /// On distributed clocks: where the cycle fell, and when the next is due.
    pub clock: Option<CycleClock>,
}

/// A cycle's place on the distributed clocks.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleClock {
    /// When the next cycle is due, s after this one's exchange started.
    pub next_cycle_in: f64,
    /// When this cycle's frame reached the reference clock, s after SYNC0.
    pub after_sync0: f64,
}

/// The process data of a bus: each SubDevice's inputs and outputs, laid
/// end to end in bus order, exchanged once per cycle.
pub trait ProcessImage {
    /// Each SubDevice's input and output bytes, in bus order.
    fn sizes(&self) -> &[(usize, usize)];
    /// How errors name SubDevice `k` (`#1 0x1001 EVS-NET-01`).
    fn label(&self, k: usize) -> &str;
    /// The working counter of a cycle every SubDevice answered.
    fn expected_wkc(&self) -> u16;
    /// The interface, for errors.
    fn interface(&self) -> &str;
    /// Asks every SubDevice for OP (their outputs are taken from then on).
    fn request_op(&mut self) -> std::result::Result<(), String>;
    /// One cycle: `outputs` out, `inputs` in; an error when no frame came
    /// back in time.
    fn exchange(
        &mut self,
        outputs: &[u8],
        inputs: &mut [u8],
    ) -> std::result::Result<Exchange, String>;
    /// Takes the bus back below OP (the session's end).
    fn leave_op(&mut self) {}
    /// Where SubDevice `k` is, for an error: its AL state and AL status
    /// code (`SAFE-OP, AL status 0x001b …`).
    fn al_status(&self, _k: usize) -> String {
        "not in OP".into()
    }
    /// How many bring-ups commissioning took (more than 1 when frames went
    /// unanswered and it started over).
    fn bring_ups(&self) -> u64 {
        1
    }
}

/// A drive of the layout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveIo {
    /// Its SubDevice's bus position.
    pub subdevice: usize,
    /// Its scaling.
    pub scaling: Scaling,
    /// The largest target torque sent, thousandths of rated torque (the
    /// host's torque limit; the drive's own 0x6072 is under it).
    pub max_permille: i16,
}

/// A sensor of the layout: bits of a SubDevice's inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorIo {
    /// Its SubDevice's bus position.
    pub subdevice: usize,
    /// Its first bit in that SubDevice's inputs.
    pub bit: usize,
    /// Its type.
    pub kind: Kind,
    /// SI value = raw × scale + offset.
    pub scale: f64,
    /// See `scale`.
    pub offset: f64,
    /// Where it goes.
    pub slot: Slot,
}

/// Where everything is in the process data.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Actuated joint k's drive (l_hip, l_knee, r_hip, r_knee).
    pub drives: [DriveIo; ACTUATED],
    /// The other sensors on the bus.
    pub sensors: Vec<SensorIo>,
    /// Cycles in a row with a wrong working counter before the fault path.
    pub wkc_tolerance: u32,
    /// How long the bus may take to reach OP, s.
    pub op_timeout_s: f64,
}

/// Frames for every channel no drive or sensor gives, looped, each held
/// for as many cycles as its period spans.
#[derive(Debug, Clone)]
pub struct Feed {
    frames: Vec<SensorFrame>,
    cycles_per_frame: u64,
}

impl Feed {
    /// `frames` recorded every `period` s, for a bus cycling every `cycle` s.
    pub fn new(frames: Vec<SensorFrame>, period: f64, cycle: f64) -> Option<Feed> {
        (!frames.is_empty()).then(|| Feed {
            frames,
            cycles_per_frame: ((period / cycle).round() as u64).max(1),
        })
    }

    fn at(&self, cycle: u64) -> &SensorFrame {
        let i = (cycle / self.cycles_per_frame) as usize % self.frames.len();
        &self.frames[i]
    }
}

/// What the link counted.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Counts {
    /// Exchanges before every SubDevice was in OP.
    before_op: u64,
    cycles: u64,
    wkc_errors: u64,
    no_frame: u64,
    clamped: u64,
}

/// The bus as a device.
pub struct EthercatDevice<I: ProcessImage> {
    image: I,
    layout: Layout,
    feed: Option<Feed>,
    /// Each SubDevice's first input and output byte.
    offsets: Vec<(usize, usize)>,
    inputs: Vec<u8>,
    outputs: Vec<u8>,
    drives: [cia402::Drive; ACTUATED],
    states: [cia402::State; ACTUATED],
    /// Each drive was in operation enabled at the last cycle, as asked.
    enabled: [bool; ACTUATED],
    frame: SensorFrame,
    started: Option<Instant>,
    misses: u32,
    missing: u64,
    /// Why the last exchange that failed did.
    why: Option<String>,
    fault: Option<DeviceFault>,
    /// The lost bus has taken the fault path; the next read ends the session.
    lost: bool,
    /// The drives were switched off at the session's end.
    ended: bool,
    counts: Counts,
    round_trip: Latency,
    /// The last exchange's start and place on the distributed clocks.
    last: Option<(Instant, CycleClock)>,
    /// Where each cycle fell after SYNC0.
    after_sync0: Latency,
}

/// How long [`Device::start`] waits for OP and switched on, s.
pub const START_TIME_S: f64 = 2.0;

impl<I: ProcessImage> EthercatDevice<I> {
    /// The device over `image`, laid out as `layout`; `feed` gives what
    /// the bus does not.
    pub fn new(image: I, layout: Layout, feed: Option<Feed>) -> Result<Self> {
        let sizes = image.sizes().to_vec();
        let mut offsets = Vec::with_capacity(sizes.len());
        let (mut i, mut o) = (0, 0);
        for &(n_in, n_out) in &sizes {
            offsets.push((i, o));
            i += n_in;
            o += n_out;
        }
        let bad = |k: usize, m: String| Error::Bus {
            interface: image.interface().to_owned(),
            subdevice: Some(image.label(k).to_owned()),
            message: m,
        };
        for d in &layout.drives {
            let Some(&(n_in, n_out)) = sizes.get(d.subdevice) else {
                return Err(bad(d.subdevice, "no such SubDevice".into()));
            };
            if n_in < DRIVE_INPUTS || n_out < DRIVE_OUTPUTS {
                return Err(bad(
                    d.subdevice,
                    format!(
                        "its process data is {n_in} bytes in and {n_out} out, not the \
                         {DRIVE_INPUTS} and {DRIVE_OUTPUTS} of the CST map written to it"
                    ),
                ));
            }
        }
        for s in &layout.sensors {
            let n_in = sizes.get(s.subdevice).map_or(0, |x| x.0);
            if s.bit + usize::from(s.kind.bits()) > n_in * 8 {
                return Err(bad(
                    s.subdevice,
                    format!("a sensor at bit {} is past its {n_in} input bytes", s.bit),
                ));
            }
        }
        let mut d = EthercatDevice {
            image,
            layout,
            feed,
            offsets,
            inputs: vec![0; i],
            outputs: vec![0; o],
            drives: [cia402::Drive::default(); ACTUATED],
            states: [cia402::State::NotReady; ACTUATED],
            enabled: [false; ACTUATED],
            frame: SensorFrame::default(),
            started: None,
            misses: 0,
            missing: 0,
            why: None,
            fault: None,
            lost: false,
            ended: false,
            counts: Counts::default(),
            round_trip: Latency::default(),
            last: None,
            after_sync0: Latency::default(),
        };
        d.encode(&Command::default());
        Ok(d)
    }

    /// Each drive's CiA 402 state as of the last cycle.
    pub fn states(&self) -> [cia402::State; ACTUATED] {
        self.states
    }

    /// The process image.
    pub fn image(&self) -> &I {
        &self.image
    }

    /// The round trip of each exchange.
    pub fn round_trip(&self) -> &Latency {
        &self.round_trip
    }

    fn bus_error(&self, subdevice: Option<usize>, message: String) -> Error {
        Error::Bus {
            interface: self.image.interface().to_owned(),
            subdevice: subdevice.map(|k| self.image.label(k).to_owned()),
            message,
        }
    }

    /// The SubDevices in `mask`, by label.
    fn labels(&self, mask: u64) -> String {
        (0..self.offsets.len().min(64))
            .filter(|k| mask & (1 << k) != 0)
            .map(|k| self.image.label(k).to_owned())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Writes `cmd` and the drives' controlwords into the outputs.
    fn encode(&mut self, cmd: &Command) {
        for (k, d) in self.layout.drives.iter().enumerate() {
            let o = self.offsets[d.subdevice].1;
            let cw = self.drives[k].controlword(self.states[k], self.counts.cycles);
            let torque_allowed = cmd.mode == Mode::Torque
                && self.drives[k].target() == Target::Enabled
                && self.states[k] == cia402::State::Enabled;
            let t = if torque_allowed {
                d.scaling.target(cmd.torque[k], d.max_permille)
            } else {
                0
            };
            let out = &mut self.outputs[o..o + DRIVE_OUTPUTS];
            out[0..2].copy_from_slice(&cw.to_le_bytes());
            out[2] = CST;
            out[3..5].copy_from_slice(&t.to_le_bytes());
        }
    }

    /// One exchange, its working counter judged: whether every SubDevice
    /// answered; after `wkc_tolerance` cycles in a row that some did not,
    /// the fault.
    fn cycle(&mut self) -> bool {
        let t = Instant::now();
        let r = self.image.exchange(&self.outputs, &mut self.inputs);
        self.round_trip.add(t.elapsed().as_secs_f64());
        self.counts.cycles += 1;
        let everyone = self.everyone();
        if let Ok(Exchange { clock: Some(c), .. }) = r {
            self.last = Some((t, c));
            self.after_sync0.add(c.after_sync0);
        }
        let missing = match r {
            Ok(x) if x.wkc == self.image.expected_wkc() && x.not_op == 0 => 0,
            Ok(x) => {
                self.counts.wkc_errors += 1;
                if x.not_op != 0 {
                    x.not_op
                } else {
                    everyone
                }
            }
            Err(why) => {
                self.counts.no_frame += 1;
                self.why = Some(why);
                everyone
            }
        };
        if missing == 0 {
            self.misses = 0;
            self.missing = 0;
            return true;
        }
        self.misses += 1;
        self.missing |= missing;
        if self.misses >= self.layout.wkc_tolerance && !self.lost {
            self.lost = true;
            self.fault = Some(DeviceFault::Lost(self.missing));
            for d in &mut self.drives {
                d.want(Target::QuickStop);
            }
            self.encode(&Command::default());
        }
        false
    }

    /// The frame of the inputs just exchanged.
    fn decode(&mut self) {
        let cycle = self.counts.cycles;
        if let Some(feed) = &self.feed {
            let f = feed.at(cycle);
            self.frame.q = f.q;
            self.frame.qd = f.qd;
            self.frame.fsr = f.fsr;
            self.frame.wrench = f.wrench;
        }
        let mut all_enabled = true;
        let mut quick = false;
        for (k, d) in self.layout.drives.iter().enumerate() {
            let i = self.offsets[d.subdevice].0;
            let b = &self.inputs[i..i + DRIVE_INPUTS];
            let sw = u16::from_le_bytes([b[0], b[1]]);
            let pos = i32::from_le_bytes([b[2], b[3], b[4], b[5]]);
            let vel = i32::from_le_bytes([b[6], b[7], b[8], b[9]]);
            let torque = i16::from_le_bytes([b[10], b[11]]);
            let code = u16::from_le_bytes([b[12], b[13]]);
            let state = cia402::State::of(sw);
            self.states[k] = state;
            let j = super::section::ACTUATED_INDEX[k];
            self.frame.q[j] = d.scaling.angle(pos);
            self.frame.qd[j] = d.scaling.velocity(vel);
            self.frame.torque[k] = d.scaling.torque(torque);
            if state.faulted() && self.fault.is_none() && self.started.is_some() {
                self.fault = Some(DeviceFault::Drive {
                    joint: k as u8,
                    code,
                });
            }
            // Out of operation enabled while it was wanted, with no fault:
            // safe torque off, the drive's own quick stop, undervoltage. It
            // is never walked back up but by the operator's next arm.
            let wanted = self.drives[k].target() == Target::Enabled;
            if self.enabled[k] && wanted && state != cia402::State::Enabled && !state.faulted() {
                if self.fault.is_none() {
                    self.fault = Some(DeviceFault::LeftEnabled {
                        joint: k as u8,
                        statusword: sw,
                        state: state.name(),
                    });
                }
                for d in &mut self.drives {
                    d.want(Target::QuickStop);
                }
            }
            self.enabled[k] = wanted && state == cia402::State::Enabled;
            all_enabled &= state == cia402::State::Enabled;
            quick |= state == cia402::State::QuickStop;
        }
        for s in &self.layout.sensors {
            let i = self.offsets[s.subdevice].0;
            let raw = bits(&self.inputs[i..], s.bit, s.kind.bits());
            s.slot
                .set(&mut self.frame, s.kind.value(raw) * s.scale + s.offset);
        }
        let mut status = 0;
        if self.fault.is_some() {
            status |= STATUS_FAULT;
        }
        if all_enabled {
            status |= STATUS_ARMED;
        }
        if quick || self.drives.iter().any(|d| d.target() == Target::QuickStop) {
            status |= STATUS_ESTOP;
        }
        self.frame.status = status;
        self.frame.seq = cycle;
        self.frame.time = self.started.map_or(0.0, |t| t.elapsed().as_secs_f64());
    }

    /// Exchanges, process data flowing and the working counter not judged,
    /// until every SubDevice is in OP with the working counter it should
    /// have, or [`Layout::op_timeout_s`] passes: then an error naming each
    /// SubDevice still short of OP with its AL state and status code.
    fn wait_for_op(&mut self) -> Result<()> {
        let t = Instant::now();
        let everyone = self.everyone();
        loop {
            let r = self.image.exchange(&self.outputs, &mut self.inputs);
            self.counts.before_op += 1;
            let short = match r {
                Ok(x) if x.not_op == 0 && x.wkc == self.image.expected_wkc() => return Ok(()),
                Ok(x) if x.not_op != 0 => x.not_op,
                Ok(_) => everyone,
                Err(why) => {
                    self.why = Some(why);
                    everyone
                }
            };
            let waited = t.elapsed().as_secs_f64();
            if waited > self.layout.op_timeout_s {
                let named: Vec<String> = (0..self.offsets.len().min(64))
                    .filter(|k| short & (1 << k) != 0)
                    .map(|k| format!("{} ({})", self.image.label(k), self.image.al_status(k)))
                    .collect();
                return Err(self.bus_error(
                    None,
                    format!(
                        "{} not in OP {waited:.1} s after it was asked for \
                         (device.ethercat.op_timeout_ms){}",
                        named.join(", "),
                        self.why
                            .as_ref()
                            .map(|w| format!("; the last exchange: {w}"))
                            .unwrap_or_default()
                    ),
                ));
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }

    /// Every SubDevice's bit.
    fn everyone(&self) -> u64 {
        if self.offsets.len() >= 64 {
            u64::MAX
        } else {
            (1u64 << self.offsets.len()) - 1
        }
    }

    /// Cycles until every drive is in `want` (or, with `or_faulted`, in
    /// fault: its power stage is off too), or fails with the drive that is
    /// not.
    fn settle(&mut self, want: cia402::State, what: &str) -> Result<()> {
        self.settle_to(want, false, what)
    }

    fn settle_to(&mut self, want: cia402::State, or_faulted: bool, what: &str) -> Result<()> {
        let t = Instant::now();
        loop {
            let ok = self.cycle();
            if ok {
                self.decode();
                self.encode(&Command::default());
                if self
                    .states
                    .iter()
                    .all(|s| *s == want || (or_faulted && s.faulted()))
                {
                    return Ok(());
                }
            }
            if self.lost {
                return Err(self.lost_error());
            }
            if t.elapsed().as_secs_f64() > START_TIME_S {
                let k = (0..ACTUATED)
                    .find(|&k| self.states[k] != want && !(or_faulted && self.states[k].faulted()))
                    .unwrap_or(0);
                let d = self.layout.drives[k].subdevice;
                return Err(self.bus_error(
                    Some(d),
                    format!(
                        "the {} drive is {} (statusword {:#06x}, error code {:#06x}: {}), not {} \
                         after {START_TIME_S} s: {what}",
                        crate::names::ACTUATED_JOINTS[k],
                        self.states[k].name(),
                        self.statusword(k),
                        self.error_code(k),
                        crate::device::drive_error_name(self.error_code(k)),
                        want.name()
                    ),
                ));
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }

    fn statusword(&self, k: usize) -> u16 {
        let i = self.offsets[self.layout.drives[k].subdevice].0;
        u16::from_le_bytes([self.inputs[i], self.inputs[i + 1]])
    }

    fn error_code(&self, k: usize) -> u16 {
        let i = self.offsets[self.layout.drives[k].subdevice].0;
        u16::from_le_bytes([self.inputs[i + 12], self.inputs[i + 13]])
    }

    fn lost_error(&self) -> Error {
        self.bus_error(
            None,
            format!(
                "{} stopped answering ({} cycles in a row with a wrong working counter or no \
                 frame back{}): zero torque and quick stop sent",
                self.labels(self.missing),
                self.misses,
                self.why
                    .as_ref()
                    .map(|w| format!("; {w}"))
                    .unwrap_or_default()
            ),
        )
    }
}

/// `n` bits of `b` from bit `at`, little-endian.
fn bits(b: &[u8], at: usize, n: u8) -> u32 {
    let mut v = 0u64;
    let first = at / 8;
    for (k, byte) in b.iter().skip(first).take(5).enumerate() {
        v |= u64::from(*byte) << (8 * k);
    }
    ((v >> (at % 8)) & ((1u64 << n) - 1)) as u32
}

impl<I: ProcessImage> Device for EthercatDevice<I> {
    fn start(&mut self) -> Result<()> {
        self.image
            .request_op()
            .map_err(|m| self.bus_error(None, format!("cannot ask for OP: {m}")))?;
        self.started = None;
        // Real drives take their time to OP: their working counter counts
        // only once they are there.
        self.wait_for_op()?;
        self.why = None;
        // Fault reset, shutdown, switch on: ready for the arm, no torque.
        self.settle(
            cia402::State::SwitchedOn,
            "fault reset, shutdown, switch on",
        )?;
        for d in &mut self.drives {
            d.no_more_resets();
        }
        self.started = Some(Instant::now());
        Ok(())
    }

    fn read(&mut self) -> Result<Option<SensorFrame>> {
        if self.lost {
            // The quick stop goes out once more, to whichever SubDevices
            // still answer; then the session ends.
            let _ = self.image.exchange(&self.outputs, &mut self.inputs);
            return Err(self.lost_error());
        }
        if !self.cycle() {
            return Ok(None);
        }
        self.decode();
        Ok(Some(self.frame))
    }

    fn write(&mut self, cmd: &Command) -> Result<()> {
        if cmd.torque.iter().enumerate().any(|(k, t)| {
            let d = &self.layout.drives[k];
            cmd.mode == Mode::Torque
                && (t / d.scaling.nm_per_permille).round().abs() > f64::from(d.max_permille)
        }) {
            self.counts.clamped += 1;
        }
        self.encode(cmd);
        Ok(())
    }

    fn finished(&self) -> bool {
        false
    }

    fn arm(&mut self) -> Result<()> {
        // The operator's arm, after a drive left operation enabled on its
        // own: every drive walked up again from where it is, torque from
        // zero (the safety layer ramps it). A drive's fault stays.
        if matches!(self.fault, Some(DeviceFault::LeftEnabled { .. })) {
            self.fault = None;
            for d in &mut self.drives {
                d.rearm();
            }
        }
        for d in &mut self.drives {
            d.want(Target::Enabled);
        }
        self.encode(&Command::default());
        Ok(())
    }

    fn disarm(&mut self) -> Result<()> {
        let latched = self.drives.iter().any(|d| d.target() == Target::QuickStop);
        if !latched {
            for d in &mut self.drives {
                d.want(Target::On);
            }
        }
        self.encode(&Command::default());
        if self.lost || self.started.is_none() || self.ended {
            return Ok(());
        }
        self.ended = true;
        // The session's end: cycle until no drive gives torque, then the
        // power stages off.
        if !latched {
            self.settle(cia402::State::SwitchedOn, "disable operation")?;
        }
        for d in &mut self.drives {
            d.want(Target::Off);
        }
        // A drive in fault has its power stage off already: the stop that
        // recorded it was the error, its shutdown is none.
        self.settle_to(cia402::State::SwitchOnDisabled, true, "disable voltage")
    }

    fn emergency_stop(&mut self) -> Result<()> {
        for d in &mut self.drives {
            d.want(Target::QuickStop);
        }
        self.encode(&Command::default());
        Ok(())
    }

    fn safety(&self) -> SafetyCounters {
        let mut states = 0u32;
        for (k, s) in self.states.iter().enumerate() {
            states |= s.code() << (4 * k);
        }
        SafetyCounters {
            host_rejected: self.counts.wkc_errors + self.counts.no_frame,
            device_clamped: self.counts.clamped,
            status: self.frame.status,
            drive_states: states,
            device_fault: self.fault.map_or(0, DeviceFault::code),
            ..SafetyCounters::default()
        }
    }

    fn fault(&self) -> Option<DeviceFault> {
        self.fault
    }

    fn next_cycle_in(&self) -> Option<f64> {
        self.last
            .map(|(t, c)| c.next_cycle_in - t.elapsed().as_secs_f64())
    }

    fn link_report(&self) -> Vec<(&'static str, u64)> {
        let ns = |s: f64| (s * 1e9).round() as u64;
        let r = &self.round_trip;
        let mut v = vec![
            ("exchanges before OP", self.counts.before_op),
            ("cycles", self.counts.cycles),
            (
                "cycles with a wrong working counter",
                self.counts.wkc_errors,
            ),
            ("cycles with no frame back", self.counts.no_frame),
            ("commands past the drives' torque", self.counts.clamped),
            ("round trip p50 ns", ns(r.quantile(0.5))),
            ("round trip p99 ns", ns(r.quantile(0.99))),
            ("round trip p99.9 ns", ns(r.quantile(0.999))),
            ("round trip max ns", ns(r.max())),
        ];
        let s = &self.after_sync0;
        if s.count() > 0 {
            v.extend([
                ("frame after SYNC0 p10 ns", ns(s.quantile(0.1))),
                ("frame after SYNC0 p50 ns", ns(s.quantile(0.5))),
                ("frame after SYNC0 p99 ns", ns(s.quantile(0.99))),
                ("frame after SYNC0 max ns", ns(s.max())),
            ]);
        }
        v.push(("bring-ups", self.image.bring_ups()));
        v
    }
}

impl<I: ProcessImage> Drop for EthercatDevice<I> {
    fn drop(&mut self) {
        // Whatever ended the session: no torque, then below OP.
        let _ = self.disarm();
        // A lost bus is left as it is: its drives' own watchdogs act.
        if !self.lost {
            self.image.leave_op();
        }
    }
}
