use exobench::config::testbed::Testbed;
use exobench::model::exo::{idx, mirror, G};
use exobench::model::{ExoModel, Grounded, JointVec};
use std::path::PathBuf;

fn model() -> ExoModel {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds/wearable_walker.yaml");
    ExoModel::from_testbed(&Testbed::load(&p).unwrap())
}

fn deg(v: [f64; 6]) -> JointVec {
    JointVec::from_iterator(v.iter().map(|d| d.to_radians()))
}

/// Poses through a gait cycle: loading, mid stance, push-off, swing.
fn poses() -> Vec<JointVec> {
    vec![
        deg([0.0; 6]),
        deg([25.0, 15.0, -5.0, -10.0, 5.0, 10.0]),
        deg([5.0, 5.0, 10.0, 30.0, 60.0, -5.0]),
        deg([-10.0, 10.0, 12.0, 20.0, 45.0, -15.0]),
        deg([30.0, 60.0, -10.0, 0.0, 5.0, 0.0]),
    ]
}

fn fd_grad(f: impl Fn(&JointVec) -> f64, x: &JointVec, h: f64) -> JointVec {
    let mut g = JointVec::zeros();
    for i in 0..6 {
        let mut a = *x;
        let mut b = *x;
        a[i] += h;
        b[i] -= h;
        g[i] = (f(&a) - f(&b)) / (2.0 * h);
    }
    g
}

#[test]
fn upright_standing_needs_no_torque() {
    let m = model();
    let t = m.gravity(Grounded::Left, &JointVec::zeros());
    assert!(t.amax() < 1e-12, "{t}");
}

/// Static equilibrium: the compensation equals the gradient of the potential
/// energy (virtual work), an independent computation.
#[test]
fn gravity_compensation_balances_the_weight() {
    let m = model();
    for ground in [Grounded::Left, Grounded::Right] {
        for q in poses() {
            let tau = m.gravity(ground, &q);
            let dv = fd_grad(|x| m.potential_energy(ground, x), &q, 1e-6);
            assert!((tau - dv).amax() < 1e-6, "{ground:?} {q}: {tau} vs {dv}");
        }
    }
    // By hand: a horizontal swing leg (hip flexed 90°, knee and ankle 0; the
    // foot link, ankle to sole, continues the shank) with the rest upright:
    // the swing hip holds thigh, shank and foot.
    let q = deg([0.0, 0.0, 0.0, 90.0, 0.0, 0.0]);
    let t = m.gravity(Grounded::Left, &q);
    let (th, sh, ft) = (m.thigh, m.shank, m.foot);
    let arm = th.mass * th.length * (1.0 - th.com)
        + sh.mass * (th.length + sh.length * (1.0 - sh.com))
        + ft.mass * (th.length + sh.length + ft.length * ft.com);
    assert!(
        (t[idx::R_HIP] - G * arm).abs() < 1e-9,
        "{} vs {}",
        t[idx::R_HIP],
        G * arm
    );
}

/// Mirror symmetry: LGF on a pose equals RGF on the mirrored pose, with the
/// sides swapped.
#[test]
fn lgf_and_rgf_are_mirror_images() {
    let m = model();
    for q in poses() {
        let qd = deg([10.0, -20.0, 5.0, 40.0, 80.0, -30.0]);
        let qdd = deg([100.0, 50.0, -20.0, -200.0, 300.0, 10.0]);
        let l = m.inverse_dynamics(Grounded::Left, &q, &qd, &qdd);
        let r = m.inverse_dynamics(Grounded::Right, &mirror(&q), &mirror(&qd), &mirror(&qdd));
        assert!((l - mirror(&r)).amax() < 1e-12);
    }
}

/// Inertia and velocity terms against the Lagrangian equations of motion,
/// by finite differences of the energies:
/// τ = d/dt(∂T/∂q̇) − ∂T/∂q + ∂V/∂q.
#[test]
fn inverse_dynamics_matches_the_equations_of_motion() {
    let m = model();
    let h = 1e-5;
    for ground in [Grounded::Left, Grounded::Right] {
        for q in poses() {
            let qd = deg([30.0, -60.0, 20.0, 90.0, 150.0, -40.0]);
            let qdd = deg([300.0, 200.0, -100.0, -500.0, 800.0, 150.0]);
            let p =
                |q: &JointVec, qd: &JointVec| fd_grad(|v| m.kinetic_energy(ground, q, v), qd, 1e-4);
            let dpdt =
                (p(&(q + qd * h), &(qd + qdd * h)) - p(&(q - qd * h), &(qd - qdd * h))) / (2.0 * h);
            let dtdq = fd_grad(|x| m.kinetic_energy(ground, x, &qd), &q, 1e-6);
            let dvdq = fd_grad(|x| m.potential_energy(ground, x), &q, 1e-6);
            let want = dpdt - dtdq + dvdq;
            let got = m.inverse_dynamics(ground, &q, &qd, &qdd);
            assert!(
                (got - want).amax() < 1e-4 * (1.0 + want.amax()),
                "{ground:?}\n{got}\n{want}"
            );
        }
    }
}

#[test]
fn compensation_torques_are_of_plausible_size() {
    let m = model();
    // A loaded stance knee at 20° carries the exoskeleton above it: a few N.m.
    let t = m.gravity(Grounded::Left, &deg([20.0, 20.0, 10.0, 0.0, 10.0, 0.0]));
    assert!(
        t[idx::L_KNEE].abs() > 0.5 && t[idx::L_KNEE].abs() < 30.0,
        "{t}"
    );
    assert!(m.moving_mass() > 15.0 && m.moving_mass() < 17.0);
}
