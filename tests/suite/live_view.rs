//! The live view: a session streamed over the Foxglove WebSocket protocol,
//! checked with a plain WebSocket client that subscribes as Foxglove does.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

use exobench::config::limits::Limits;
use exobench::read::cdr::{Decoded, Plan};
use exobench::read::ros2msg::Registry;

#[test]
fn a_live_session_streams_its_topics_and_scores_to_a_foxglove_client() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = super::common::tmp();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
        .current_dir(&root)
        .args([
            "drive",
            "--sim",
            "--arm",
            // Shown to every viewer: nobody wears the device.
            "--bench",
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
    // The schema is the headline's, derived from its serialization.
    let schema: serde_json::Value =
        serde_json::from_str(scores["schema"].as_str().unwrap()).unwrap();
    assert_eq!(schema, exobench::pi::live::Headline::json_schema());
    let props = schema["properties"].as_object().unwrap();
    assert_eq!(props["ticks"]["type"], "integer");
    assert_eq!(props["torque_on"]["type"], "boolean");
    assert_eq!(
        props["window_rmse"]["type"],
        serde_json::json!(["number", "null"])
    );
    assert_eq!(props["lgf_weight"]["type"], "number");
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
        &Limits::default(),
    )
    .unwrap();
    let plan = Plan::new(&reg, &["position"], &Limits::default()).unwrap();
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
    // Every message has the schema's fields, and no others.
    let keys: Vec<&String> = last.as_object().unwrap().keys().collect();
    assert_eq!(keys, props.keys().collect::<Vec<_>>(), "{last}");
    let acc = last["cumulative_accuracy"].as_f64().expect("an accuracy");
    // φ̂ from the insoles themselves: the estimate agrees with the truth.
    assert!((99.0..=100.0).contains(&acc), "{last}");
    assert!(last["cuff_force_rms"].as_f64().unwrap() > 1.0, "{last}");
    assert!(last["ticks"].as_u64().unwrap() > 50, "{last}");
    assert_eq!(last["torque_on"], true, "{last}");
    assert_eq!(last["bench"], true, "{last}");
    // The panel's line says so first.
    let h: exobench::pi::live::Headline = exobench::pi::live::Headline {
        bench: true,
        ..Default::default()
    };
    assert!(h.line().starts_with("BENCH  t "), "{}", h.line());
    drop(ws);
    let status = child.wait().unwrap();
    assert!(status.success());
}

/// `tests/viewer` with its packages (`npm ci` there), or `None` with a
/// message; CI must have it (`.ci/run` installs it).
fn reference_viewer() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/viewer");
    let node = std::process::Command::new("node").arg("--version").output();
    let ok = node.is_ok_and(|o| o.status.success())
        && dir.join("node_modules/@foxglove/ws-protocol").is_dir();
    if ok {
        return Some(dir);
    }
    super::skip::skip(
        "Node.js with tests/viewer's packages",
        "cd tests/viewer && npm ci",
    );
    None
}

/// Runs the reference viewer on `url` for `seconds`: its JSON summary.
fn watch(viewer: &std::path::Path, url: &str, seconds: f64) -> serde_json::Value {
    let out = std::process::Command::new("node")
        .current_dir(viewer)
        .arg("client.mjs")
        .arg(url)
        .arg(seconds.to_string())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)))
}

/// A session against device-sim over UDP, with a stranger sending it forged
/// datagrams (so the safety topic has events), watched by Foxglove's
/// reference client (`foxglove.websocket.v1`) with Foxglove's own CDR
/// reader: every channel arrives at its rate, with the content it should.
#[test]
fn the_reference_viewer_sees_every_channel_at_its_rate_and_only_with_the_token() {
    use std::process::{Command, Stdio};
    let Some(viewer) = reference_viewer() else {
        return;
    };
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = super::common::tmp();
    let key = super::common::keygen(dir.path());
    let (mut sim, device) = super::common::device_sim(&key, 30);
    let mut line = String::new();
    const TOKEN: &str = "live-view-token-0123456789";
    let mut drive = Command::new(env!("CARGO_BIN_EXE_exobench"))
        .current_dir(&root)
        .args([
            "drive",
            "--arm",
            "--controller",
            "sfsm",
            "--duration",
            "9",
            "--no-panel",
        ])
        .arg("--key")
        .arg(&key)
        .arg("--device")
        .arg(format!("udp:{device}"))
        .args(["--foxglove", "127.0.0.1:0", "--record"])
        .arg(dir.path().join("s.mcap"))
        .env("EXOBENCH_FOXGLOVE_TOKEN", TOKEN)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(drive.stderr.take().unwrap());
    let url = loop {
        line.clear();
        assert!(
            err.read_line(&mut line).unwrap() > 0,
            "no address announced"
        );
        if let Some(u) = line.trim().strip_prefix("foxglove: ") {
            break u.to_owned();
        }
    };
    // The announcement shows where the token goes, never the token.
    assert!(url.ends_with("/?token=…") && !url.contains(TOKEN), "{url}");
    let base = url.trim_end_matches("/?token=…").to_owned();
    // A stranger on the network, knocking on the device.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let knocker = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
            let mut n = 0u64;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let _ = s.send_to(&[0xEB; 64], device);
                n += 1;
                std::thread::sleep(Duration::from_millis(250));
            }
            n
        })
    };
    // Without the token, and with a wrong one: refused, nothing seen.
    for u in [
        base.clone(),
        format!("{base}/?token=live-view-token-0123456788"),
    ] {
        let o = watch(&viewer, &u, 1.0);
        assert!(
            o["serverInfo"].is_null() && o["topics"].as_object().unwrap().is_empty(),
            "{o}"
        );
        assert!(o["errors"].to_string().contains("401"), "{o}");
    }
    let o = watch(&viewer, &format!("{base}/?token={TOKEN}"), 5.0);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let knocks = knocker.join().unwrap();
    let status = drive.wait().unwrap();
    let _ = sim.kill();
    let _ = sim.wait();
    assert!(status.success());
    assert_eq!(o["subprotocol"], "foxglove.websocket.v1", "{o}");
    assert_eq!(o["errors"], serde_json::json!([]), "{o}");
    assert_eq!(o["serverInfo"]["name"], "exobench");
    let topics = o["topics"].as_object().unwrap();
    assert_eq!(topics.len(), 12, "{:?}", topics.keys());
    // Rates by log (device) time; counts over the viewer's 5 s.
    let rate = |t: &serde_json::Value| {
        let n = t["count"].as_f64().unwrap();
        (n - 1.0) / ((t["lastNs"].as_f64().unwrap() - t["firstNs"].as_f64().unwrap()) * 1e-9)
    };
    for (name, t) in topics {
        let n = t["count"].as_u64().unwrap();
        match name.as_str() {
            "/exo/safety" => {
                // Only the ticks where a count changed: each of the
                // stranger's datagrams refused, one at a time.
                assert!((1..=knocks).contains(&n), "{name}: {n} of {knocks}");
            }
            "/exo/live_scores" => {
                assert!((7..=12).contains(&n), "{name}: {n}");
                let r = rate(t);
                assert!((1.8..=2.2).contains(&r), "{name}: {r} Hz");
            }
            _ => {
                assert!(n >= 350, "{name}: {n}");
                let r = rate(t);
                // A viewer that falls behind loses messages (never gets
                // one twice): on a loaded machine a few percent go.
                assert!((95.0..=102.0).contains(&r), "{name}: {r} Hz");
            }
        }
    }
    let last = |topic: &str| topics[topic]["last"].clone();
    let js = last("/joint_states");
    assert_eq!(
        js["name"],
        serde_json::json!(["l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle"])
    );
    let q: Vec<f64> = serde_json::from_value(js["position"].clone()).unwrap();
    assert!(q.iter().all(|x| (-1.3..2.2).contains(x)), "{q:?}");
    let cmd = last("/exo/torque_command");
    assert_eq!(cmd["name"].as_array().unwrap().len(), 4);
    let tau: Vec<f64> = serde_json::from_value(cmd["effort"].clone()).unwrap();
    assert!(
        tau.iter().all(|t| t.abs() <= 40.0) && tau.iter().any(|t| *t != 0.0),
        "{tau:?}"
    );
    for side in ["/insole/left", "/insole/right"] {
        let f: Vec<f64> = serde_json::from_value(last(side)["data"].clone()).unwrap();
        assert!(f.len() == 4 && f.iter().all(|x| *x >= 0.0), "{side}: {f:?}");
    }
    for cuff in [
        "/cuff/l_thigh",
        "/cuff/l_shin",
        "/cuff/r_thigh",
        "/cuff/r_shin",
    ] {
        let w = last(cuff);
        assert!(
            w["wrench"]["force"]["x"].as_f64().unwrap().abs() < 500.0,
            "{cuff}: {w}"
        );
        assert_eq!(w["header"]["frame_id"], "exo");
    }
    let phase: Vec<f64> = serde_json::from_value(last("/exo/phase")["data"].clone()).unwrap();
    assert!(
        [-1.0, 0.0, 1.0].contains(&phase[0]) && phase[1].abs() <= 1.0 + 1e-9,
        "{phase:?}"
    );
    let state: Vec<f64> =
        serde_json::from_value(last("/exo/controller_state")["data"].clone()).unwrap();
    assert_eq!(state.len(), 11);
    assert_eq!(state[7], 1.0, "torque mode: {state:?}");
    let safety: Vec<f64> = serde_json::from_value(last("/exo/safety")["data"].clone()).unwrap();
    // The link's and device's counts, its status, then the host-side
    // safety layer's counts and state (armed: 1), then a fieldbus's drive
    // states and the device's fault (none here).
    assert_eq!(safety.len(), 16, "{safety:?}");
    assert_eq!(safety[14..], [0.0, 0.0], "{safety:?}");
    assert_eq!(safety[13], 1.0, "armed: {safety:?}");
    assert!(
        safety[3] >= 1.0,
        "the device refused the stranger: {safety:?}"
    );
    let scores = last("/exo/live_scores");
    assert!(
        scores["cumulative_accuracy"].as_f64().unwrap() > 90.0,
        "{scores}"
    );
}

#[test]
fn a_live_view_beyond_loopback_warns_and_a_weak_token_is_refused() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = super::common::tmp();
    let run = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
            .current_dir(&root)
            .args([
                "drive",
                "--sim",
                "--fast",
                "--duration",
                "0.3",
                "--no-panel",
                "--record",
            ])
            .arg(dir.path().join("s.mcap"))
            .args(extra)
            .output()
            .unwrap()
    };
    let o = run(&["--foxglove", "0.0.0.0:0"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains(
            "warning: the live view listens on 0.0.0.0:0, beyond this machine, with no token"
        ),
        "{err}"
    );
    let o = run(&[
        "--foxglove",
        "0.0.0.0:0",
        "--foxglove-token",
        "a-long-enough-token-1",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("only viewers with the token are admitted"),
        "{err}"
    );
    assert!(!err.contains("a-long-enough-token-1"), "{err}");
    let o = run(&["--foxglove", "127.0.0.1:0", "--foxglove-token", "weak"]);
    // A usage error, from the library as from clap.
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("16 to 256 characters"));
}

#[test]
fn an_optional_channel_is_in_the_live_grid_whatever_order_the_poll_took_the_topics_in() {
    use exobench::read::live::LiveGrid;
    // Two required channels and an optional one, 100 Hz, 50 ms gaps
    // bridged; every channel sampled every 10 ms from t = 0.
    let run = |optional_first: bool, optional_at_all: bool| {
        let mut g = LiveGrid::new(vec![false, false, true], 100.0, 0.05);
        let mut rows = Vec::new();
        let mut row = [0.0; 3];
        for i in 0..40u64 {
            let ns = i * 10_000_000;
            let push = |g: &mut LiveGrid, c: usize| g.push(c, ns, (c * 100) as f64 + i as f64);
            if optional_first && optional_at_all {
                push(&mut g, 2);
            }
            push(&mut g, 0);
            push(&mut g, 1);
            // The poll asks for rows between topics: here, before the
            // optional topic's sample of the same instant.
            while let Some(t) = g.next_row(&mut row) {
                rows.push((t, row));
            }
            if !optional_first && optional_at_all {
                push(&mut g, 2);
            }
        }
        rows
    };
    let late = run(false, true);
    let early = run(true, true);
    // The same rows either way (the late order one behind at the end, its
    // optional channel's last sample not taken yet), the optional channel
    // in every one of them, from the grid's first point on.
    assert!(early.starts_with(&late) && early.len() - late.len() <= 1);
    assert!(late.len() >= 30, "{} rows", late.len());
    assert_eq!(late[0].0, 0.0);
    assert!(late.iter().all(|(_, r)| r[2].is_finite()), "{late:?}");
    // Never published: left out (NaN), and the grid still starts at the
    // others' first sample.
    let never = run(false, false);
    assert_eq!(never[0].0, 0.0);
    assert!(never.iter().all(|(_, r)| r[2].is_nan() && r[0].is_finite()));
}

/// Leaving out what does not come: a channel that may be left out and
/// never comes is left out 2 s into the others, and one that stops, 2 s
/// after its last sample; the grid goes on with their values NaN, and
/// says why.
#[test]
fn a_live_grid_leaves_out_a_channel_that_never_comes_or_stops() {
    use exobench::read::live::{LeftOut, LiveGrid};
    let mut g = LiveGrid::leaving_out(
        vec![false, false, false],
        100.0,
        0.05,
        vec![false, true, true],
        Some(2.0),
    );
    let mut row = [0.0; 3];
    let mut rows: Vec<(f64, [f64; 3])> = Vec::new();
    // Channel 0 for 6 s, channel 1 for its first 3 s, channel 2 never.
    for i in 0..600u64 {
        let ns = i * 10_000_000;
        g.push(0, ns, i as f64);
        if i < 300 {
            g.push(1, ns, -(i as f64));
        }
        while let Some(t) = g.next_row(&mut row) {
            rows.push((t, row));
        }
    }
    assert_eq!(g.left_out()[0], None);
    assert_eq!(g.left_out()[1], Some(LeftOut::StoppedAt(2.99)));
    assert_eq!(g.left_out()[2], Some(LeftOut::Never));
    // Nothing before the 2 s wait for channel 2; then every point from the
    // start, channel 2 NaN; channel 1 until it stopped, then NaN.
    assert!(rows.len() > 550, "{} rows", rows.len());
    assert_eq!(rows[0].0, 0.0);
    assert!(rows.iter().all(|(_, r)| r[2].is_nan() && r[0].is_finite()));
    assert!(rows
        .iter()
        .filter(|(t, _)| *t <= 2.99)
        .all(|(_, r)| r[1].is_finite()));
    assert!(rows
        .iter()
        .filter(|(t, _)| *t > 5.0)
        .all(|(_, r)| r[1].is_nan()));
}
