//! exobench as the ROS tools see it: a node in `ros_discovery_info`,
//! decoded by an independent peer (Cyclone DDS, `tests/ros2/peer.py
//! nodes`) as `ros2 node list` and `ros2 node info` decode it.

use std::collections::BTreeSet;
use std::time::Duration;

use super::ros2_peer::{peer_script, walk, Domain, LAB_TOPICS, SESSIONS};

/// `live --node-name /lab/exo_watch`: the peer finds the node under that
/// name, on exobench's participant, listing exactly its nine readers (one
/// per mapped topic, as discovery shows them) and no writer.
#[test]
fn live_is_a_node_listing_its_readers_in_ros_discovery_info() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(domain) = Domain::start() else {
        return;
    };
    let dir = super::common::tmp();
    let walk = walk(dir.path(), 3);
    let rec = dir.path().join("live.mcap");
    let live = domain.watch(&rec, &["--node-name", "/lab/exo_watch"]);
    let found = dir.path().join("nodes.json");
    let peer = domain
        .command("python3")
        .arg(peer_script())
        .args(["nodes", "--wait-for", "/lab/exo_watch", "--out"])
        .arg(&found)
        .output()
        .unwrap();
    assert!(peer.status.success(), "{peer:?}");
    // The walk ends the session.
    let pub_ = domain.publish(&walk, &[]);
    assert!(pub_.status.success(), "{pub_:?}");
    let (code, _, err) = live.wait(Duration::from_secs(60));
    assert_eq!(code, Some(0), "{err}");

    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&found).unwrap()).unwrap();
    let node = &v["nodes"]["/lab/exo_watch"];
    assert!(node.is_object(), "no /lab/exo_watch among {}", v["nodes"]);
    let gid = node["gid"].as_str().unwrap();
    let endpoints = v["endpoints"].as_object().unwrap();
    // Every reader the node lists is one of exobench's participant's, on a
    // ROS topic; together they are the map's nine topics.
    let mut topics = BTreeSet::new();
    for r in node["readers"].as_array().unwrap() {
        let e = &endpoints[r.as_str().unwrap()];
        assert_eq!(e["kind"], "reader", "{e}");
        assert_eq!(e["participant"].as_str(), Some(gid), "{e}");
        topics.insert(e["topic"].as_str().unwrap().to_owned());
    }
    let want: BTreeSet<String> = LAB_TOPICS.iter().map(|t| format!("rt{t}")).collect();
    assert_eq!(topics, want);
    assert_eq!(node["readers"].as_array().unwrap().len(), 9);
    assert_eq!(node["writers"].as_array().unwrap().len(), 0, "{node}");
}

/// A lab's publisher announces its type's hash, as an rmw since Iron does:
/// the right one for `/joint_states` passes unremarked; a wrong one on
/// `/insole/left` (another definition under the same type name) is
/// named with both hashes.
#[test]
fn a_publisher_s_type_hash_that_is_not_the_definition_s_is_named() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(domain) = Domain::start() else {
        return;
    };
    let dir = super::common::tmp();
    let walk = walk(dir.path(), 3);
    let rec = dir.path().join("live.mcap");
    let js = exobench::read::ros2types::built_in("sensor_msgs/msg/JointState").unwrap();
    let right = exobench::read::type_hash::type_hash("sensor_msgs/msg/JointState", js).unwrap();
    let wrong = format!("RIHS01_{}", "0".repeat(64));
    let live = domain.watch(&rec, &[]);
    let a = format!("/joint_states={right}");
    let b = format!("/insole/left={wrong}");
    let peer = domain.publish(&walk, &["--typehash", &a, "--typehash", &b]);
    assert!(peer.status.success(), "{peer:?}");
    let (code, _, err) = live.wait(Duration::from_secs(60));
    assert_eq!(code, Some(0), "{err}");
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("published with type hash"))
        .collect();
    assert_eq!(lines.len(), 1, "{err}");
    let ma = exobench::read::ros2types::built_in("std_msgs/msg/Float64MultiArray").unwrap();
    let ours = exobench::read::type_hash::type_hash("std_msgs/msg/Float64MultiArray", ma).unwrap();
    assert_eq!(
        lines[0],
        format!(
            "live:   published with type hash {wrong}, where the definition here hashes to {ours}: the lab's std_msgs/msg/Float64MultiArray is another definition"
        )
    );
    let at = err.find(lines[0]).unwrap();
    let before = &err[..at];
    assert!(
        before
            .rsplit("live: topic ")
            .next()
            .unwrap()
            .starts_with("/insole/left "),
        "{err}"
    );
}
