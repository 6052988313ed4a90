//! Testbeds as data: the device (`testbeds/wearable_walker.yaml`) and the
//! simulated device with its virtual population
//! (`testbeds/wearable_walker_sim.yaml`).
//!
//! Loaders reject unknown keys and out-of-range values with an error that
//! names the file and the key (`links.thigh.length_mm`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::defaults;
use crate::error::{Error, Result};
use crate::format::yaml::parse_typed;

/// One rigid link of the sagittal chain.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    /// Length between the link's joints, mm.
    pub length_mm: f64,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass along the link from its proximal joint (chain rooted at the foot), fraction.
    pub com_fraction: f64,
}

impl LinkSpec {
    /// Length in m.
    pub fn length_m(&self) -> f64 {
        self.length_mm / 1000.0
    }
}

/// The four link kinds of the Wearable Walker.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Links {
    /// a1/m1: sole to ankle axis.
    pub foot: LinkSpec,
    /// a2/m2: ankle to knee.
    pub shank: LinkSpec,
    /// a3/m3: knee to hip.
    pub thigh: LinkSpec,
    /// a4/m4: hip axis to the back-pack attachment.
    pub pelvis: LinkSpec,
}

/// Range and actuation of a joint.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// Lower bound, deg.
    pub min_deg: f64,
    /// Upper bound, deg.
    pub max_deg: f64,
    /// Whether a motor drives it.
    pub actuated: bool,
}

/// The joints of one leg (both legs alike).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Joints {
    /// Hip flexion.
    pub hip: JointSpec,
    /// Knee flexion.
    pub knee: JointSpec,
    /// Ankle dorsiflexion.
    pub ankle: JointSpec,
}

/// Motors and transmissions.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuation {
    /// Motor turns per joint turn.
    pub transmission_ratio: f64,
    /// Rotor inertia at the motor shaft, kg m².
    pub rotor_inertia_kgm2: f64,
    /// Largest joint torque, N.m.
    pub torque_limit_nm: f64,
    /// Largest rate of change of joint torque, N.m/s.
    pub torque_rate_limit_nm_per_s: f64,
    /// Fastest joint speed the device may reach, deg/s, if it has one: a
    /// drive's max motor speed 0x6080 is set from it, through the
    /// transmission.
    #[serde(default)]
    pub max_joint_speed_deg_s: Option<f64>,
}

impl Actuation {
    /// Rotor inertia reflected at the joint, kg m².
    pub fn reflected_inertia(&self) -> f64 {
        self.rotor_inertia_kgm2 * self.transmission_ratio * self.transmission_ratio
    }
}

/// The instrumented insoles.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Insoles {
    /// Sensor names per sole, heel to toe.
    pub sensors: Vec<String>,
    /// Contact when the sole's total force rises above this, N.
    pub contact_on_n: f64,
    /// Contact released below this, N.
    pub contact_off_n: f64,
    /// Full scale of one sensor, N.
    pub max_force_n: f64,
}

/// The cuffs' load cells.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cuffs {
    /// Load cells per cuff.
    pub load_cells_per_cuff: u32,
    /// Thigh cuff position, fraction of the thigh from the hip.
    pub thigh_position: f64,
    /// Shin cuff position, fraction of the shank from the knee.
    pub shin_position: f64,
}

/// Rates.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rates {
    /// Logging rate, Hz.
    pub log_hz: u32,
    /// Control loop rate, Hz.
    pub control_hz: u32,
}

/// What the host-side safety layer takes from the testbed, besides the
/// actuation limits ([`crate::driver::safety`]).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyParams {
    /// No good sensor frame for this long → the stop (zero torque, the
    /// device's emergency stop), ms.
    pub watchdog_ms: u32,
}

/// A device testbed (`testbeds/wearable_walker.yaml`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Testbed {
    /// Identifier.
    pub name: String,
    /// One line about it.
    pub description: String,
    /// Link geometry and masses.
    pub links: Links,
    /// Joint ranges.
    pub joints: Joints,
    /// Motors.
    pub actuation: Actuation,
    /// Insoles.
    pub insoles: Insoles,
    /// Cuffs.
    pub cuffs: Cuffs,
    /// Rates.
    pub rates: Rates,
    /// The host-side safety layer's watchdog.
    pub safety: SafetyParams,
    /// How the real device is reached: one section per transport, by its
    /// scheme (`udp:`), each read and checked by its transport
    /// ([`Testbed::device_section`]).
    #[serde(default)]
    pub device: BTreeMap<String, serde_json::Value>,
    /// How the device's recordings map onto standardized channels.
    #[serde(default)]
    pub ingest: Option<crate::config::ingest_map::IngestMap>,
    /// The file it was read from (or the built-in default's name), for
    /// the errors of the sections read later.
    #[serde(skip)]
    pub origin: PathBuf,
}

impl Testbed {
    /// Joint ranges in rad, standardized joint order (l_hip … r_ankle).
    pub fn joint_ranges_rad(&self) -> [(f64, f64); 6] {
        let j = &self.joints;
        let r = |s: JointSpec| (s.min_deg.to_radians(), s.max_deg.to_radians());
        [
            r(j.hip),
            r(j.knee),
            r(j.ankle),
            r(j.hip),
            r(j.knee),
            r(j.ankle),
        ]
    }

    /// Loads and validates a device testbed: a file, or a built-in default
    /// ([`crate::defaults`]).
    pub fn load(path: &Path) -> Result<Self> {
        let c = defaults::read(path)?;
        let mut t: Testbed = parse_typed(&c.text, &c.origin)?;
        t.validate(&c.origin)?;
        t.origin = c.origin;
        Ok(t)
    }

    fn validate(&self, p: &Path) -> Result<()> {
        in_ranges(p, &self.body_ranges())?;
        let i = &self.insoles;
        if i.sensors.len() != 4 {
            return Err(Error::in_field(
                p,
                "insoles.sensors",
                format!(
                    "{} sensors; the Wearable Walker has 4 per sole",
                    i.sensors.len()
                ),
            ));
        }
        let f = f64::from;
        in_ranges(
            p,
            &[
                ("insoles.max_force_n", i.max_force_n, 1.0, 1e5),
                (
                    "insoles.contact_on_n",
                    i.contact_on_n,
                    0.0,
                    i.max_force_n * 4.0,
                ),
                (
                    "insoles.contact_off_n",
                    i.contact_off_n,
                    0.0,
                    i.contact_on_n,
                ),
                (
                    "cuffs.load_cells_per_cuff",
                    f(self.cuffs.load_cells_per_cuff),
                    1.0,
                    16.0,
                ),
                ("cuffs.thigh_position", self.cuffs.thigh_position, 0.05, 1.0),
                ("cuffs.shin_position", self.cuffs.shin_position, 0.05, 1.0),
                ("rates.log_hz", f(self.rates.log_hz), 1.0, 10_000.0),
                ("rates.control_hz", f(self.rates.control_hz), 100.0, 5000.0),
            ],
        )?;
        if !self.rates.control_hz.is_multiple_of(self.rates.log_hz) {
            return Err(Error::in_field(
                p,
                "rates.control_hz",
                "must be a multiple of rates.log_hz",
            ));
        }
        crate::format::yaml::in_range(
            p,
            "safety.watchdog_ms",
            f(self.safety.watchdog_ms),
            1.0,
            10_000.0,
        )?;
        if let Some((k, _)) = self.device.iter().find(|(_, v)| !v.is_object()) {
            return Err(Error::in_field(
                p,
                format!("device.{k}"),
                "a transport's section is a mapping",
            ));
        }
        Ok(())
    }

    /// The links', joints' and actuation's numbers with their ranges.
    fn body_ranges(&self) -> Vec<Range> {
        let mut out: Vec<Range> = Vec::new();
        for (name, l) in [
            ("foot", self.links.foot),
            ("shank", self.links.shank),
            ("thigh", self.links.thigh),
            ("pelvis", self.links.pelvis),
        ] {
            let key = |f: &str| format!("links.{name}.{f}");
            out.push((key("length_mm"), l.length_mm, 10.0, 1500.0));
            out.push((key("mass_kg"), l.mass_kg, 0.0, 50.0));
            out.push((key("com_fraction"), l.com_fraction, 0.0, 1.0));
        }
        for (name, j) in [
            ("hip", self.joints.hip),
            ("knee", self.joints.knee),
            ("ankle", self.joints.ankle),
        ] {
            let key = |f: &str| format!("joints.{name}.{f}");
            out.push((key("min_deg"), j.min_deg, -180.0, 180.0));
            out.push((key("max_deg"), j.max_deg, j.min_deg + 1.0, 180.0));
        }
        let a = &self.actuation;
        out.extend([
            (
                "actuation.transmission_ratio".into(),
                a.transmission_ratio,
                1.0,
                1000.0,
            ),
            (
                "actuation.rotor_inertia_kgm2".into(),
                a.rotor_inertia_kgm2,
                0.0,
                0.01,
            ),
            (
                "actuation.torque_limit_nm".into(),
                a.torque_limit_nm,
                0.1,
                500.0,
            ),
            (
                "actuation.torque_rate_limit_nm_per_s".into(),
                a.torque_rate_limit_nm_per_s,
                1.0,
                1e6,
            ),
        ]);
        if let Some(v) = a.max_joint_speed_deg_s {
            out.push(("actuation.max_joint_speed_deg_s".into(), v, 1.0, 10_000.0));
        }
        out
    }

    /// The `device.<scheme>` section, read as its transport's type `T`
    /// (which rejects unknown keys); `None` when the testbed has none.
    pub fn device_section<T: serde::de::DeserializeOwned>(
        &self,
        scheme: &str,
    ) -> Result<Option<T>> {
        let Some(v) = self.device.get(scheme) else {
            return Ok(None);
        };
        serde_json::from_value(v.clone())
            .map(Some)
            .map_err(|e| Error::in_field(&self.origin, format!("device.{scheme}"), e.to_string()))
    }
}

/// The virtual population.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Population {
    /// Number of subjects.
    pub subjects: u32,
    /// Mean stature, m.
    pub height_mean_m: f64,
    /// Stature standard deviation, m.
    pub height_sd_m: f64,
    /// Trochanteric height over stature.
    pub leg_length_ratio: f64,
    /// Mean body-mass index, kg/m².
    pub bmi_mean: f64,
    /// Body-mass index standard deviation.
    pub bmi_sd: f64,
    /// Personal joint-angle offsets, sd in deg.
    pub offset_sd_deg: f64,
    /// Personal range-of-motion scale, sd.
    pub amplitude_sd: f64,
    /// Left/right amplitude difference, sd.
    pub asymmetry_sd: f64,
    /// Personal cadence scale, sd.
    pub cadence_sd: f64,
    /// Stride-to-stride duration coefficient of variation.
    pub stride_cv: f64,
    /// Stride-to-stride amplitude coefficient of variation.
    pub stride_amplitude_cv: f64,
    /// Stride-to-stride spread of each foot's contact and lift-off times
    /// around the instants the joint kinematics imply, sd in s: where the
    /// foot meets the ground varies with foot clearance and step length,
    /// and the insole sees it late or early by tens of milliseconds, so the
    /// angles do not fix the contact exactly.
    pub contact_timing_sd_s: f64,
    /// A lag common to every contact and lift-off, sd in s, varying slowly
    /// (AR(1) from stride to stride with correlation time
    /// `contact_shift_tau_s`, blended across each stride): it moves each weight
    /// transfer as a whole against the angles without changing its
    /// duration. What decides when a foot meets the ground but is not in
    /// the six sagittal angles (pelvis height and tilt, foot placement)
    /// wanders over a few strides.
    pub contact_shift_sd_s: f64,
    /// Correlation time of that lag, s.
    pub contact_shift_tau_s: f64,
}

/// Sensor imperfections of the simulated device.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorNoise {
    /// Joint-angle white noise sd, deg: what differs from one sample to the
    /// next (encoder quantization, electrical noise).
    pub angle_noise_deg: f64,
    /// Slowly varying joint-angle error, stationary sd in deg: transmission
    /// play and the cuffs' give, which move the exoskeleton's joint against
    /// the wearer's over tens of milliseconds rather than per sample.
    pub angle_play_deg: f64,
    /// Correlation time of that error, s (an Ornstein–Uhlenbeck process).
    pub angle_play_tau_s: f64,
    /// Joint-angle offset that differs from trial to trial, sd in deg: the
    /// cuffs and straps sit a little differently on the wearer each time
    /// they are tightened, so the exoskeleton's joint reads the wearer's
    /// with a new constant offset per trial (0 when absent).
    #[serde(default)]
    pub trial_offset_deg: f64,
    /// FSR noise sd, N.
    pub fsr_noise_n: f64,
    /// FSR baseline random-walk intensity, N/√s.
    pub fsr_drift_n_per_sqrt_s: f64,
    /// Time constant with which the baseline returns to zero, s: the drift
    /// is an Ornstein–Uhlenbeck process with stationary sd
    /// intensity·√(τ/2). A pure random walk (τ → ∞) drifts a sole's four
    /// sensors past the contact release threshold within minutes, and one
    /// foot then never lifts off.
    pub fsr_drift_tau_s: f64,
    /// FSR gain spread, sd.
    pub fsr_gain_sd: f64,
    /// Fraction of the sole's load the four FSRs register: four discs under
    /// heel, metatarsal heads and hallux cover a small part of the sole, so
    /// a foot's readings pass the contact threshold some way into its
    /// loading and fall below it before its toe off.
    pub fsr_coverage: f64,
    /// Probability that a sensor misses a stance (reads nothing for all of
    /// it): a disc a centimetre or two across under a foot whose pressure
    /// pattern moves from step to step, and a missed heel or toe makes the
    /// insole see the foot land late or lift early.
    pub fsr_missed_contact_prob: f64,
    /// Probability of a false reading during a swing.
    pub fsr_spurious_prob: f64,
    /// Load-cell noise sd, N.
    pub load_cell_noise_n: f64,
    /// Torque-sensor noise sd, N.m.
    pub torque_noise_nm: f64,
}

/// The human side of the coupling.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Human {
    /// Hip joint stiffness about the intended trajectory, N.m/rad.
    pub hip_stiffness_nm_per_rad: f64,
    /// Knee joint stiffness, N.m/rad.
    pub knee_stiffness_nm_per_rad: f64,
    /// Hip joint damping, N.m.s/rad.
    pub hip_damping_nms_per_rad: f64,
    /// Knee joint damping, N.m.s/rad.
    pub knee_damping_nms_per_rad: f64,
    /// Cuff (strap and soft tissue) stiffness, N/m.
    pub cuff_stiffness_n_per_m: f64,
    /// Cuff damping, N.s/m.
    pub cuff_damping_ns_per_m: f64,
}

/// The simulated exoskeleton's departures from the controller's model.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExoTruth {
    /// True link masses vary around the model's by this relative sd.
    pub mass_error_sd: f64,
    /// Joint viscous friction, N.m.s/rad.
    pub viscous_friction_nms_per_rad: f64,
    /// Joint Coulomb friction, N.m.
    pub coulomb_friction_nm: f64,
    /// Torque-loop bandwidth, Hz.
    pub actuator_bandwidth_hz: f64,
}

/// The simulated device (`testbeds/wearable_walker_sim.yaml`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimTestbed {
    /// The device testbed file, relative to this file.
    pub testbed: PathBuf,
    /// Seed of everything random.
    pub seed: u64,
    /// The virtual population.
    pub population: Population,
    /// Sensor imperfections.
    pub sensors: SensorNoise,
    /// Human joint and cuff impedance.
    pub human: Human,
    /// Exoskeleton truth vs model.
    pub exo: ExoTruth,
}

impl SimTestbed {
    /// Loads and validates a simulated testbed and the device it names.
    /// The device testbed is named relative to this file, and resolves as
    /// this file did (a built-in default names a built-in neighbour).
    pub fn load(path: &Path) -> Result<(Self, Testbed)> {
        let c = defaults::read(path)?;
        let s: SimTestbed = parse_typed(&c.text, &c.origin)?;
        s.validate(&c.origin)?;
        let t = Testbed::load(&defaults::beside(&c.origin, Path::new(&s.testbed)))?;
        Ok((s, t))
    }

    fn validate(&self, p: &Path) -> Result<()> {
        let (q, s, h, e) = (&self.population, &self.sensors, &self.human, &self.exo);
        in_ranges(
            p,
            &[
                ("population.subjects", f64::from(q.subjects), 1.0, 1000.0),
                ("population.height_mean_m", q.height_mean_m, 1.2, 2.2),
                ("population.height_sd_m", q.height_sd_m, 0.0, 0.2),
                ("population.leg_length_ratio", q.leg_length_ratio, 0.4, 0.6),
                ("population.bmi_mean", q.bmi_mean, 15.0, 40.0),
                ("population.bmi_sd", q.bmi_sd, 0.0, 8.0),
                ("population.offset_sd_deg", q.offset_sd_deg, 0.0, 10.0),
                ("population.amplitude_sd", q.amplitude_sd, 0.0, 0.3),
                ("population.asymmetry_sd", q.asymmetry_sd, 0.0, 0.2),
                ("population.cadence_sd", q.cadence_sd, 0.0, 0.2),
                ("population.stride_cv", q.stride_cv, 0.0, 0.2),
                (
                    "population.stride_amplitude_cv",
                    q.stride_amplitude_cv,
                    0.0,
                    0.2,
                ),
                (
                    "population.contact_timing_sd_s",
                    q.contact_timing_sd_s,
                    0.0,
                    0.2,
                ),
                (
                    "population.contact_shift_sd_s",
                    q.contact_shift_sd_s,
                    0.0,
                    0.2,
                ),
                (
                    "population.contact_shift_tau_s",
                    q.contact_shift_tau_s,
                    0.0,
                    60.0,
                ),
                ("sensors.angle_noise_deg", s.angle_noise_deg, 0.0, 10.0),
                ("sensors.angle_play_deg", s.angle_play_deg, 0.0, 10.0),
                ("sensors.angle_play_tau_s", s.angle_play_tau_s, 0.0, 10.0),
                ("sensors.trial_offset_deg", s.trial_offset_deg, 0.0, 20.0),
                ("sensors.fsr_noise_n", s.fsr_noise_n, 0.0, 100.0),
                (
                    "sensors.fsr_drift_n_per_sqrt_s",
                    s.fsr_drift_n_per_sqrt_s,
                    0.0,
                    50.0,
                ),
                ("sensors.fsr_drift_tau_s", s.fsr_drift_tau_s, 0.0, 3600.0),
                ("sensors.fsr_gain_sd", s.fsr_gain_sd, 0.0, 0.5),
                ("sensors.fsr_coverage", s.fsr_coverage, 0.0, 1.0),
                (
                    "sensors.fsr_missed_contact_prob",
                    s.fsr_missed_contact_prob,
                    0.0,
                    1.0,
                ),
                ("sensors.fsr_spurious_prob", s.fsr_spurious_prob, 0.0, 1.0),
                ("sensors.load_cell_noise_n", s.load_cell_noise_n, 0.0, 50.0),
                ("sensors.torque_noise_nm", s.torque_noise_nm, 0.0, 5.0),
                (
                    "human.hip_stiffness_nm_per_rad",
                    h.hip_stiffness_nm_per_rad,
                    1.0,
                    5000.0,
                ),
                (
                    "human.knee_stiffness_nm_per_rad",
                    h.knee_stiffness_nm_per_rad,
                    1.0,
                    5000.0,
                ),
                (
                    "human.hip_damping_nms_per_rad",
                    h.hip_damping_nms_per_rad,
                    0.0,
                    200.0,
                ),
                (
                    "human.knee_damping_nms_per_rad",
                    h.knee_damping_nms_per_rad,
                    0.0,
                    200.0,
                ),
                (
                    "human.cuff_stiffness_n_per_m",
                    h.cuff_stiffness_n_per_m,
                    10.0,
                    1e6,
                ),
                (
                    "human.cuff_damping_ns_per_m",
                    h.cuff_damping_ns_per_m,
                    0.0,
                    1e4,
                ),
                ("exo.mass_error_sd", e.mass_error_sd, 0.0, 0.5),
                (
                    "exo.viscous_friction_nms_per_rad",
                    e.viscous_friction_nms_per_rad,
                    0.0,
                    50.0,
                ),
                ("exo.coulomb_friction_nm", e.coulomb_friction_nm, 0.0, 20.0),
                (
                    "exo.actuator_bandwidth_hz",
                    e.actuator_bandwidth_hz,
                    1.0,
                    1000.0,
                ),
            ],
        )
    }
}

/// A field, its value and its inclusive range.
type Range = (String, f64, f64, f64);

/// Each value in its range, in order: the first outside is the error.
fn in_ranges<K: AsRef<str>>(p: &Path, ranges: &[(K, f64, f64, f64)]) -> Result<()> {
    ranges
        .iter()
        .try_for_each(|(k, v, lo, hi)| crate::format::yaml::in_range(p, k.as_ref(), *v, *lo, *hi))
}
