//! One simulated trial: a subject, a speed profile and a controller, driven
//! through the same [`Driver`] and [`Device`](crate::device::Device) boundary
//! as the real exoskeleton, on a virtual clock.

use crate::control::{Controller, ControllerParams, InsolePhaseSource, PhaseSource};
use crate::device::VirtualClock;
use crate::driver::{Driver, DriverStats, Recorder};
use crate::error::Result;
use crate::phase::InsolePhase;
use crate::protocol::{Protocol, SpeedProfile, Terrain, Trial};
use crate::sim::device::SimDevice;
use crate::sim::subject::{normal, Subject};
use crate::testbed::{SimTestbed, Testbed};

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
        let mut driver = Driver::new(
            device,
            VirtualClock::default(),
            source,
            Controller::new(self.params, t),
            detector,
            dt,
        );
        driver.run(rec)
    }
}
