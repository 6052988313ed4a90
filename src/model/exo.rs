//! Sagittal rigid-body model of the Wearable Walker and its gravity and
//! inertia compensation, by recursive Newton–Euler on a planar tree.
//!
//! The chain is rooted at the grounded foot: LGF (left foot grounded) or RGF
//! (right foot grounded). From the root: stance shank, stance thigh, pelvis
//! frame; the swing thigh hangs from the hip, then the swing shank and foot.
//! The grounded foot does not move and carries no dynamics.
//!
//! Coordinates: x forward, y up, angles counter-clockwise from +x. Joint
//! angles are the standardized ones in radians (hip and knee flexion,
//! ankle dorsiflexion positive), in the order of
//! [`crate::names::JOINT_ANGLE_COLUMNS`]: l_hip, l_knee, l_ankle, r_hip,
//! r_knee, r_ankle. With the stance foot flat, link directions are
//! (β absolute, from the joint towards the next one):
//!
//! | link | β | joint sign s |
//! |---|---|---|
//! | stance shank (ankle → knee) | π/2 − α_s | −1 |
//! | stance thigh (knee → hip) | β_shank + κ_s | +1 |
//! | pelvis (hip → back pack) | β_thigh − h_s | −1 |
//! | swing thigh (hip → knee) | β_pelvis − π + h_w | +1 |
//! | swing shank (knee → ankle) | β_thigh,w − κ_w | −1 |
//! | swing foot (ankle → sole) | β_shank,w + α_w | +1 |
//!
//! so that upright standing (all angles 0) stacks every link vertically. A
//! joint torque τ = s · n, where n is the moment the parent link exerts on
//! the child about the joint; τ·q̇ is the power the actuator delivers.
//! Each link's inertia about its centre of mass is the slender-rod value
//! m L²/12; the motors' rotor inertia reflected through the transmission is
//! added on the actuated joints.
//!
//! **Walking.** During gait the stance foot is not flat (heel rocker after
//! heel strike, forefoot rocker at push-off) and the pelvis frame, strapped
//! to the wearer's trunk, stays about upright. [`ExoModel::compensation`]
//! therefore takes the stance shank's orientation from the pelvis and the
//! stance hip and knee (α_s = κ_s − h_s for an upright pelvis) instead of
//! from the passive ankle's encoder, then runs the same Newton–Euler pass.
//! [`ExoModel::inverse_dynamics`] is the plain chain with the foot flat.
//!
//! Everything is fixed-size (nalgebra `Vector2`, `SVector<f64, 6>`): no
//! allocation, so the driver may call it in its tick.

use nalgebra::{SVector, Vector2};

use crate::config::testbed::{LinkSpec, Testbed};

/// Six joint values in standardized order: l_hip, l_knee, l_ankle, r_hip, r_knee, r_ankle.
pub type JointVec = SVector<f64, 6>;

/// Index of each joint in a [`JointVec`].
pub mod idx {
    /// Left hip.
    pub const L_HIP: usize = 0;
    /// Left knee.
    pub const L_KNEE: usize = 1;
    /// Left ankle.
    pub const L_ANKLE: usize = 2;
    /// Right hip.
    pub const R_HIP: usize = 3;
    /// Right knee.
    pub const R_KNEE: usize = 4;
    /// Right ankle.
    pub const R_ANKLE: usize = 5;
}

/// Gravitational acceleration, m/s².
pub const G: f64 = 9.81;

/// Which foot roots the chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Grounded {
    /// LGF: the left foot is on the ground.
    Left,
    /// RGF: the right foot is on the ground.
    Right,
}

/// Mass properties of one link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkParams {
    /// Length, m.
    pub length: f64,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass from the joint nearer the foot, fraction of the length.
    pub com: f64,
}

impl LinkParams {
    fn from_spec(s: &LinkSpec) -> Self {
        LinkParams {
            length: s.length_m(),
            mass: s.mass_kg,
            com: s.com_fraction,
        }
    }
    fn inertia(&self) -> f64 {
        self.mass * self.length * self.length / 12.0
    }
}

/// The exoskeleton's mass model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExoModel {
    /// a1/m1.
    pub foot: LinkParams,
    /// a2/m2.
    pub shank: LinkParams,
    /// a3/m3.
    pub thigh: LinkParams,
    /// a4/m4.
    pub pelvis: LinkParams,
    /// Rotor inertia reflected at each actuated joint, kg m².
    pub reflected_inertia: f64,
}

/// Where a link attaches to its parent.
#[derive(Clone, Copy)]
enum Attach {
    Root,
    ParentDistal,
    ParentProximal,
}

/// Static description of one link of the tree.
#[derive(Clone, Copy)]
struct Node {
    parent: usize,
    attach: Attach,
    offset: f64,
    sign: f64,
}

const ROOT: usize = usize::MAX;
/// The tree, in chain order: stance shank, stance thigh, pelvis, swing thigh, swing shank, swing foot.
const TREE: [Node; 6] = [
    Node {
        parent: ROOT,
        attach: Attach::Root,
        offset: std::f64::consts::FRAC_PI_2,
        sign: -1.0,
    },
    Node {
        parent: 0,
        attach: Attach::ParentDistal,
        offset: 0.0,
        sign: 1.0,
    },
    Node {
        parent: 1,
        attach: Attach::ParentDistal,
        offset: 0.0,
        sign: -1.0,
    },
    Node {
        parent: 2,
        attach: Attach::ParentProximal,
        offset: -std::f64::consts::PI,
        sign: 1.0,
    },
    Node {
        parent: 3,
        attach: Attach::ParentDistal,
        offset: 0.0,
        sign: -1.0,
    },
    Node {
        parent: 4,
        attach: Attach::ParentDistal,
        offset: 0.0,
        sign: 1.0,
    },
];

/// State of every link of the tree for one pose and motion.
#[derive(Debug, Clone, Copy, Default)]
pub struct ChainState {
    /// Absolute link angles β, rad.
    pub beta: [f64; 6],
    /// Angular velocities, rad/s.
    pub omega: [f64; 6],
    /// Angular accelerations, rad/s².
    pub alpha: [f64; 6],
    /// Proximal joint positions, m (stance ankle at (0, a1)).
    pub proximal: [Vector2<f64>; 6],
    /// Centres of mass, m.
    pub com: [Vector2<f64>; 6],
    /// Centre-of-mass velocities, m/s.
    pub com_vel: [Vector2<f64>; 6],
    /// Centre-of-mass accelerations, m/s².
    pub com_acc: [Vector2<f64>; 6],
    /// Distal joint positions, m.
    pub distal: [Vector2<f64>; 6],
}

fn perp(v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

fn cross(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

impl ExoModel {
    /// The model of a testbed.
    pub fn from_testbed(t: &Testbed) -> Self {
        ExoModel {
            foot: LinkParams::from_spec(&t.links.foot),
            shank: LinkParams::from_spec(&t.links.shank),
            thigh: LinkParams::from_spec(&t.links.thigh),
            pelvis: LinkParams::from_spec(&t.links.pelvis),
            reflected_inertia: t.actuation.reflected_inertia(),
        }
    }

    /// The same model with link masses scaled (foot, shank, thigh, pelvis).
    pub fn with_mass_factors(mut self, f: [f64; 4]) -> Self {
        self.foot.mass *= f[0];
        self.shank.mass *= f[1];
        self.thigh.mass *= f[2];
        self.pelvis.mass *= f[3];
        self
    }

    fn links(&self) -> [LinkParams; 6] {
        [
            self.shank,
            self.thigh,
            self.pelvis,
            self.thigh,
            self.shank,
            self.foot,
        ]
    }

    /// Joint indices of the tree's links for a grounded side: stance ankle,
    /// stance knee, stance hip, swing hip, swing knee, swing ankle.
    fn joint_of(ground: Grounded) -> [usize; 6] {
        use idx::*;
        match ground {
            Grounded::Left => [L_ANKLE, L_KNEE, L_HIP, R_HIP, R_KNEE, R_ANKLE],
            Grounded::Right => [R_ANKLE, R_KNEE, R_HIP, L_HIP, L_KNEE, L_ANKLE],
        }
    }

    /// Kinematics of every link (positions, velocities, accelerations).
    pub fn chain_state(
        &self,
        ground: Grounded,
        q: &JointVec,
        qd: &JointVec,
        qdd: &JointVec,
    ) -> ChainState {
        let links = self.links();
        let jmap = Self::joint_of(ground);
        let mut s = ChainState::default();
        let mut prox_vel = [Vector2::zeros(); 6];
        let mut prox_acc = [Vector2::zeros(); 6];
        let mut dist_vel = [Vector2::zeros(); 6];
        let mut dist_acc = [Vector2::zeros(); 6];
        for i in 0..6 {
            let n = TREE[i];
            let j = jmap[i];
            let (b0, w0, a0) = if n.parent == ROOT {
                (0.0, 0.0, 0.0)
            } else {
                (s.beta[n.parent], s.omega[n.parent], s.alpha[n.parent])
            };
            s.beta[i] = b0 + n.offset + n.sign * q[j];
            s.omega[i] = w0 + n.sign * qd[j];
            s.alpha[i] = a0 + n.sign * qdd[j];
            let (p, v, a) = match n.attach {
                Attach::Root => (
                    Vector2::new(0.0, self.foot.length),
                    Vector2::zeros(),
                    Vector2::zeros(),
                ),
                Attach::ParentDistal => {
                    (s.distal[n.parent], dist_vel[n.parent], dist_acc[n.parent])
                }
                Attach::ParentProximal => {
                    (s.proximal[n.parent], prox_vel[n.parent], prox_acc[n.parent])
                }
            };
            s.proximal[i] = p;
            prox_vel[i] = v;
            prox_acc[i] = a;
            let e = Vector2::new(s.beta[i].cos(), s.beta[i].sin());
            let l = links[i];
            let (w, al) = (s.omega[i], s.alpha[i]);
            let at = |r: Vector2<f64>| (v + w * perp(r), a + al * perp(r) - w * w * r);
            let rc = e * (l.com * l.length);
            let rd = e * l.length;
            s.com[i] = p + rc;
            (s.com_vel[i], s.com_acc[i]) = at(rc);
            s.distal[i] = p + rd;
            (dist_vel[i], dist_acc[i]) = at(rd);
        }
        s
    }

    /// Joint torques (all six, standardized order) that move the exoskeleton
    /// along (q, q̇, q̈) against gravity and inertia, with `ground` rooting the
    /// chain. Actuated joints include the reflected rotor inertia.
    pub fn inverse_dynamics(
        &self,
        ground: Grounded,
        q: &JointVec,
        qd: &JointVec,
        qdd: &JointVec,
    ) -> JointVec {
        let s = self.chain_state(ground, q, qd, qdd);
        let links = self.links();
        let jmap = Self::joint_of(ground);
        let g = Vector2::new(0.0, -G);
        let mut f = [Vector2::zeros(); 6];
        let mut n = [0.0; 6];
        for i in (0..6).rev() {
            let l = links[i];
            let inertial = l.mass * (s.com_acc[i] - g);
            f[i] += inertial;
            n[i] += l.inertia() * s.alpha[i] + cross(s.com[i] - s.proximal[i], inertial);
            let p = TREE[i].parent;
            if p != ROOT {
                let fi = f[i];
                f[p] += fi;
                n[p] += n[i] + cross(s.proximal[i] - s.proximal[p], fi);
            }
        }
        let mut tau = JointVec::zeros();
        for i in 0..6 {
            tau[jmap[i]] = TREE[i].sign * n[i];
        }
        for j in [idx::L_HIP, idx::L_KNEE, idx::R_HIP, idx::R_KNEE] {
            tau[j] += self.reflected_inertia * qdd[j];
        }
        tau
    }

    /// The stance ankle coordinate that keeps the pelvis frame upright, with
    /// its rate and acceleration substituted into (q, q̇, q̈).
    pub fn pelvis_upright(
        ground: Grounded,
        q: &JointVec,
        qd: &JointVec,
        qdd: &JointVec,
    ) -> (JointVec, JointVec, JointVec) {
        let [ankle, knee, hip, ..] = Self::joint_of(ground);
        let (mut q, mut qd, mut qdd) = (*q, *qd, *qdd);
        q[ankle] = q[knee] - q[hip];
        qd[ankle] = qd[knee] - qd[hip];
        qdd[ankle] = qdd[knee] - qdd[hip];
        (q, qd, qdd)
    }

    /// Compensation torques for walking: [`Self::inverse_dynamics`] with the
    /// pelvis frame upright and the stance foot free to roll.
    pub fn compensation(
        &self,
        ground: Grounded,
        q: &JointVec,
        qd: &JointVec,
        qdd: &JointVec,
    ) -> JointVec {
        let (q, qd, qdd) = Self::pelvis_upright(ground, q, qd, qdd);
        self.inverse_dynamics(ground, &q, &qd, &qdd)
    }

    /// Gravity compensation: the torques that hold pose `q` still.
    pub fn gravity(&self, ground: Grounded, q: &JointVec) -> JointVec {
        let z = JointVec::zeros();
        self.inverse_dynamics(ground, q, &z, &z)
    }

    /// Potential energy of the moving links, J (zero at ground level).
    pub fn potential_energy(&self, ground: Grounded, q: &JointVec) -> f64 {
        let z = JointVec::zeros();
        let s = self.chain_state(ground, q, &z, &z);
        self.links()
            .iter()
            .zip(&s.com)
            .map(|(l, c)| l.mass * G * c.y)
            .sum()
    }

    /// Kinetic energy of the moving links plus the reflected rotor inertia, J.
    pub fn kinetic_energy(&self, ground: Grounded, q: &JointVec, qd: &JointVec) -> f64 {
        let z = JointVec::zeros();
        let s = self.chain_state(ground, q, qd, &z);
        let links = self.links();
        let mut t: f64 = links
            .iter()
            .zip(s.com_vel.iter().zip(&s.omega))
            .map(|(l, (v, w))| 0.5 * l.mass * v.norm_squared() + 0.5 * l.inertia() * w * w)
            .sum();
        for j in [idx::L_HIP, idx::L_KNEE, idx::R_HIP, idx::R_KNEE] {
            t += 0.5 * self.reflected_inertia * qd[j] * qd[j];
        }
        t
    }

    /// Total mass of the links that move when `ground` is grounded, kg.
    pub fn moving_mass(&self) -> f64 {
        self.links().iter().map(|l| l.mass).sum()
    }
}

/// Swaps left and right joints: the mirror image of a pose.
pub fn mirror(q: &JointVec) -> JointVec {
    JointVec::from_column_slice(&[q[3], q[4], q[5], q[0], q[1], q[2]])
}
