//! exobench against a second DDS: the lab's nodes on eProsima Fast DDS 2.9
//! (Debian's libfastrtps-dev, ROS 2 Humble's default middleware), a C++
//! peer whose types fastddsgen generates (`tests/fastdds/`), in the ROS 2
//! tests' network namespace.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::Duration;

use super::ros2::{driven, ros2_testbed, same_scores_offline};
use super::ros2_peer::{
    count, peer_script, testbed, topic_line, walk, Domain, LAB_TOPICS, SESSIONS,
};

/// The peer, built once per run under `target/` by `tests/fastdds/build.sh`
/// (a no-op when up to date); `None` after saying why it cannot be.
fn fastdds_peer() -> Option<PathBuf> {
    static BUILT: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let built = BUILT.get_or_init(|| {
        let out = root.join("target/fastdds-peer");
        match Command::new("bash")
            .arg(root.join("tests/fastdds/build.sh"))
            .arg(&out)
            .output()
        {
            Ok(o) if o.status.success() => Ok(out.join("fastdds-peer")),
            Ok(o) => Err(String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("")
                .to_owned()),
            Err(e) => Err(e.to_string()),
        }
    });
    match built {
        Ok(p) => Some(p.clone()),
        Err(why) => {
            super::skip::skip(
                &format!("a Fast DDS 2.9 peer built from Debian's packages ({why})"),
                "apt-get install fastddsgen libfastrtps-dev libfastcdr-dev g++",
            );
            None
        }
    }
}

/// The lab's messages of `walk` as the Fast DDS peer's script, but for
/// the topics in `skip`.
fn script(dir: &Path, walk: &Path, skip: &str) -> PathBuf {
    let out = dir.join("walk.txt");
    let o = Command::new("python3")
        .arg(peer_script())
        .args(["script"])
        .arg(walk)
        .arg("--out")
        .arg(&out)
        .args(["--skip", skip])
        .output()
        .unwrap();
    assert!(o.status.success(), "{o:?}");
    out
}

/// A lab session published by Fast DDS: every message of the nine topics
/// comes through, and the seven indicators scored live equal the
/// recording's scored offline.
#[test]
fn a_lab_session_over_fast_dds_scores_live_as_its_recording_scores_offline() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some((domain, peer)) = Domain::start().and_then(|d| Some((d, fastdds_peer()?))) else {
        return;
    };
    let dir = super::common::tmp();
    let walk = walk(dir.path(), 5);
    let lines = script(dir.path(), &walk, "");
    let rec = dir.path().join("live.mcap");
    let scores = dir.path().join("live_pi");
    let live = domain.watch(
        &rec,
        &["--scores", scores.to_str().unwrap(), "--domain", "7"],
    );
    let p = domain
        .command(peer.to_str().unwrap())
        .arg("publish")
        .arg(&lines)
        .args(["--domain", "7"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&p.stdout);
    assert!(p.status.success() && said.contains("done 4500"), "{p:?}");
    let (code, _, err) = live.wait(Duration::from_secs(60));
    assert_eq!(code, Some(0), "{err}");
    for t in LAB_TOPICS {
        let l = topic_line(&err, t);
        assert_eq!(count(l, "messages"), 500.0, "{l}");
        assert_eq!(count(l, "bad"), 0.0, "{l}");
    }
    let (compared, _) = same_scores_offline(dir.path(), &testbed(), &rec, &scores);
    assert_eq!(compared.len(), 7, "{compared:?}");
}

/// `drive --device ros2` against a Fast DDS state publisher and command
/// subscriber: the controller's torques at 100 Hz, labelled in the
/// controller's order, ending in zero.
#[test]
fn driving_a_fast_dds_lab_publishes_the_torques_then_zero() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some((domain, peer)) = Domain::start().and_then(|d| Some((d, fastdds_peer()?))) else {
        return;
    };
    let dir = super::common::tmp();
    let walk = walk(dir.path(), 5);
    let lines = script(dir.path(), &walk, "/exo/torque_command,/exo/phase");
    let tb = ros2_testbed(dir.path(), 9);
    let got = dir.path().join("commands.json");
    let lab = domain
        .command(peer.to_str().unwrap())
        .arg("drive")
        .arg(&lines)
        .args([
            "--domain",
            "9",
            "--command-topic",
            "/effort_controller/commands",
            "--out",
        ])
        .arg(&got)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out = domain
        .command(env!("CARGO_BIN_EXE_exobench"))
        .args([
            "drive",
            "--device",
            "ros2",
            "--no-panel",
            "--arm",
            "--duration",
            "3",
        ])
        .arg("--testbed")
        .arg(&tb)
        .arg("--record")
        .arg(dir.path().join("drive.mcap"))
        .output()
        .unwrap();
    let lab = lab.wait_with_output().unwrap();
    assert!(lab.status.success(), "{lab:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    driven(&got, 250);
}
