//! The wire format against test vectors made by an independent
//! implementation (`tests/data/wire_vectors/generate.py`, Python's struct
//! and hmac): every datagram decodes to the expected verdict and fields,
//! and every valid one is encoded back to the same bytes.

use std::path::PathBuf;

use exobench::device::{Command, Mode, SensorFrame};
use exobench::transport::wire::{
    self, Control, DeviceReport, Key, SeqVerdict, SeqWindow, Session, WireError,
};
use serde_json::Value;

fn case_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/wire_vectors")
}

fn read(rel: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(case_dir().join(rel)).unwrap()).unwrap()
}

fn bytes(hex: &str) -> Vec<u8> {
    (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
        .collect()
}

fn f(v: &Value) -> f64 {
    match v {
        Value::String(s) if s == "NaN" => f64::NAN,
        v => v.as_f64().unwrap(),
    }
}

fn fs<const N: usize>(v: &Value) -> [f64; N] {
    let a = v.as_array().unwrap();
    assert_eq!(a.len(), N);
    std::array::from_fn(|i| f(&a[i]))
}

fn session(v: &Value) -> Session {
    Session {
        sender: v["sender"].as_u64().unwrap(),
        peer: v["peer"].as_u64().unwrap(),
        seq: v["seq"].as_u64().unwrap(),
    }
}

fn verdict(e: &WireError) -> &'static str {
    match e {
        WireError::Size => "size",
        WireError::Magic => "magic",
        WireError::Version(_) => "version",
        WireError::Kind(_) => "kind",
        WireError::Auth => "auth",
    }
}

/// The decoder for a datagram of its header's kind.
fn decode(key: &Key, d: &[u8]) -> Result<u8, WireError> {
    let (kind, ..) = wire::open(key, d)?;
    match kind {
        wire::KIND_SENSOR => wire::decode_sensor(key, d).map(|_| kind),
        wire::KIND_COMMAND => wire::decode_command(key, d).map(|_| kind),
        wire::KIND_CONTROL => wire::decode_control(key, d).map(|_| kind),
        wire::KIND_WEIGHTS => wire::decode_weights(key, d).map(|_| kind),
        k => Err(WireError::Kind(k)),
    }
}

#[test]
fn every_vector_decodes_to_its_verdict_and_valid_ones_encode_back() {
    let inputs = read("input/datagrams.json");
    let expected = read("expected/verdicts.json");
    let (inputs, expected) = (inputs.as_array().unwrap(), expected.as_array().unwrap());
    assert_eq!(inputs.len(), expected.len());
    assert!(inputs.len() >= 15);
    for (i, e) in inputs.iter().zip(expected) {
        let name = e["name"].as_str().unwrap();
        assert_eq!(i["name"], e["name"]);
        let key = Key::from_hex(i["key"].as_str().unwrap()).unwrap();
        let d = bytes(i["datagram"].as_str().unwrap());
        let got = decode(&key, &d);
        let want = e["verdict"].as_str().unwrap();
        match &got {
            Ok(_) => assert_eq!(want, "ok", "{name}"),
            Err(err) => {
                assert_eq!(verdict(err), want, "{name}");
                continue;
            }
        }
        let s = session(&e["session"]);
        match e["kind"].as_str().unwrap() {
            "sensor" => {
                let (gs, frame, report) = wire::decode_sensor(&key, &d).unwrap();
                let v = &e["frame"];
                let r = &v["report"];
                let want = SensorFrame {
                    seq: s.seq,
                    time: f(&v["time"]),
                    q: fs(&v["q"]),
                    qd: fs(&v["qd"]),
                    fsr: fs(&v["fsr"]),
                    wrench: std::array::from_fn(|k| fs(&v["wrench"][k])),
                    torque: fs(&v["torque"]),
                    status: v["status"].as_u64().unwrap() as u32,
                };
                let want_r = DeviceReport {
                    auth_failed: r["auth_failed"].as_u64().unwrap() as u32,
                    replayed: r["replayed"].as_u64().unwrap() as u32,
                    clamped: r["clamped"].as_u64().unwrap() as u32,
                    refused: r["refused"].as_u64().unwrap() as u32,
                    watchdog: r["watchdog"].as_u64().unwrap() as u32,
                };
                assert_eq!((gs, frame, report), (s, want, want_r), "{name}");
                let mut out = [0u8; wire::SENSOR_FRAME];
                wire::encode_sensor(&key, &s, &want, &want_r, &mut out);
                assert_eq!(out.as_slice(), d.as_slice(), "{name}: encoded back");
            }
            "command" => {
                let (gs, c, beat) = wire::decode_command(&key, &d).unwrap();
                let v = &e["command"];
                let torque: [f64; 4] = fs(&v["torque"]);
                assert_eq!(gs, s, "{name}");
                assert_eq!(c.time, f(&v["time"]));
                for (a, b) in c.torque.iter().zip(&torque) {
                    assert!(a == b || (a.is_nan() && b.is_nan()), "{name}: {a} vs {b}");
                }
                assert_eq!(c.mode, Mode::from_code(v["mode"].as_u64().unwrap() as u8));
                assert_eq!(u64::from(beat), v["heartbeat"].as_u64().unwrap());
                let mut out = [0u8; wire::COMMAND_FRAME];
                let cmd = Command {
                    seq: s.seq,
                    time: c.time,
                    torque,
                    mode: c.mode,
                };
                wire::encode_command(&key, &s, &cmd, beat, &mut out);
                assert_eq!(out.as_slice(), d.as_slice(), "{name}: encoded back");
            }
            "control" => {
                let (gs, op) = wire::decode_control(&key, &d).unwrap();
                let want = match e["op"].as_str().unwrap() {
                    "hello" => Control::Hello,
                    "arm" => Control::Arm,
                    "disarm" => Control::Disarm,
                    "emergency_stop" => Control::EmergencyStop,
                    o => panic!("{o}"),
                };
                assert_eq!((gs, op), (s, want), "{name}");
                let mut out = [0u8; wire::CONTROL_FRAME];
                wire::encode_control(&key, &s, op, &mut out);
                assert_eq!(out.as_slice(), d.as_slice(), "{name}: encoded back");
            }
            "weights" => {
                let (gs, u) = wire::decode_weights(&key, &d).unwrap();
                let sizes: Vec<usize> = e["sizes"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_u64().unwrap() as usize)
                    .collect();
                let w: Vec<f64> = e["weights"].as_array().unwrap().iter().map(f).collect();
                assert_eq!(gs, s);
                assert_eq!(u.update, e["update"].as_u64().unwrap());
                assert_eq!((&u.sizes, &u.weights), (&sizes, &w), "{name}");
                let mut out = [0u8; wire::MAX_FRAME];
                let n = wire::encode_weights(&key, &s, u.update, &sizes, &w, &mut out).unwrap();
                assert_eq!(&out[..n], d.as_slice(), "{name}: encoded back");
            }
            k => panic!("{k}"),
        }
    }
}

#[test]
fn the_sequence_window_gives_the_vectors_verdicts() {
    let v = read("expected/sequences.json");
    assert_eq!(v["span"].as_u64().unwrap(), SeqWindow::SPAN);
    let mut w = SeqWindow::default();
    for step in v["sequence"].as_array().unwrap() {
        let seq = step["seq"].as_u64().unwrap();
        let want = match step["verdict"].as_str().unwrap() {
            "new" => SeqVerdict::New {
                gap: step["gap"].as_u64().unwrap(),
            },
            "replay" => SeqVerdict::Replay,
            "out_of_window" => SeqVerdict::OutOfWindow,
            o => panic!("{o}"),
        };
        assert_eq!(w.accept(seq), want, "seq {seq}");
    }
}

#[test]
fn keys_are_never_printed_and_key_files_must_be_private() {
    let key = Key::from_hex(&"ab".repeat(32)).unwrap();
    assert_eq!(format!("{key:?}"), "Key(…)");
    assert!(Key::from_hex("abc").is_none());
    assert!(Key::from_hex(&"zz".repeat(32)).is_none());
    let dir = super::common::tmp();
    let p = dir.path().join("k.key");
    let made = Key::create(&p).unwrap();
    assert_eq!(Key::read(&p).unwrap(), made);
    // A second create does not overwrite it.
    assert!(Key::create(&p).is_err());
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o644)).unwrap();
        let e = Key::read(&p).unwrap_err().to_string();
        assert!(e.contains("k.key") && e.contains("chmod 600"), "{e}");
    }
}
