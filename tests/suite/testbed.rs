use exobench::config::testbed::{SimTestbed, Testbed};
use std::path::PathBuf;

use super::common::{tmp, write};

fn testbeds() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds")
}

#[test]
fn loads_the_wearable_walker() {
    let (sim, dev) = SimTestbed::load(&testbeds().join("wearable_walker_sim.yaml")).unwrap();
    assert_eq!(sim.population.subjects, 15);
    assert_eq!(
        [
            dev.links.foot.length_mm,
            dev.links.shank.length_mm,
            dev.links.thigh.length_mm,
            dev.links.pelvis.length_mm
        ],
        [95.0, 402.0, 407.0, 474.0]
    );
    assert_eq!(
        [
            dev.links.foot.mass_kg,
            dev.links.shank.mass_kg,
            dev.links.thigh.mass_kg,
            dev.links.pelvis.mass_kg
        ],
        [0.2, 2.9, 4.1, 1.2]
    );
    assert_eq!(
        (dev.joints.knee.min_deg, dev.joints.knee.max_deg),
        (-5.0, 125.0)
    );
    assert_eq!(
        (dev.joints.hip.min_deg, dev.joints.hip.max_deg),
        (-30.0, 125.0)
    );
    assert_eq!(
        (dev.joints.ankle.min_deg, dev.joints.ankle.max_deg),
        (-70.0, 70.0)
    );
    assert!(!dev.joints.ankle.actuated && dev.joints.hip.actuated && dev.joints.knee.actuated);
    assert_eq!(dev.actuation.transmission_ratio, 73.3);
    assert_eq!(dev.rates.log_hz, 100);
}

#[test]
fn unknown_keys_and_bad_values_name_the_key() {
    let dir = tmp();
    let base = std::fs::read_to_string(testbeds().join("wearable_walker.yaml")).unwrap();
    let cases = [
        (
            base.replace(
                "name: wearable_walker",
                "name: wearable_walker\ncolour: red",
            ),
            "colour",
        ),
        (
            base.replace("length_mm: 402", "length_mm: -402"),
            "links.shank.length_mm",
        ),
        (
            base.replace("com_fraction: 0.5 }   # a3", "com_fraction: 1.5 }   # a3"),
            "links.thigh.com_fraction",
        ),
        (
            base.replace("min_deg: -5,", "min_deg: 130,"),
            "joints.knee.max_deg",
        ),
        (
            base.replace("  udp:\n", "  udp: 1\n  other:\n"),
            "device.udp",
        ),
        (
            base.replace("control_hz: 100\n", "control_hz: 150\n"),
            "rates.control_hz",
        ),
        (base.replace("  watchdog_ms: 50\n", ""), "tb6.yaml:55"),
        (
            base.replace("watchdog_ms: 50", "watchdog_ms: 0"),
            "safety.watchdog_ms",
        ),
    ];
    for (i, (text, key)) in cases.iter().enumerate() {
        assert_ne!(text, &base, "case {i} changed nothing");
        let p = write(dir.path(), &format!("tb{i}.yaml"), text);
        let e = Testbed::load(&p).unwrap_err().to_string();
        assert!(
            e.contains(&format!("tb{i}.yaml")) && e.contains(key),
            "case {i}: {e}"
        );
    }
    // The transport's own section, checked by the transport.
    use exobench::transport::udp::UdpSection;
    for (i, (text, key)) in [
        (
            base.replace("address: 127.0.0.1:50010", "address: nowhere"),
            "device.udp.address",
        ),
        (
            base.replace(
                "local: 127.0.0.1:50011",
                "local: 127.0.0.1:50011\n    colour: red",
            ),
            "colour",
        ),
        (
            base.replace("    address: 127.0.0.1:50010\n", ""),
            "address",
        ),
    ]
    .iter()
    .enumerate()
    {
        let p = write(dir.path(), &format!("udp{i}.yaml"), text);
        let t = Testbed::load(&p).unwrap();
        let e = UdpSection::of(&t).unwrap_err().to_string();
        assert!(
            e.contains(&format!("udp{i}.yaml")) && e.contains(key) && e.contains("device.udp"),
            "case {i}: {e}"
        );
    }
    let sim = std::fs::read_to_string(testbeds().join("wearable_walker_sim.yaml")).unwrap();
    std::fs::write(dir.path().join("wearable_walker.yaml"), &base).unwrap();
    let p = write(
        dir.path(),
        "sim.yaml",
        &sim.replace("stride_cv: 0.025", "stride_cv: 0.9"),
    );
    let e = SimTestbed::load(&p).unwrap_err().to_string();
    assert!(e.contains("population.stride_cv"), "{e}");
    let p = write(
        dir.path(),
        "sim2.yaml",
        &sim.replace("seed: 20240517", "seed: 1\nsed: 2"),
    );
    let e = SimTestbed::load(&p).unwrap_err().to_string();
    assert!(e.contains("sed"), "{e}");
}

/// The EtherCAT testbed is the Wearable Walker's on drives: the same body,
/// insoles, cuffs, safety and ingest map; only its rates, its speed limit
/// and its device differ. Its section reads as the transport checks it.
#[test]
fn the_ethercat_testbed_is_the_wearable_walker_on_four_drives() {
    use exobench::config::testbed::{Actuation, Testbed};
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds");
    let walker = Testbed::load(&root.join("wearable_walker.yaml")).unwrap();
    let ecat = Testbed::load(&root.join("wearable_walker_ethercat.yaml")).unwrap();
    assert_eq!(ecat.links, walker.links);
    assert_eq!(ecat.joints, walker.joints);
    assert_eq!(ecat.insoles, walker.insoles);
    assert_eq!(ecat.cuffs, walker.cuffs);
    assert_eq!(ecat.safety, walker.safety);
    assert_eq!(ecat.ingest, walker.ingest);
    assert_eq!(ecat.rates.log_hz, walker.rates.log_hz);
    assert_eq!(ecat.rates.control_hz, 1000);
    assert_eq!(
        ecat.actuation,
        Actuation {
            max_joint_speed_deg_s: Some(720.0),
            ..walker.actuation
        }
    );
    let checked = exobench::transport::ethercat::section::EthercatSection::of(&ecat).unwrap();
    assert!(checked.drives.iter().all(|d| d.limits.opt_out.is_empty()));
    assert_eq!(
        checked.replayed().as_deref(),
        Some("angle.l_ankle, velocity.l_ankle, angle.r_ankle, velocity.r_ankle, fsr.* (8), wrench.* (24)")
    );
}
