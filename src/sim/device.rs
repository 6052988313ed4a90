//! The simulated Wearable Walker behind the [`Device`] trait: a virtual
//! subject walks inside the exoskeleton and the controller's torques act on
//! both.
//!
//! **Coupling model.** The subject follows an intended trajectory (the
//! [`Walker`]) through finite joint impedance. The exoskeleton's true
//! dynamics — its own link masses (the controller's model is off by
//! `exo.mass_error_sd`), gravity, inertia, reflected rotor inertia and joint
//! friction, with the weight split between the LGF and RGF chains as the true
//! foot loading splits it — minus the torque the actuators deliver (the
//! command through a first-order torque loop of `exo.actuator_bandwidth_hz`)
//! is the residual the subject carries:
//!
//! - r = τ_true − τ_delivered on each hip and knee;
//! - the subject's joint deflects from the intended angle by δ with
//!   K·δ + B·δ̇ = −r (human joint stiffness K and damping B, `human.*`), so an
//!   assisted gait differs from the unassisted one;
//! - the residual reaches the exoskeleton through the cuffs: the shin cuff
//!   force F_s = r_knee / d_s (d_s the cuff's distance from the knee), the thigh
//!   cuff force F_t = (r_hip − F_s·(L_t·cos κ + d_s)) / d_t; each cuff is a
//!   spring–damper (`human.cuff_*`), so its measured force lags the required
//!   one by the cuff's time constant b/k.
//!
//! An abrupt switch between LGF and RGF is a step in τ_delivered, hence a
//! step in r: a transient in cuff force and joint deflection. A smooth
//! controller gives none. With no assistance (the calibration condition) the
//! subject carries the whole exoskeleton: residuals of several N.m and cuff
//! forces of tens of newtons.
//!
//! Sensors: joint angles and velocities with white noise, the FSR model of
//! [`Insoles`], cuff load cells (force perpendicular to the segment in
//! `force_x`) and torque sensors with white noise.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::protocol::SpeedProfile;
use crate::config::testbed::{SensorNoise, SimTestbed, Testbed};
use crate::control::ACTUATED_JOINTS;
use crate::device::{Command, Device, Mode, SensorFrame, ACTUATED, STATUS_AT_LIMIT};
use crate::error::Result;
use crate::model::exo::idx;
use crate::model::{ExoModel, Grounded, JointVec};
use crate::sim::insoles::Insoles;
use crate::sim::subject::{normal, Subject};
use crate::sim::walker::{HumanSample, Walker};

/// Largest deflection of a wearer's joint from its intended angle, rad (20°).
const MAX_DEFLECTION: f64 = 0.35;

/// What the simulator knows and a real device would not.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// The intended motion and true loading.
    pub human: HumanSample,
    /// Residual torque the subject carries, N.m, actuated joints.
    pub residual: [f64; ACTUATED],
    /// Deflection of the subject's joints from the intended angles, rad.
    pub deflection: [f64; ACTUATED],
    /// Belt or walking speed, m/s.
    pub speed: f64,
}

/// The simulated device.
#[derive(Debug, Clone)]
pub struct SimDevice {
    dt: f64,
    t: f64,
    seq: u64,
    profile: SpeedProfile,
    walker: Walker,
    insoles: Insoles,
    truth_model: ExoModel,
    noise: SensorNoise,
    viscous: f64,
    coulomb: f64,
    bandwidth: f64,
    thigh_len: f64,
    d_thigh: f64,
    d_shin: f64,
    ranges: [(f64, f64); 6],
    rng: ChaCha8Rng,
    /// Wearer stiffness, damping and limb-plus-exoskeleton inertia (hip, knee).
    stiffness: [f64; 2],
    damping: [f64; 2],
    inertia: [f64; 2],
    /// The exoskeleton's own inertia about hip and knee, kg m².
    exo_inertia: [f64; 2],
    delta: [f64; ACTUATED],
    delta_rate: [f64; ACTUATED],
    tau_act: [f64; ACTUATED],
    cuff: [f64; 4],
    /// Cuff time constant b/k, s.
    cuff_tau: f64,
    cmd: [f64; ACTUATED],
    /// The slowly varying part of each joint-angle error, rad.
    play: [f64; 6],
    /// This trial's constant offset of the exoskeleton's joints against
    /// the wearer's, rad.
    mount: [f64; 6],
    frame: SensorFrame,
    fresh: bool,
    truth: Truth,
}

/// The wearer's own leg inertia about the hip and about the knee, extended
/// leg, kg m², from Winter's anthropometric tables (2009, table 4.1): thigh
/// 10.0 % of body mass, length 0.245 H, centre of mass 0.433 L from the hip,
/// radius of gyration 0.323 L; shank 4.65 %, 0.246 H, 0.433 L, 0.302 L; foot
/// 1.45 %, treated as a point at the ankle.
pub fn limb_inertia(s: &Subject) -> (f64, f64) {
    let (m, h) = (s.mass_kg, s.height_m);
    let seg = |mass: f64, len: f64, com: f64, rog: f64, from: f64| {
        let d = from + com * len;
        mass * ((rog * len).powi(2) + d * d)
    };
    let (lt, ls) = (0.245 * h, 0.246 * h);
    let hip = seg(0.100 * m, lt, 0.433, 0.323, 0.0)
        + seg(0.0465 * m, ls, 0.433, 0.302, lt)
        + 0.0145 * m * (lt + ls).powi(2);
    let knee = seg(0.0465 * m, ls, 0.433, 0.302, 0.0) + 0.0145 * m * ls * ls;
    (hip, knee)
}

impl SimDevice {
    /// Subject `subject` (from 1) of the simulated testbed's cohort walking
    /// on a treadmill at `speed_kmh` for `seconds` (plus a second), ticked
    /// every `dt`: the device `device-sim` serves and `drive --sim` drives.
    pub fn walking(
        sim: &SimTestbed,
        testbed: &Testbed,
        subject: u32,
        speed_kmh: f64,
        seconds: f64,
        dt: f64,
    ) -> Result<Self> {
        let who = crate::sim::subject::cohort(
            &sim.population,
            sim.seed,
            subject.max(1),
            sim.sensors.fsr_gain_sd,
        )
        .pop()
        .ok_or_else(|| crate::error::Error::Usage("no virtual subject".into()))?;
        let profile = SpeedProfile::treadmill(&[speed_kmh], seconds + 1.0, 2.0);
        Ok(SimDevice::new(sim, testbed, &who, profile, dt, 1))
    }

    /// A device with `subject` walking `profile`, stepped every `dt` seconds.
    /// `stream` separates the random streams of a subject's trials.
    pub fn new(
        sim: &SimTestbed,
        testbed: &Testbed,
        subject: &Subject,
        profile: SpeedProfile,
        dt: f64,
        stream: u64,
    ) -> Self {
        let mut rng =
            ChaCha8Rng::seed_from_u64(subject.seed ^ stream.wrapping_mul(0xD6E8_FEB8_6659_FD93));
        let sd = sim.exo.mass_error_sd;
        let factors = [(); 4].map(|_| normal(&mut rng, 1.0, sd).max(0.5));
        let model = ExoModel::from_testbed(testbed).with_mass_factors(factors);
        let truth_model = model;
        let insoles = Insoles::new(
            subject.fsr_gain,
            sim.sensors,
            testbed.insoles.max_force_n,
            subject.seed ^ stream.wrapping_mul(0x9FB2_1C65_1E98_DF25),
        );
        let mut dev = SimDevice {
            dt,
            t: 0.0,
            seq: 0,
            profile,
            walker: Walker::new(subject, &sim.population, stream),
            insoles,
            truth_model,
            noise: sim.sensors,
            viscous: sim.exo.viscous_friction_nms_per_rad,
            coulomb: sim.exo.coulomb_friction_nm,
            bandwidth: sim.exo.actuator_bandwidth_hz,
            thigh_len: testbed.links.thigh.length_m(),
            d_thigh: testbed.links.thigh.length_m() * testbed.cuffs.thigh_position,
            d_shin: testbed.links.shank.length_m() * testbed.cuffs.shin_position,
            ranges: testbed.joint_ranges_rad(),
            rng,
            stiffness: [
                sim.human.hip_stiffness_nm_per_rad,
                sim.human.knee_stiffness_nm_per_rad,
            ],
            damping: [
                sim.human.hip_damping_nms_per_rad,
                sim.human.knee_damping_nms_per_rad,
            ],
            inertia: [0.0; 2],
            exo_inertia: [0.0; 2],
            delta: [0.0; ACTUATED],
            delta_rate: [0.0; ACTUATED],
            tau_act: [0.0; ACTUATED],
            cuff: [0.0; 4],
            cuff_tau: sim.human.cuff_damping_ns_per_m / sim.human.cuff_stiffness_n_per_m,
            cmd: [0.0; ACTUATED],
            play: [0.0; 6],
            mount: {
                // Its own stream, so that the other draws of a trial stay as they were.
                let mut r = ChaCha8Rng::seed_from_u64(
                    subject.seed ^ stream.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0x006D_6F75_6E74,
                );
                let sd = sim.sensors.trial_offset_deg.to_radians();
                [(); 6].map(|_| normal(&mut r, 0.0, sd))
            },
            frame: SensorFrame::default(),
            fresh: false,
            truth: Truth {
                human: HumanSample {
                    q: JointVec::zeros(),
                    qd: JointVec::zeros(),
                    qdd: JointVec::zeros(),
                    contact: [true; 2],
                    stance_progress: [None; 2],
                    grf: [0.0; 2],
                    left_share: 0.5,
                    cycle_phase: [0.0; 2],
                },
                residual: [0.0; ACTUATED],
                deflection: [0.0; ACTUATED],
                speed: 0.0,
            },
        };
        // Diagonal inertia of the exoskeleton about the swing hip and knee,
        // upright: the unit-acceleration response of the model.
        let z = JointVec::zeros();
        for (k, j) in [idx::R_HIP, idx::R_KNEE].into_iter().enumerate() {
            let mut e = JointVec::zeros();
            e[j] = 1.0;
            let tau = model.inverse_dynamics(Grounded::Left, &z, &z, &e)
                - model.gravity(Grounded::Left, &z);
            dev.exo_inertia[k] = tau[j];
        }
        let (hip, knee) = limb_inertia(subject);
        dev.inertia = [hip + dev.exo_inertia[0], knee + dev.exo_inertia[1]];
        dev.advance(0.0);
        dev
    }

    /// What the simulator knows at the current frame.
    pub fn truth(&self) -> &Truth {
        &self.truth
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The trial's duration, s.
    pub fn duration(&self) -> f64 {
        self.profile.duration()
    }

    fn advance(&mut self, dt: f64) {
        self.t += dt;
        let v = self.profile.speed(self.t);
        let h = self.walker.step(dt, v);
        // The subject's actual motion: intended plus deflection.
        let mut q = h.q;
        let mut qd = h.qd;
        for (k, &j) in ACTUATED_JOINTS.iter().enumerate() {
            q[j] += self.delta[k];
            qd[j] += self.delta_rate[k];
        }
        let l = self
            .truth_model
            .compensation(Grounded::Left, &q, &qd, &h.qdd);
        let r = self
            .truth_model
            .compensation(Grounded::Right, &q, &qd, &h.qdd);
        let w = h.left_share;
        let a_act = 1.0 - (-std::f64::consts::TAU * self.bandwidth * dt).exp();
        let mut residual = [0.0; ACTUATED];
        for (k, &j) in ACTUATED_JOINTS.iter().enumerate() {
            let friction = self.viscous * qd[j] + self.coulomb * (qd[j] / 0.05).tanh();
            let needed = w * l[j] + (1.0 - w) * r[j] + friction;
            self.tau_act[k] += a_act * (self.cmd[k] - self.tau_act[k]);
            residual[k] = needed - self.tau_act[k];
        }
        // Wearer's joint deflection: (I_h + I_exo) δ̈ + B δ̇ + K δ = −r, semi-implicit Euler.
        let mut interaction = [0.0; ACTUATED];
        for k in 0..ACTUATED {
            let kk = self.stiffness[k % 2];
            let bb = self.damping[k % 2];
            let inertia = self.inertia[k % 2];
            let acc = (-residual[k] - bb * self.delta_rate[k] - kk * self.delta[k]) / inertia;
            self.delta_rate[k] += acc * dt;
            // The wearer does not let a joint be pushed more than 20° off course.
            self.delta[k] =
                (self.delta[k] + self.delta_rate[k] * dt).clamp(-MAX_DEFLECTION, MAX_DEFLECTION);
            // What the wearer applies to the exoskeleton: the residual plus the
            // exoskeleton's share of accelerating the deflection.
            interaction[k] = residual[k] + self.exo_inertia[k % 2] * acc;
        }
        // Cuff forces: shin then thigh per side; cuff order l_thigh, l_shin, r_thigh, r_shin.
        let a_cuff = 1.0 - (-dt / self.cuff_tau).exp();
        for side in 0..2 {
            let (hip, knee) = (interaction[2 * side], interaction[2 * side + 1]);
            let knee_angle = q[if side == 0 { idx::L_KNEE } else { idx::R_KNEE }];
            let f_shin = knee / self.d_shin;
            let f_thigh =
                (hip - f_shin * (self.thigh_len * knee_angle.cos() + self.d_shin)) / self.d_thigh;
            for (c, f) in [(2 * side, f_thigh), (2 * side + 1, f_shin)] {
                self.cuff[c] += a_cuff * (f - self.cuff[c]);
            }
        }
        let fsr = self.insoles.step(&h, dt);
        let n = self.noise;
        let mut frame = SensorFrame {
            seq: self.seq,
            time: self.t,
            fsr,
            ..SensorFrame::default()
        };
        let mut status = 0;
        // Exact discretization of the Ornstein–Uhlenbeck play, so its sd
        // does not depend on the step.
        let keep = (-dt / n.angle_play_tau_s.max(1e-6)).exp();
        let kick = n.angle_play_deg.to_radians() * (1.0 - keep * keep).sqrt();
        for j in 0..6 {
            self.play[j] = self.play[j] * keep + normal(&mut self.rng, 0.0, kick);
            frame.q[j] = q[j]
                + self.mount[j]
                + self.play[j]
                + normal(&mut self.rng, 0.0, n.angle_noise_deg.to_radians());
            // Velocities come filtered from the encoders: a quarter of the angle noise, per second.
            frame.qd[j] = qd[j] + normal(&mut self.rng, 0.0, 0.25 * n.angle_noise_deg.to_radians());
            if q[j] <= self.ranges[j].0 || q[j] >= self.ranges[j].1 {
                status |= STATUS_AT_LIMIT;
            }
        }
        for c in 0..4 {
            let mut wr = [0.0; 6];
            for (i, x) in wr.iter_mut().enumerate() {
                let sd = if i < 3 {
                    n.load_cell_noise_n
                } else {
                    n.load_cell_noise_n * 0.02
                };
                *x = normal(&mut self.rng, 0.0, sd);
            }
            wr[0] += self.cuff[c];
            frame.wrench[c] = wr;
        }
        for k in 0..ACTUATED {
            frame.torque[k] = self.tau_act[k] + normal(&mut self.rng, 0.0, n.torque_noise_nm);
        }
        frame.status = status;
        self.seq += 1;
        self.frame = frame;
        self.fresh = true;
        self.truth = Truth {
            human: h,
            residual,
            deflection: self.delta,
            speed: v,
        };
    }
}

impl Device for SimDevice {
    fn read(&mut self) -> Result<Option<SensorFrame>> {
        if !self.fresh || self.finished() {
            return Ok(None);
        }
        self.fresh = false;
        Ok(Some(self.frame))
    }

    fn write(&mut self, cmd: &Command) -> Result<()> {
        self.cmd = match cmd.mode {
            Mode::Torque => cmd.torque,
            // The simulated device has no controller of its own; the served
            // device-sim runs one in front of it (`sim::onboard`).
            Mode::Off | Mode::Onboard => [0.0; ACTUATED],
        };
        self.advance(self.dt);
        Ok(())
    }

    fn finished(&self) -> bool {
        self.t > self.profile.duration() + 1e-9
    }
}
