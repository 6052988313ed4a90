//! The live view: a session streamed over the Foxglove WebSocket protocol,
//! checked with a plain WebSocket client that subscribes as Foxglove does.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

use exobench::ingest::cdr::{Decoded, Plan};
use exobench::ingest::ros2msg::Registry;

#[test]
fn a_live_session_streams_its_topics_and_scores_to_a_foxglove_client() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = super::common::tmp();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
        .current_dir(&root)
        .args([
            "drive",
            "--sim",
            "--controller",
            "sfsm",
            "--duration",
            "8",
            "--no-panel",
        ])
        .args(["--foxglove", "127.0.0.1:0", "--record"])
        .arg(dir.path().join("s.mcap"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    let url = loop {
        line.clear();
        assert!(
            err.read_line(&mut line).unwrap() > 0,
            "no foxglove address announced"
        );
        if let Some(u) = line.trim().strip_prefix("foxglove: ") {
            break u.to_owned();
        }
    };
    let mut req = url.as_str().into_client_request().unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, resp) = tungstenite::connect(req).unwrap();
    assert_eq!(
        resp.headers().get("Sec-WebSocket-Protocol").unwrap(),
        "foxglove.sdk.v1"
    );
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    }
    // The server introduces itself and advertises the recording's topics.
    let mut channels: Vec<serde_json::Value> = Vec::new();
    let start = Instant::now();
    while channels.len() < 11 {
        assert!(
            start.elapsed().as_secs() < 10,
            "advertised only {channels:?}"
        );
        if let Message::Text(t) = ws.read().unwrap() {
            let v: serde_json::Value = serde_json::from_str(&t).unwrap();
            if v["op"] == "advertise" {
                channels.extend(v["channels"].as_array().unwrap().iter().cloned());
            }
        }
    }
    let find = |topic: &str| {
        channels
            .iter()
            .find(|c| c["topic"] == topic)
            .unwrap_or_else(|| panic!("{topic} not advertised: {channels:?}"))
            .clone()
    };
    let joints = find("/joint_states");
    assert_eq!(joints["encoding"], "cdr");
    assert_eq!(joints["schemaName"], "sensor_msgs/msg/JointState");
    assert_eq!(joints["schemaEncoding"], "ros2msg");
    for t in [
        "/exo/torque_command",
        "/insole/left",
        "/cuff/r_shin",
        "/exo/phase",
        "/exo/controller_state",
    ] {
        find(t);
    }
    let scores = find("/exo/live_scores");
    assert_eq!(scores["encoding"], "json");
    let sub = serde_json::json!({
        "op": "subscribe",
        "subscriptions": [
            {"id": 1, "channelId": joints["id"]},
            {"id": 2, "channelId": scores["id"]},
        ]
    });
    ws.send(Message::text(sub.to_string())).unwrap();

    // Joint states decode with the schema the server advertised; the
    // scores are the live indicators.
    let reg = Registry::parse(
        "sensor_msgs/msg/JointState",
        joints["schema"].as_str().unwrap(),
    )
    .unwrap();
    let plan = Plan::new(&reg, &["position"]);
    let mut buf = Decoded::default();
    let (mut states, mut last_time, mut score_msgs) = (0, 0u64, Vec::new());
    let scored = |m: &Vec<serde_json::Value>| {
        m.iter()
            .filter(|v| v["cumulative_accuracy"].is_number())
            .count()
    };
    while states < 50 || scored(&score_msgs) < 3 {
        assert!(
            start.elapsed().as_secs() < 30,
            "{states} joint states, {} score messages",
            score_msgs.len()
        );
        let Message::Binary(b) = ws.read().unwrap() else {
            continue;
        };
        assert_eq!(b[0], 1, "message data opcode");
        let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
        let time = u64::from_le_bytes(b[5..13].try_into().unwrap());
        let payload = &b[13..];
        match sub {
            1 => {
                plan.decode(payload, &mut buf).unwrap();
                let q = &buf.nums[plan.num_slot("position").unwrap()];
                assert_eq!(q.len(), 6);
                // Within the device's ranges (deg → rad: −70° … 125°).
                assert!(q.iter().all(|x| (-1.3..2.2).contains(x)), "{q:?}");
                assert!(time >= last_time, "log times in order");
                last_time = time;
                states += 1;
            }
            2 => score_msgs.push(serde_json::from_slice::<serde_json::Value>(payload).unwrap()),
            other => panic!("subscription {other}"),
        }
    }
    let last = score_msgs.last().unwrap();
    let acc = last["cumulative_accuracy"].as_f64().expect("an accuracy");
    // φ̂ from the insoles themselves: the estimate agrees with the truth.
    assert!((99.0..=100.0).contains(&acc), "{last}");
    assert!(last["cuff_force_rms"].as_f64().unwrap() > 1.0, "{last}");
    assert!(last["ticks"].as_u64().unwrap() > 50, "{last}");
    assert_eq!(last["torque_on"], true, "{last}");
    drop(ws);
    let status = child.wait().unwrap();
    assert!(status.success());
}
