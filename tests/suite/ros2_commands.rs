//! The command types a lab's controller can check: `sensor_msgs/msg/JointState`
//! and control_msgs' stamped `JointCommand`, received by an independent
//! peer (Cyclone DDS) as a ros2_control controller would subscribe.

use super::ros2::{drive_with, ros2_testbed};
use super::ros2_peer::{walk, Domain, SESSIONS};

/// Armed for 3 s with each type: every command names the four joints in
/// the controller's order, carries the torques, is stamped at the tick's
/// spacing (10 ms at 100 Hz) near the wall clock, and the last is zero; a
/// `JointCommand`'s interface is `effort`.
#[test]
fn joint_state_and_joint_command_commands_are_named_stamped_and_end_at_zero() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(domain) = Domain::start() else {
        return;
    };
    for ty in [
        "sensor_msgs/msg/JointState",
        "control_msgs/msg/JointCommand",
    ] {
        let dir = super::common::tmp();
        let walk = walk(dir.path(), 5);
        let tb = ros2_testbed(dir.path(), 9);
        let text = std::fs::read_to_string(&tb).unwrap();
        let text = text.replace(
            "type: std_msgs/msg/Float64MultiArray\n      joints:",
            &format!("type: {ty}\n      joints:"),
        );
        assert!(text.contains(ty));
        std::fs::write(&tb, text).unwrap();
        let (out, _rec) = drive_with(
            &domain,
            &tb,
            dir.path(),
            &walk,
            &["--arm", "--duration", "3"],
            &["--command-type", ty],
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{ty}: {err}");
        let v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("commands.json")).unwrap(),
        )
        .unwrap();
        let cmds = v["commands"].as_array().unwrap();
        assert!(cmds.len() >= 250, "{ty}: {} commands", cmds.len());
        let mut gaps = Vec::new();
        let mut last_stamp = 0u64;
        for c in cmds {
            assert_eq!(
                c[2],
                serde_json::json!(["r_hip", "r_knee", "l_hip", "l_knee"]),
                "{ty}: {c}"
            );
            assert_eq!(c[1].as_array().unwrap().len(), 4, "{ty}: {c}");
            let stamp = c[3].as_u64().unwrap();
            let received = c[0].as_f64().unwrap();
            assert!(
                (stamp as f64 * 1e-9 - received).abs() < 1.0,
                "{ty}: stamped {stamp}, received at {received}"
            );
            if last_stamp > 0 {
                assert!(stamp >= last_stamp, "{ty}: stamps go back");
                gaps.push(stamp - last_stamp);
            }
            last_stamp = stamp;
            if ty.starts_with("control_msgs") {
                assert_eq!(c[4], "effort", "{ty}: {c}");
            }
        }
        gaps.sort_unstable();
        let median = gaps[gaps.len() / 2];
        assert!(
            (9_000_000..=11_000_000).contains(&median),
            "{ty}: stamps {median} ns apart (median)"
        );
        let last = cmds.last().unwrap()[1].as_array().unwrap();
        assert!(
            last.iter().all(|x| x.as_f64() == Some(0.0)),
            "{ty}: last {last:?}"
        );
        assert!(
            cmds.iter().any(|c| c[1]
                .as_array()
                .unwrap()
                .iter()
                .any(|x| x.as_f64().unwrap().abs() > 1.0)),
            "{ty}: the controller's torques, not only zeros"
        );
    }
}
