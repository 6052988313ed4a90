//! What a bus's process data holds and how it is exchanged: each drive's
//! bytes (the CST map), where each drive and sensor is in them
//! ([`Layout`]), the exchange itself ([`ProcessImage`]: the bus in OP is
//! [`super::image::BusImage`]), and the frames a replay gives for what the
//! bus does not.

use super::section::{Kind, Scaling, Slot};
use crate::device::{SensorFrame, ACTUATED};

/// Output bytes of a drive's RxPDO: controlword 0x6040 (16), modes of
/// operation 0x6060 (8), target torque 0x6071 (16).
pub const DRIVE_OUTPUTS: usize = 5;
/// Input bytes of a drive's TxPDO before any sensor mapped after them:
/// statusword 0x6041 (16), position 0x6064 (32), velocity 0x606C (32),
/// torque 0x6077 (16), error code 0x603F (16), modes of operation display
/// 0x6061 (8).
pub const DRIVE_INPUTS: usize = 15;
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
    /// How long after the arm every drive must be in operation enabled in
    /// cyclic synchronous torque, s.
    pub enable_timeout_s: f64,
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

    pub(super) fn at(&self, cycle: u64) -> &SensorFrame {
        let i = (cycle / self.cycles_per_frame) as usize % self.frames.len();
        &self.frames[i]
    }
}
