//! How replayed commands compare with the recorded ones: bit for bit, with
//! the first difference, the largest and the RMS.

use super::RecordedTick;
use crate::device::{Command, Mode, ACTUATED};
use crate::names::topic;

/// The first command that differs from the recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Difference {
    /// Tick number from 0.
    pub tick: u64,
    /// Actuated joint (0 l_hip, 1 l_knee, 2 r_hip, 3 r_knee); `None` for the mode.
    pub joint: Option<usize>,
    /// Recorded torque, N.m (for the mode: its [`Mode::code`]).
    pub recorded: f64,
    /// Replayed torque, N.m.
    pub replayed: f64,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.joint {
            Some(j) => write!(
                f,
                "tick {}: {} torque {} N.m recorded, {} replayed",
                self.tick,
                topic::JOINT_NAMES[[0, 1, 3, 4][j]],
                self.recorded,
                self.replayed
            ),
            None => write!(
                f,
                "tick {}: mode {} recorded, {} replayed",
                self.tick,
                mode_name(self.recorded),
                mode_name(self.replayed)
            ),
        }
    }
}

fn mode_name(v: f64) -> &'static str {
    match Mode::from_code(v as u8) {
        Mode::Torque => "torque",
        Mode::Onboard => "onboard",
        Mode::Off => "off",
    }
}

/// How the replayed commands compare with the recorded ones.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Comparison {
    /// Ticks whose command was compared.
    pub compared: u64,
    /// Ticks whose command differs (any joint, or the mode).
    pub differing: u64,
    /// The first difference.
    pub first: Option<Difference>,
    /// Largest absolute torque difference, N.m.
    pub max_abs_nm: f64,
    /// Sum of squared torque differences over compared joints and ticks.
    pub sum_sq_nm2: f64,
    /// Joint values compared.
    pub values: u64,
}

impl Comparison {
    /// Whether every compared command was identical, bit for bit.
    pub fn identical(&self) -> bool {
        self.differing == 0
    }

    /// Root mean square of the torque differences, N.m.
    pub fn rms_nm(&self) -> f64 {
        if self.values == 0 {
            return 0.0;
        }
        (self.sum_sq_nm2 / self.values as f64).sqrt()
    }

    /// Compares the command written at `tick` with the recorded one.
    pub(super) fn compare(&mut self, tick: u64, recorded: &RecordedTick, cmd: &Command) {
        self.compared += 1;
        let mut first: Option<Difference> = None;
        for j in 0..ACTUATED {
            let (a, b) = (recorded.command[j], cmd.torque[j]);
            // A standardized trial without commanded torques has nothing to compare.
            if a.is_nan() {
                continue;
            }
            self.values += 1;
            self.sum_sq_nm2 += (a - b) * (a - b);
            if a.to_bits() != b.to_bits() {
                self.max_abs_nm = self.max_abs_nm.max((a - b).abs());
                first.get_or_insert(Difference {
                    tick,
                    joint: Some(j),
                    recorded: a,
                    replayed: b,
                });
            }
        }
        if let Some(m) = recorded.mode {
            if m != cmd.mode {
                let v = |m: Mode| f64::from(m.code());
                first.get_or_insert(Difference {
                    tick,
                    joint: None,
                    recorded: v(m),
                    replayed: v(cmd.mode),
                });
            }
        }
        if let Some(d) = first {
            self.differing += 1;
            self.first.get_or_insert(d);
        }
    }
}
