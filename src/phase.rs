//! Gait phase from the insoles: foot contact with hysteresis, the ground-truth
//! phase φ and the gait events it implies.
//!
//! φ = −1 in left single stance, 0 in double stance, +1 in right single
//! stance (the reference experiment's definition). When neither foot is in
//! contact (a missed reading; walking has no flight phase) φ keeps its last
//! value. The same detector serves the simulator, ingestion and the
//! controllers' fallback phase input.

use crate::format::events::{EventKind, GaitEvent, Side};

/// Left single stance.
pub const LEFT_STANCE: f64 = -1.0;
/// Double stance.
pub const DOUBLE_STANCE: f64 = 0.0;
/// Right single stance.
pub const RIGHT_STANCE: f64 = 1.0;

/// One foot's contact with hysteresis on its total sole force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactDetector {
    on: f64,
    off: f64,
    contact: bool,
}

impl ContactDetector {
    /// Contact above `on` N, released below `off` N; starts in contact.
    pub fn new(on: f64, off: f64) -> Self {
        ContactDetector {
            on,
            off,
            contact: true,
        }
    }

    /// Updates with the sole's total force; returns whether the foot is in contact.
    pub fn update(&mut self, total: f64) -> bool {
        if self.contact && total < self.off {
            self.contact = false;
        } else if !self.contact && total > self.on {
            self.contact = true;
        }
        self.contact
    }

    /// Current contact state.
    pub fn contact(&self) -> bool {
        self.contact
    }
}

/// What one insole sample says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseSample {
    /// φ after this sample.
    pub phase: f64,
    /// Contact of the left and right foot.
    pub contact: [bool; 2],
    /// Heel strikes and toe offs that happened at this sample.
    pub events: [Option<GaitEvent>; 2],
}

/// φ and gait events from the 8 FSR values (left heel, met1, met5, toe, then right).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InsolePhase {
    feet: [ContactDetector; 2],
    phase: f64,
}

impl InsolePhase {
    /// A detector with the testbed's contact thresholds (N, whole sole).
    pub fn new(on: f64, off: f64) -> Self {
        InsolePhase {
            feet: [ContactDetector::new(on, off); 2],
            phase: DOUBLE_STANCE,
        }
    }

    /// Phase from the two contacts, keeping `last` when neither foot is down.
    pub fn phase_of(contact: [bool; 2], last: f64) -> f64 {
        match contact {
            [true, true] => DOUBLE_STANCE,
            [true, false] => LEFT_STANCE,
            [false, true] => RIGHT_STANCE,
            [false, false] => last,
        }
    }

    /// Updates with one sample at time `t`.
    pub fn update(&mut self, t: f64, fsr: &[f64; 8]) -> PhaseSample {
        let mut events = [None, None];
        let mut contact = [false; 2];
        for (i, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            let before = self.feet[i].contact();
            let total: f64 = fsr[4 * i..4 * i + 4].iter().sum();
            let now = self.feet[i].update(total);
            contact[i] = now;
            if now != before {
                let kind = if now {
                    EventKind::HeelStrike
                } else {
                    EventKind::ToeOff
                };
                events[i] = Some(GaitEvent {
                    time: t,
                    side,
                    kind,
                });
            }
        }
        self.phase = Self::phase_of(contact, self.phase);
        PhaseSample {
            phase: self.phase,
            contact,
            events,
        }
    }
}
