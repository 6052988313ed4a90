use exobench::config::protocol::{BlendLaw, ControllerKind, ControllerParams};
use exobench::config::testbed::Testbed;
use exobench::control::Controller;
use exobench::device::SensorFrame;
use std::path::PathBuf;

fn testbed() -> Testbed {
    Testbed::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds/wearable_walker.yaml"))
        .unwrap()
}

fn pose() -> SensorFrame {
    let deg = [20.0f64, 15.0, 5.0, -5.0, 40.0, -5.0];
    SensorFrame {
        q: deg.map(|d| d.to_radians()),
        ..SensorFrame::default()
    }
}

fn run(c: &mut Controller, phases: &[f64]) -> Vec<f64> {
    phases
        .iter()
        .map(|&p| c.step(&pose(), p, 0.001).weight)
        .collect()
}

#[test]
fn fsm_switches_at_once_and_holds_in_double_stance() {
    let mut c = Controller::new(ControllerParams::of(ControllerKind::Fsm), &testbed());
    let w = run(&mut c, &[-1.0, 0.0, 0.05, 1.0, 0.0, -0.5]);
    assert_eq!(w, vec![1.0, 1.0, 1.0, 0.0, 0.0, 1.0]);
}

#[test]
fn sfsm_follows_its_time_constant() {
    let p = ControllerParams {
        time_constant_s: 0.05,
        ..ControllerParams::of(ControllerKind::Sfsm)
    };
    let mut c = Controller::new(p, &testbed());
    run(&mut c, &vec![-1.0; 1000]); // settle on LGF
    let w = run(&mut c, &vec![1.0; 50]);
    // After one time constant, 1/e of the way is left.
    assert!((w[49] - (-1.0f64).exp()).abs() < 0.01, "{}", w[49]);
    assert!(w.windows(2).all(|p| p[1] < p[0]), "monotone");
}

#[test]
fn blend_laws() {
    let mut lin = Controller::new(ControllerParams::of(ControllerKind::Blend), &testbed());
    assert_eq!(
        run(&mut lin, &[-1.0, -0.5, 0.0, 0.5, 1.0, 2.0]),
        vec![1.0, 0.75, 0.5, 0.25, 0.0, 0.0]
    );
    let p = ControllerParams {
        law: BlendLaw::Sigmoid,
        gain: 5.0,
        ..ControllerParams::of(ControllerKind::Blend)
    };
    let mut sig = Controller::new(p, &testbed());
    let w = run(&mut sig, &[-1.0, -0.2, 0.0, 0.2, 1.0]);
    assert!((w[2] - 0.5).abs() < 1e-12 && w[0] > 0.99 && w[4] < 0.01);
    assert!(w.windows(2).all(|p| p[1] < p[0]));
}

#[test]
fn torques_are_limited_and_out_of_range_commands_refused() {
    let t = testbed();
    let mut c = Controller::new(ControllerParams::of(ControllerKind::Fsm), &t);
    // Rate limit: from zero, one tick moves at most limit * dt.
    let out = c.step(&pose(), -1.0, 0.001);
    let step = t.actuation.torque_rate_limit_nm_per_s * 0.001;
    assert!(
        out.torque.iter().all(|x| x.abs() <= step + 1e-12),
        "{:?}",
        out.torque
    );
    assert!(out.saturated != 0);
    // Settled, the swing hip holds the swing leg: compensation equals the model.
    let mut out = out;
    for _ in 0..2000 {
        out = c.step(&pose(), -1.0, 0.001);
    }
    assert!(out
        .torque
        .iter()
        .all(|x| x.abs() <= t.actuation.torque_limit_nm));
    assert!(
        out.torque[2].abs() > 1.0,
        "swing hip compensates the leg: {:?}",
        out.torque
    );
    // Joints at or beyond their range never get a torque pushing them further;
    // over a sweep of such poses some commands are refused.
    let mut refused = 0;
    for (j, k) in [(0usize, 0usize), (1, 1), (3, 2), (4, 3)] {
        for angle in [-40.0f64, -10.0, 130.0, 140.0] {
            let mut f = pose();
            f.q[j] = angle.to_radians();
            let mut c = Controller::new(ControllerParams::of(ControllerKind::Blend), &t);
            for phase in [-1.0, 1.0] {
                for _ in 0..50 {
                    let out = c.step(&f, phase, 0.001);
                    let (lo, hi) = if j % 3 == 0 {
                        (-30.0, 125.0)
                    } else {
                        (-5.0, 125.0)
                    };
                    if angle >= hi {
                        assert!(
                            out.torque[k] <= 0.0,
                            "joint {j} at {angle}: {:?}",
                            out.torque
                        );
                    }
                    if angle <= lo {
                        assert!(
                            out.torque[k] >= 0.0,
                            "joint {j} at {angle}: {:?}",
                            out.torque
                        );
                    }
                    refused += (out.refused >> k & 1) as usize;
                }
            }
        }
    }
    assert!(refused > 0);
    // No controller, no torque.
    let mut none = Controller::new(ControllerParams::of(ControllerKind::None), &t);
    assert_eq!(none.step(&pose(), -1.0, 0.001).torque, [0.0; 4]);
}
