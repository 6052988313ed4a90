//! The controller on the device itself, as the reference built it: the
//! Wearable Walker runs a compiled controller with the phase estimator's
//! network inside, and the host pushes new network weights to it (after
//! each online-training cycle) without stopping it. `exobench device-sim
//! --onboard` serves the simulated device with this in front of it; the
//! host commands [`Mode::Onboard`] and sends weight updates
//! ([`crate::transport::wire::encode_weights`]).
//!
//! The network arrives as a plain one on raw values (angles in degrees in,
//! φ out; the host folds its scaling in, [`crate::estimate::raw_net`]). An
//! update whose shape is not 6 inputs and 1 output, whose weight count does
//! not match its layer sizes, or with a weight that is not finite, is
//! refused and counted, and the running network stays. Until a network
//! arrives the controller runs on the insoles' phase.

use crate::control::Controller;
use crate::device::{Command, DeviceController, Mode, SensorFrame};
use crate::estimate::net::Net;
use crate::phase::InsolePhase;

/// The device-side estimator and controller.
#[derive(Debug, Clone)]
pub struct Onboard {
    controller: Controller,
    insoles: InsolePhase,
    net: Option<Net>,
    act: Vec<f64>,
    period: f64,
    /// Weight updates taken.
    pub updates: u64,
    /// Weight updates refused.
    pub refused: u64,
    /// Sequence number of the network running.
    pub running: Option<u64>,
}

impl Onboard {
    /// A device controller stepping every `period` seconds.
    /// The device's own controller of `kind` with the testbed's limits and
    /// insole thresholds, ticked every `period`.
    pub fn for_testbed(
        kind: crate::config::protocol::ControllerKind,
        testbed: &crate::config::testbed::Testbed,
        period: f64,
    ) -> Onboard {
        Onboard::new(
            Controller::new(crate::config::protocol::ControllerParams::of(kind), testbed),
            InsolePhase::new(testbed.insoles.contact_on_n, testbed.insoles.contact_off_n),
            period,
        )
    }

    pub fn new(controller: Controller, insoles: InsolePhase, period: f64) -> Onboard {
        Onboard {
            controller,
            insoles,
            net: None,
            act: Vec::new(),
            period,
            updates: 0,
            refused: 0,
            running: None,
        }
    }

    /// Takes a weight update (sequence number, layer sizes, weights); false
    /// when refused. The host repeats its latest update now and then (UDP
    /// may lose one): a repeat of the running network's number is taken
    /// and changes nothing; an older number is refused.
    pub fn set_weights(&mut self, seq: u64, sizes: Vec<usize>, w: Vec<f64>) -> bool {
        if self.running == Some(seq) {
            return true;
        }
        let ok = sizes.len() >= 2
            && sizes[0] == 6
            && sizes[sizes.len() - 1] == 1
            && sizes.iter().all(|&s| s > 0)
            && w.len() == Net::count(&sizes)
            && w.iter().all(|x| x.is_finite())
            && self.running.is_none_or(|r| seq > r);
        if !ok {
            self.refused += 1;
            return false;
        }
        let net = Net { sizes, w };
        // The activation buffer is sized once per network, not per tick.
        self.act = vec![0.0; net.neurons()];
        self.net = Some(net);
        self.running = Some(seq);
        self.updates += 1;
        true
    }

    /// φ̂ for a frame: the network's, clamped to [−1, 1], or the insoles'.
    pub fn estimate(&mut self, frame: &SensorFrame) -> f64 {
        let truth = self.insoles.update(frame.time, &frame.fsr).phase;
        match &self.net {
            Some(net) => {
                let x: [f64; 6] = std::array::from_fn(|j| frame.q[j].to_degrees());
                net.forward(&x, &mut self.act);
                self.act[self.act.len() - 1].clamp(-1.0, 1.0)
            }
            None => truth,
        }
    }

    /// The torque command for a frame (the device's own control step).
    pub fn command(&mut self, frame: &SensorFrame, seq: u64) -> Command {
        let phi_hat = self.estimate(frame);
        let out = self.controller.step(frame, phi_hat, self.period);
        Command {
            seq,
            time: frame.time,
            torque: out.torque,
            mode: Mode::Torque,
        }
    }

    /// Zero output (the controller's rate limit then ramps up from zero).
    pub fn zero(&mut self) {
        self.controller.zero_output();
    }
}

impl DeviceController for Onboard {
    fn command(&mut self, frame: &SensorFrame, seq: u64) -> Command {
        Onboard::command(self, frame, seq)
    }
    fn zero(&mut self) {
        Onboard::zero(self)
    }
    fn set_weights(&mut self, update: u64, sizes: Vec<usize>, weights: Vec<f64>) -> bool {
        Onboard::set_weights(self, update, sizes, weights)
    }
}
