//! Schema parsing and schema-driven decoding, on a lab's custom message type.

use std::collections::BTreeMap;

use exobench::config::limits::Limits;
use exobench::format::{read_csv, TimeColumn};
use exobench::ingest::{ingest_mcap, IngestOptions, Source};
use exobench::read::cdr::{Decoded, Plan};
use exobench::read::ros2msg::{Arity, BaseType, Primitive, Registry};
use proptest::prelude::*;

use super::common::{tmp, write};

const CUSTOM: &str = "# A lab's exoskeleton state\n\
std_msgs/Header header\n\
int32 MODE_OFF=0\n\
int32 MODE_TORQUE = 1\n\
uint8 mode 1\n\
string<=16 label\n\
float32[3] hip_knee_ankle_left\n\
float64[<=8] insole\n\
Foot[2] feet\n\
bool ok\n\
================================================================================\n\
MSG: lab_msgs/Foot\n\
float64 load   # N\n\
int64 ticks\n\
================================================================================\n\
MSG: std_msgs/Header\n\
builtin_interfaces/Time stamp\n\
string frame_id\n\
================================================================================\n\
MSG: builtin_interfaces/Time\n\
int32 sec\n\
uint32 nanosec\n";

#[test]
fn parses_every_field_form() {
    let r = Registry::parse("lab_msgs/msg/ExoState", CUSTOM, &Limits::default()).unwrap();
    assert_eq!(r.root, "lab_msgs/ExoState");
    let f = &r.defs["lab_msgs/ExoState"].fields;
    let names: Vec<&str> = f.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "header",
            "mode",
            "label",
            "hip_knee_ankle_left",
            "insole",
            "feet",
            "ok"
        ],
        "constants take no space"
    );
    assert_eq!(f[2].base, BaseType::Primitive(Primitive::String));
    assert_eq!(
        (f[3].base.clone(), f[3].arity),
        (BaseType::Primitive(Primitive::F32), Arity::Fixed(3))
    );
    assert_eq!(f[4].arity, Arity::Sequence);
    assert_eq!(
        (f[5].base.clone(), f[5].arity),
        (BaseType::Message("lab_msgs/Foot".into()), Arity::Fixed(2))
    );
    let e = Registry::parse("a/B", "c/Missing x\n", &Limits::default()).unwrap_err();
    assert!(e.message.contains("c/Missing"), "{e:?}");
    let e = Registry::parse("a/B", "float64[x] y\n", &Limits::default()).unwrap_err();
    assert_eq!(e.line, 1);
}

/// Hand-encodes one ExoState in plain CDR.
fn encode(big: bool) -> Vec<u8> {
    let mut b: Vec<u8> = vec![0, if big { 0 } else { 1 }, 0, 0];
    let align = |b: &mut Vec<u8>, n: usize| {
        while !(b.len() - 4).is_multiple_of(n) {
            b.push(0)
        }
    };
    macro_rules! put {
        ($v:expr, $n:expr) => {{
            align(&mut b, $n);
            let v = $v;
            b.extend_from_slice(&if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            });
        }};
    }
    let string = |b: &mut Vec<u8>, s: &str| {
        while !(b.len() - 4).is_multiple_of(4) {
            b.push(0)
        }
        let n = s.len() as u32 + 1;
        b.extend_from_slice(&if big {
            n.to_be_bytes()
        } else {
            n.to_le_bytes()
        });
        b.extend_from_slice(s.as_bytes());
        b.push(0);
    };
    put!(12i32, 4);
    put!(500u32, 4);
    string(&mut b, "exo");
    b.push(1); // mode
    string(&mut b, "walk");
    for x in [0.5f32, 1.0, -0.25] {
        put!(x, 4);
    }
    put!(3u32, 4);
    for x in [10.0f64, 20.0, 30.0] {
        put!(x, 8);
    }
    for (load, ticks) in [(400.0f64, 7i64), (300.0, 8)] {
        put!(load, 8);
        put!(ticks, 8);
    }
    b.push(1);
    b
}

#[test]
fn decodes_both_byte_orders_and_rejects_short_messages() {
    let r = Registry::parse("lab_msgs/msg/ExoState", CUSTOM, &Limits::default()).unwrap();
    let plan = Plan::new(
        &r,
        &[
            "hip_knee_ankle_left",
            "insole",
            "feet.load",
            "header.stamp.sec",
            "label",
            "ok",
        ],
        &Limits::default(),
    )
    .unwrap();
    for big in [false, true] {
        let msg = encode(big);
        let mut d = Decoded::default();
        plan.decode(&msg, &mut d).unwrap();
        assert_eq!(
            d.nums[plan.num_slot("hip_knee_ankle_left").unwrap()],
            vec![0.5, 1.0, -0.25]
        );
        assert_eq!(
            d.nums[plan.num_slot("insole").unwrap()],
            vec![10.0, 20.0, 30.0]
        );
        assert_eq!(
            d.nums[plan.num_slot("feet.load").unwrap()],
            vec![400.0, 300.0]
        );
        assert_eq!(
            d.nums[plan.num_slot("header.stamp.sec").unwrap()],
            vec![12.0]
        );
        assert_eq!(d.nums[plan.num_slot("ok").unwrap()], vec![1.0]);
        let (a, z) = d.strs[plan.str_slot("label").unwrap()][0];
        assert_eq!(&msg[a..z], b"walk");
        for cut in 0..msg.len() {
            let e = plan.decode(&msg[..cut], &mut d).unwrap_err();
            assert!(e.offset <= cut, "{e:?}");
        }
    }
}

proptest! {
    #[test]
    fn random_bytes_never_panic_the_decoder(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
        let r = Registry::parse("lab_msgs/msg/ExoState", CUSTOM, &Limits::default()).unwrap();
        let plan = Plan::new(&r, &["insole", "feet.load", "label"], &Limits::default()).unwrap();
        let _ = plan.decode(&bytes, &mut Decoded::default());
    }

    #[test]
    fn random_schemas_never_panic_the_parser(text in "[a-z0-9_/\\[\\]<=# \\n]{0,200}") {
        let _ = Registry::parse("a/msg/B", &text, &Limits::default());
    }
}

/// A recording of a custom CDR type and a JSON channel, mapped by a testbed
/// file alone: a new lab needs YAML, not code.
#[test]
fn custom_types_and_json_channels_map_by_yaml() {
    let dir = tmp();
    let path = dir.path().join("subject_05_cond_01_run_01_session.mcap");
    {
        let f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut w = mcap::Writer::new(f).unwrap();
        let s = w
            .add_schema("lab_msgs/msg/ExoState", "ros2msg", CUSTOM.as_bytes())
            .unwrap();
        let j = w
            .add_schema("Angles", "jsonschema", br#"{"type":"object"}"#)
            .unwrap();
        let c1 = w
            .add_channel(s, "/lab/state", "cdr", &BTreeMap::new())
            .unwrap();
        let c2 = w
            .add_channel(j, "/lab/right", "json", &BTreeMap::new())
            .unwrap();
        let msg = encode(false);
        for i in 0..300u64 {
            let ns = i * 10_000_000;
            let h = |c| mcap::records::MessageHeader {
                channel_id: c,
                sequence: i as u32,
                log_time: ns,
                publish_time: ns,
            };
            w.write_to_known_channel(&h(c1), &msg).unwrap();
            let json = format!(
                r#"{{"name": ["hip", "knee", "ankle"], "deg": [{}, 2.0, 3.0]}}"#,
                i as f64 * 0.1
            );
            w.write_to_known_channel(&h(c2), json.as_bytes()).unwrap();
        }
        w.finish().unwrap();
    }
    let tb = std::fs::read_to_string(
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds/wearable_walker.yaml"),
    )
    .unwrap();
    let head = &tb[..tb.find("ingest:").unwrap()];
    let map = r#"ingest:
  mcap:
    - topic: /lab/state
      unit: deg
      channels: { "hip_knee_ankle_left[0]": jointAngles.l_hip_y, "hip_knee_ankle_left[1]": jointAngles.l_knee_y, "hip_knee_ankle_left[2]": -jointAngles.l_ankle_y }
    - topic: /lab/right
      unit: deg
      channels: { "deg[hip]": jointAngles.r_hip_y, "deg[knee]": jointAngles.r_knee_y, "deg[ankle]": jointAngles.r_ankle_y }
"#;
    let tbp = write(dir.path(), "lab.yaml", &format!("{head}{map}"));
    let out = tmp();
    let o = IngestOptions {
        out: out.path().to_path_buf(),
        salvage: false,
        force: false,
        min_segment_s: 1.0,
    };
    let r = ingest_mcap(&path, &Source::load(&tbp).unwrap(), &o).unwrap();
    assert_eq!(r.runs, vec!["subject_05_cond_01_run_01"]);
    let t = read_csv(
        &out.path().join("subject_05_cond_01_run_01_jointAngles.csv"),
        TimeColumn::Required,
    )
    .unwrap()
    .table;
    assert_eq!(t.len(), 300);
    assert_eq!(t.column("l_knee_y").unwrap()[5], 1.0);
    assert_eq!(t.column("l_ankle_y").unwrap()[5], 0.25, "the sign flip");
    assert!((t.column("r_hip_y").unwrap()[100] - 10.0).abs() < 1e-9);
    assert_eq!(t.column("r_ankle_y").unwrap()[100], 3.0);
}

/// A type without fields takes the one byte ROS 2 writes for it (as
/// Foxglove's reader reads it), alone or in arrays of any length, and a
/// recursive type or a fixed array of no elements is refused.
#[test]
fn empty_types_take_a_byte_and_bad_shapes_are_refused() {
    let text = "lab/Empty one\nlab/Empty[3] three\nfloat64 x\nlab/Empty[1000000000000] huge\n\
                ====\nMSG: lab/Empty\n";
    let limits = Limits::default();
    let r = Registry::parse("lab/msg/WithEmpty", text, &limits).unwrap();
    let plan = Plan::new(&r, &["x"], &limits).unwrap();
    // 4 one-byte empties, padding to 8, then x.
    let mut msg = vec![0u8, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0];
    msg.extend(2.5f64.to_le_bytes());
    msg.extend([0u8; 3]);
    let mut d = Decoded::default();
    let e = plan.decode(&msg, &mut d).unwrap_err();
    assert_eq!(d.nums[plan.num_slot("x").unwrap()], vec![2.5]);
    assert!(
        e.field == "huge" && e.message.contains("1000000000000 more bytes"),
        "{e:?}"
    );
    let e = Registry::parse("a/B", "a/C c\n===\nMSG: a/C\na/B b\n", &limits).unwrap_err();
    assert!(e.message.contains("recursive"), "{e:?}");
    let e = Registry::parse("a/B", "float64[0] z\n", &limits).unwrap_err();
    assert_eq!((e.line, e.field.as_str()), (1, "z"));
    let deep = Limits {
        schema_depth: 2,
        ..limits
    };
    let e = Registry::parse(
        "a/B",
        "a/C c\n===\nMSG: a/C\na/D d\n===\nMSG: a/D\nint8 x\n",
        &deep,
    )
    .unwrap_err();
    assert_eq!(e.budget, Some("schema_depth"), "{e:?}");
    let few = Limits {
        decoder_nodes: 2,
        ..limits
    };
    let r = Registry::parse("a/B", "int8 a\nint8 b\nint8 c\n", &few).unwrap();
    let e = Plan::new(&r, &["a"], &few).unwrap_err();
    assert!(e.field == "c" && e.budget == Some("decoder_nodes"), "{e:?}");
}

/// Every built-in type's RIHS01 hash equals the one an independent
/// implementation computes (PyPI's ros2-pyterfaces, `tests/ros2/type_hash.py`),
/// `rmw_dds_common/msg/ParticipantEntitiesInfo`'s among them, with its
/// bounded strings, fixed array and nested sequences.
#[test]
fn type_hashes_equal_an_independent_implementation() {
    use exobench::read::ros2types::BUILT_IN;
    use exobench::read::type_hash::type_hash;
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ros2/type_hash.py");
    let names: Vec<&str> = BUILT_IN.iter().map(|(n, _)| *n).collect();
    let out = std::process::Command::new("python3")
        .arg(&script)
        .args(&names)
        .output();
    let out = match out {
        Ok(o) if o.status.success() => String::from_utf8(o.stdout).unwrap(),
        Ok(o) => {
            let why = String::from_utf8_lossy(&o.stderr);
            super::skip::skip(
                &format!(
                    "ros2-pyterfaces, an independent RIHS01 implementation ({})",
                    why.lines().last().unwrap_or("")
                ),
                "pip install ros2-pyterfaces==0.3.0",
            );
            return;
        }
        Err(e) => {
            super::skip::skip(&format!("python3 ({e})"), "apt-get install python3");
            return;
        }
    };
    let theirs: BTreeMap<&str, &str> = out.lines().filter_map(|l| l.split_once(' ')).collect();
    assert_eq!(theirs.len(), BUILT_IN.len(), "{out}");
    for (name, def) in BUILT_IN {
        assert_eq!(
            type_hash(name, def).unwrap(),
            theirs[name],
            "{name}: exobench's hash differs from ros2-pyterfaces'"
        );
    }
}
