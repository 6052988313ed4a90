//! The bus as a [`Device`]: each read is one cycle of process data (the
//! commands written since the last go out, the drives' statuswords,
//! positions, velocities, torques and error codes and the other sensors
//! come back), its working counter checked; each drive's CiA 402 state
//! machine steps once per cycle. The exchange itself is a
//! [`ProcessImage`]: the bus in OP ([`super::image::BusImage`]), or
//! any other that exchanges the same bytes.
//!
//! exobench's code here allocates nothing after [`EthercatDevice::new`]
//! (what ethercrab does within an exchange is ethercrab's).

use std::time::Instant;

use super::cia402::{self, Target};
pub use super::layout::{
    CycleClock, DriveIo, Exchange, Feed, Layout, ProcessImage, SensorIo, CST, DRIVE_INPUTS,
    DRIVE_OUTPUTS,
};
use crate::device::{
    Command, Device, DeviceFault, Holding, Mode, SafetyCounters, SensorFrame, ACTUATED,
    STATUS_ARMED, STATUS_ESTOP, STATUS_FAULT,
};
use crate::driver::Latency;
use crate::error::{Error, Result};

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
    /// Each drive's mode as it says it (0x6061).
    modes: [i8; ACTUATED],
    /// When the operator armed, until every drive is enabled in CST.
    armed_at: Option<Instant>,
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
            modes: [0; ACTUATED],
            armed_at: None,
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

    /// Writes `cmd` and the drives' controlwords into the outputs. Torque
    /// goes out only once every drive is in operation enabled in CST: the
    /// session is armed on the drives' word, all of them.
    fn encode(&mut self, cmd: &Command) {
        let all_enabled = self.enabled.iter().all(|&e| e);
        for (k, d) in self.layout.drives.iter().enumerate() {
            let o = self.offsets[d.subdevice].1;
            let mut cw = self.drives[k].controlword(self.states[k], self.counts.cycles);
            let cst = self.modes[k] == CST as i8;
            // Operation is enabled only once the drive says it runs CST.
            if cw == cia402::control::ENABLE && !cst && self.states[k] != cia402::State::Enabled {
                cw = cia402::control::SWITCH_ON;
            }
            let torque_allowed = cmd.mode == Mode::Torque
                && self.drives[k].target() == Target::Enabled
                && self.states[k] == cia402::State::Enabled
                && cst
                && all_enabled;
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
        let mut quick = false;
        // A drive's departure from what was asked: the stop, after the loop.
        let mut stop: Option<DeviceFault> = None;
        for (k, d) in self.layout.drives.iter().enumerate() {
            let i = self.offsets[d.subdevice].0;
            let b = &self.inputs[i..i + DRIVE_INPUTS];
            let sw = u16::from_le_bytes([b[0], b[1]]);
            let pos = i32::from_le_bytes([b[2], b[3], b[4], b[5]]);
            let vel = i32::from_le_bytes([b[6], b[7], b[8], b[9]]);
            let torque = i16::from_le_bytes([b[10], b[11]]);
            let code = u16::from_le_bytes([b[12], b[13]]);
            let mode = b[14] as i8;
            let state = cia402::State::of(sw);
            self.states[k] = state;
            // Enabled in another mode than CST: the drive's word overrules.
            if self.enabled[k] && state == cia402::State::Enabled && mode != CST as i8 {
                stop = stop.or(Some(DeviceFault::Mode {
                    joint: k as u8,
                    mode,
                    state: state.name(),
                }));
            }
            self.modes[k] = mode;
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
                stop = stop.or(Some(DeviceFault::LeftEnabled {
                    joint: k as u8,
                    statusword: sw,
                    state: state.name(),
                }));
            }
            self.enabled[k] = wanted && state == cia402::State::Enabled && mode == CST as i8;
            quick |= state == cia402::State::QuickStop;
        }
        if let Some(f) = stop {
            self.stop_on(f);
        }
        self.check_enabled_in_time();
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
        // Armed on the drives' word: every one enabled in CST, as asked.
        if self.enabled.iter().all(|&e| e) {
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

    /// The device's fault `f` (the first one stays), and quick stop to
    /// every drive: the safety layer stops on it.
    fn stop_on(&mut self, f: DeviceFault) {
        if self.fault.is_none() {
            self.fault = Some(f);
        }
        for d in &mut self.drives {
            d.want(Target::QuickStop);
        }
    }

    /// Within [`Layout::enable_timeout_s`] of the operator's arm, every
    /// drive in operation enabled in CST; else the stop, naming the first
    /// that is not, its mode and its state.
    fn check_enabled_in_time(&mut self) {
        let Some(t) = self.armed_at else { return };
        if self.enabled.iter().all(|&e| e) {
            self.armed_at = None;
            return;
        }
        if t.elapsed().as_secs_f64() <= self.layout.enable_timeout_s {
            return;
        }
        self.armed_at = None;
        let k = (0..ACTUATED).find(|&k| !self.enabled[k]).unwrap_or(0);
        self.stop_on(DeviceFault::Mode {
            joint: k as u8,
            mode: self.modes[k],
            state: self.states[k].name(),
        });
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

    fn reset(&mut self) {
        // The operator's reset of a stop the drives' states caused: every
        // drive switched on, no torque, until the next arm. A drive's own
        // fault stays.
        if matches!(
            self.fault,
            Some(DeviceFault::LeftEnabled { .. } | DeviceFault::Mode { .. })
        ) {
            self.fault = None;
            self.armed_at = None;
            for d in &mut self.drives {
                d.release();
            }
        }
    }

    fn holding(&self) -> Option<Holding> {
        // Torque goes out only once every drive is enabled in CST.
        let k = (0..ACTUATED).find(|&k| !self.enabled[k])?;
        Some(Holding {
            joint: Some(k as u8),
            state: self.states[k].name(),
            mode: self.modes[k],
        })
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
        if self.fault.is_none() {
            self.armed_at = Some(Instant::now());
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
