//! One simulated trial: a subject, a speed profile and a controller, driven
//! through the same [`Driver`] and [`Device`](crate::device::Device) boundary
//! as the real exoskeleton, on a virtual clock.

use crate::config::protocol::ControllerParams;
use crate::config::protocol::{Protocol, SpeedProfile, Terrain, Trial};
use crate::config::testbed::{SimTestbed, Testbed};
use crate::control::{Controller, InsolePhaseSource};
use crate::device::VirtualClock;
use crate::driver::safety::{Safety, SafetyConfig};
use crate::driver::{Driver, DriverStats};
use crate::error::Result;
use crate::phase::InsolePhase;
use crate::sim::device::SimDevice;
use crate::sim::subject::{normal, Subject};
use crate::tick::PhaseSource;
use crate::tick::Recorder;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The speed profile of a protocol trial for a subject (free overground
/// speed drawn from the subject's own stream).
pub fn profile_of(protocol: &Protocol, trial: &Trial, subject: &Subject) -> SpeedProfile {
    match trial.terrain {
        Terrain::Treadmill => SpeedProfile::treadmill(
            &trial.speeds_kmh,
            trial.segment_s.unwrap_or(30.0),
            protocol.ramp_s,
        ),
        Terrain::Overground => {
            let mut rng = ChaCha8Rng::seed_from_u64(subject.seed ^ 0x0F0F_F0F0_1234_5678);
            let v = normal(
                &mut rng,
                protocol.free_speed.mean_kmh,
                protocol.free_speed.sd_kmh,
            )
            .max(1.0);
            SpeedProfile::overground(trial.distance_m.unwrap_or(7.0), v, protocol.start_stop_s)
        }
    }
}

/// Everything that defines one simulated trial.
#[derive(Debug, Clone)]
pub struct TrialSpec<'a> {
    /// The simulated testbed.
    pub sim: &'a SimTestbed,
    /// The device.
    pub testbed: &'a Testbed,
    /// Who walks.
    pub subject: &'a Subject,
    /// Belt or walking speed over time.
    pub profile: SpeedProfile,
    /// The controller.
    pub params: ControllerParams,
    /// Separates the random streams of a subject's trials.
    pub stream: u64,
}

impl TrialSpec<'_> {
    /// Control period, s.
    pub fn period(&self) -> f64 {
        1.0 / f64::from(self.testbed.rates.control_hz)
    }

    /// Runs the trial to its end, handing every tick to `rec`; φ̂ from the
    /// insoles.
    pub fn run<R: Recorder>(&self, rec: &mut R) -> Result<DriverStats> {
        let t = self.testbed;
        let detector = InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
        self.run_with(rec, InsolePhaseSource(detector))
    }

    /// Runs the trial to its end with φ̂ from `source` (e.g. a trained
    /// estimator), handing every tick to `rec`.
    pub fn run_with<R: Recorder, P: PhaseSource>(
        &self,
        rec: &mut R,
        source: P,
    ) -> Result<DriverStats> {
        self.driver(source).run(rec)
    }

    /// The trial's driver: its simulated device on a virtual clock, its
    /// controller, φ̂ from `source`.
    fn driver<P: PhaseSource>(&self, source: P) -> Driver<SimDevice, VirtualClock, P> {
        let dt = self.period();
        let device = SimDevice::new(
            self.sim,
            self.testbed,
            self.subject,
            self.profile.clone(),
            dt,
            self.stream,
        );
        let t = self.testbed;
        let detector = InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
        // Nothing physical moves: the session arms at its first frame.
        let config = SafetyConfig::of(t).armed_at_start();
        Driver::new(
            Safety::new(device, config),
            VirtualClock::default(),
            source,
            Controller::new(self.params, t),
            detector,
            dt,
        )
    }
}

/// The running scores of an online-training session, once per second.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OnlinePoint {
    /// Session time, s.
    pub time: f64,
    /// Whether the controller was assisting.
    pub assisted: bool,
    /// Whether a trained network had estimated yet (the scores are 0
    /// before).
    pub scored: bool,
    /// Accuracy over the last window (5 s), fraction of 1.
    pub windowed_accuracy: f64,
    /// RMSE over the last window.
    pub windowed_rmse: f64,
    /// Accuracy since the first trained network ran.
    pub cumulative_accuracy: f64,
    /// RMSE since then.
    pub cumulative_rmse: f64,
}

/// What an online-training session gave.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OnlineTrace {
    /// The scores, once per second.
    pub points: Vec<OnlinePoint>,
    /// Training cycles run.
    pub cycles: u64,
    /// Networks swapped into the running estimator.
    pub swaps: u64,
    /// Cycles postponed because the last was still running.
    pub postponed: u64,
}

/// How an online-training session runs.
pub struct OnlineRun {
    /// The training.
    pub params: crate::config::protocol::OnlineParams,
    /// The network to start from (else one from the first full buffer).
    pub initial: Option<crate::estimate::online::OnlineNet>,
    /// Walking with the controller off first, s.
    pub unassisted_s: f64,
    /// The controller from then on.
    pub assist: ControllerParams,
    /// Where the controller takes φ̂ from, if not the online network
    /// (which then only observes).
    pub observe: Option<Box<dyn PhaseSource + Send>>,
}

impl TrialSpec<'_> {
    /// Walks `run.unassisted_s` with the controller off, then with
    /// `run.assist` until the profile ends, the phase estimate trained
    /// online; the running scores sampled every second, and every assisted
    /// tick handed to `assisted` (e.g. a live scorer).
    pub fn run_online<R: Recorder>(
        &self,
        run: OnlineRun,
        assisted_rec: &mut R,
    ) -> Result<OnlineTrace> {
        use crate::estimate::online::OnlineEstimator;
        use std::sync::atomic::Ordering;
        let dt = self.period();
        let t = self.testbed;
        let contact = (t.insoles.contact_on_n, t.insoles.contact_off_n);
        let mut est = OnlineEstimator::start(&run.params, 1.0 / dt, contact, run.initial);
        if let Some(usual) = run.observe {
            est = est.observing(usual);
        }
        let mut driver = self.driver(est);
        // Nothing is kept before the assistance: the scores are its record.
        let mut off = crate::tick::BufferRecorder::with_capacity(0);
        let mut points = Vec::new();
        let (mut assisted, mut next_point) = (false, 1.0);
        loop {
            let more = if assisted {
                driver.tick(assisted_rec)?
            } else {
                driver.tick(&mut off)?
            };
            let now = driver.stats().ticks as f64 * dt;
            if !assisted && now >= run.unassisted_s {
                driver.set_controller(Controller::new(run.assist, t));
                assisted = true;
            }
            if now + 1e-9 >= next_point {
                let s = driver.phase_source().scores();
                let ((wa, wr), (ca, cr)) = (s.windowed(), s.cumulative());
                points.push(OnlinePoint {
                    time: next_point,
                    assisted,
                    scored: s.scored() > 0,
                    windowed_accuracy: wa,
                    windowed_rmse: wr,
                    cumulative_accuracy: ca,
                    cumulative_rmse: cr,
                });
                next_point += 1.0;
            }
            if !more {
                break;
            }
        }
        let st = driver.phase_source().stats();
        Ok(OnlineTrace {
            points,
            cycles: st.cycles.load(Ordering::Relaxed),
            swaps: st.swaps.load(Ordering::Relaxed),
            postponed: st.postponed.load(Ordering::Relaxed),
        })
    }
}
