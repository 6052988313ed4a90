//! Reading MCAP recordings: streamed record by record (memory bounded by a
//! chunk, not the file), channels decoded from the schema the file stores
//! (`ros2msg` with CDR, or `jsonschema` with JSON), mapped onto standardized
//! channels by the testbed's [`IngestMap`].

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Read;
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

/// Largest record (or decompressed chunk) accepted, bytes.
pub const RECORD_LIMIT: usize = 256 << 20;

use crate::error::{Error, Place, Result};
use crate::ingest::cdr::{Decoded, Plan};
use crate::ingest::map::{Channel, IngestMap, Pick, TimeSource};
use crate::ingest::ros2msg::Registry;

/// Samples of one standardized channel: time (s from the first mapped
/// message) and value in standardized units.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    /// Times, s, in file order.
    pub t: Vec<f64>,
    /// Values.
    pub v: Vec<f64>,
}

/// Samples as decoded: absolute times in ns (exact) and values.
#[derive(Debug, Clone, Default, PartialEq)]
struct Raw {
    ns: Vec<u64>,
    v: Vec<f64>,
}

/// Seconds from the earliest mapped sample; differences are taken in integer
/// nanoseconds, as f64 cannot hold epoch nanoseconds exactly.
fn to_series(raw: Vec<Raw>) -> (Vec<Series>, Option<u64>) {
    let t0 = raw.iter().filter_map(|r| r.ns.iter().min()).min().copied();
    let base = t0.unwrap_or(0) as i128;
    let series = raw
        .into_iter()
        .map(|r| Series {
            t: r.ns
                .iter()
                .map(|&n| (n as i128 - base) as f64 * 1e-9)
                .collect(),
            v: r.v,
        })
        .collect();
    (series, t0)
}

/// What a recording's topic held.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TopicInfo {
    /// Schema name.
    pub schema: String,
    /// Message encoding.
    pub encoding: String,
    /// Messages read.
    pub messages: u64,
}

/// Everything read from one recording.
#[derive(Debug, Clone, Default)]
pub struct McapData {
    /// One series per mapped channel, in the order of `channels`.
    pub series: Vec<Series>,
    /// The mapped channels.
    pub channels: Vec<Channel>,
    /// Every topic in the file.
    pub topics: BTreeMap<String, TopicInfo>,
    /// File metadata records, merged.
    pub metadata: BTreeMap<String, String>,
    /// Absolute time of the first mapped message, ns.
    pub start_ns: Option<u64>,
    /// Where a salvaged file was cut, in words.
    pub cut: Option<String>,
    /// Messages in the file.
    pub messages: u64,
}

enum Decoder {
    Cdr { plan: Plan, buf: Decoded },
    Json,
}

/// How one of a channel's mapped values is found.
struct Target {
    channel: usize,
    field: String,
    slot: Option<usize>,
    pick: Pick,
    factor: f64,
    /// Resolved element index for `Pick::Name`, cached per name layout.
    index: Option<usize>,
}

struct ChannelState {
    topic: String,
    decoder: Decoder,
    targets: Vec<Target>,
    names_field: String,
    names_slot: Option<usize>,
    last_names: Vec<Vec<u8>>,
    stamp: Option<(usize, usize)>,
    record: u64,
}

fn mcap_error(path: &Path, at: u64, e: &mcap::McapError) -> Error {
    Error::content(path, Place::File, "", format!("MCAP: {e} (near byte {at})"))
}

/// Reads a recording. With `salvage`, a structural error (a cut, a bad CRC)
/// ends the reading, keeps everything before it and says where it was.
pub fn read_mcap(path: &Path, map: &IngestMap, map_file: &Path, salvage: bool) -> Result<McapData> {
    let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
    // CRCs are checked (a damaged chunk is an error, not garbage), and no
    // record may claim more than RECORD_LIMIT bytes, so a corrupt length
    // cannot make the reader allocate without bound.
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(RECORD_LIMIT),
    );
    let mut data = McapData::default();
    let mut schemas: BTreeMap<u16, (String, String, Vec<u8>)> = BTreeMap::new();
    // Indexed by channel id: per-message lookups must be cheap.
    let mut states: Vec<Option<ChannelState>> = Vec::new();
    let mut channels_by_topic: BTreeMap<String, Vec<Channel>> = BTreeMap::new();
    let mut names_by_topic: BTreeMap<String, String> = BTreeMap::new();
    for (i, t) in map.mcap.iter().enumerate() {
        let parsed = t.parsed(map_file, &format!("ingest.mcap[{i}]"))?;
        channels_by_topic
            .entry(t.topic.clone())
            .or_default()
            .extend(parsed);
        names_by_topic.insert(
            t.topic.clone(),
            t.names.clone().unwrap_or_else(|| "name".into()),
        );
    }
    let mut topic_of: BTreeMap<u16, String> = BTreeMap::new();
    let mut counts: Vec<u64> = Vec::new();
    let mut raw: Vec<Raw> = Vec::new();
    let mut fed: u64 = 0;
    let mut json_buf = Vec::new();
    loop {
        let Some(ev) = reader.next_event() else { break };
        let ev = match ev {
            Ok(e) => e,
            Err(e) => {
                if salvage {
                    data.cut = Some(format!(
                        "{e} near byte {fed}; {} messages kept",
                        data.messages
                    ));
                    break;
                }
                return Err(mcap_error(path, fed, &e));
            }
        };
        match ev {
            LinearReadEvent::ReadRequest(n) => {
                let got = file
                    .read(reader.insert(n))
                    .map_err(|e| Error::io(path, e))?;
                fed += got as u64;
                reader.notify_read(got);
            }
            LinearReadEvent::Record { data: body, opcode } => {
                let rec = match mcap::parse_record(opcode, body) {
                    Ok(r) => r,
                    Err(e) if salvage => {
                        data.cut = Some(format!(
                            "{e} near byte {fed}; {} messages kept",
                            data.messages
                        ));
                        break;
                    }
                    Err(e) => return Err(mcap_error(path, fed, &e)),
                };
                match rec {
                    Record::Schema { header, data: sd } => {
                        schemas.insert(
                            header.id,
                            (
                                header.name.clone(),
                                header.encoding.clone(),
                                sd.into_owned(),
                            ),
                        );
                    }
                    Record::Channel(ch) => {
                        let (schema, enc) = schemas
                            .get(&ch.schema_id)
                            .map(|s| (s.0.clone(), s.1.clone()))
                            .unwrap_or_default();
                        topic_of.insert(ch.id, ch.topic.clone());
                        // Channels may be repeated (in chunks, in the summary): keep the counts.
                        data.topics
                            .entry(ch.topic.clone())
                            .or_insert_with(|| TopicInfo {
                                schema: schema.clone(),
                                encoding: ch.message_encoding.clone(),
                                messages: 0,
                            });
                        let Some(mapped) = channels_by_topic.get(&ch.topic) else {
                            continue;
                        };
                        if states.get(ch.id as usize).is_some_and(Option::is_some) {
                            continue;
                        }
                        let names_field = names_by_topic[&ch.topic].clone();
                        let desc = ChannelDesc {
                            topic: &ch.topic,
                            msg_encoding: &ch.message_encoding,
                            schema_encoding: &enc,
                            schema_name: &schema,
                            schema: schemas.get(&ch.schema_id).map(|s| s.2.as_slice()),
                        };
                        let state = channel_state(
                            path,
                            &desc,
                            mapped,
                            &names_field,
                            map.time,
                            &mut data.channels,
                        )?;
                        for _ in 0..state.targets.len() {
                            raw.push(Raw::default());
                        }
                        if states.len() <= ch.id as usize {
                            states.resize_with(ch.id as usize + 1, || None);
                        }
                        states[ch.id as usize] = Some(state);
                    }
                    Record::Metadata(m) => data.metadata.extend(m.metadata),
                    Record::Message { header, data: msg } => {
                        data.messages += 1;
                        let id = header.channel_id as usize;
                        if counts.len() <= id {
                            counts.resize(id + 1, 0);
                        }
                        counts[id] += 1;
                        let Some(Some(st)) = states.get_mut(id) else {
                            continue;
                        };
                        st.record += 1;
                        extract(path, st, header.log_time, &msg, &mut raw, &mut json_buf)?;
                    }
                    _ => {}
                }
            }
        }
    }
    for (id, topic) in &topic_of {
        if let (Some(n), Some(info)) = (counts.get(*id as usize), data.topics.get_mut(topic)) {
            info.messages += n;
        }
    }
    for topic in channels_by_topic.keys() {
        let optional = map
            .mcap
            .iter()
            .filter(|t| &t.topic == topic)
            .all(|t| t.optional);
        if !data.topics.contains_key(topic) && !optional {
            let have: Vec<&String> = data.topics.keys().collect();
            return Err(Error::in_field(
                path,
                topic.as_str(),
                format!(
                    "the testbed maps this topic, but the recording has none (it has {have:?})"
                ),
            ));
        }
    }
    (data.series, data.start_ns) = to_series(raw);
    Ok(data)
}

/// A channel as the recording declares it.
struct ChannelDesc<'a> {
    topic: &'a str,
    msg_encoding: &'a str,
    schema_encoding: &'a str,
    schema_name: &'a str,
    schema: Option<&'a [u8]>,
}

fn channel_state(
    path: &Path,
    desc: &ChannelDesc<'_>,
    mapped: &[Channel],
    names_field: &str,
    time: TimeSource,
    all: &mut Vec<Channel>,
) -> Result<ChannelState> {
    let ChannelDesc {
        topic,
        msg_encoding,
        schema_encoding,
        schema_name,
        schema,
    } = *desc;
    let base = all.len();
    all.extend(mapped.iter().cloned());
    let mut fields: Vec<&str> = mapped.iter().map(|c| c.field.as_str()).collect();
    fields.push(names_field);
    fields.push("header.stamp.sec");
    fields.push("header.stamp.nanosec");
    let decoder = match (msg_encoding, schema_encoding) {
        ("cdr", "ros2msg") => {
            let text = std::str::from_utf8(schema.unwrap_or(&[]))
                .map_err(|_| Error::in_field(path, topic, "the ros2msg schema is not UTF-8 text"))?;
            let reg = Registry::parse(schema_name, text).map_err(|e| {
                Error::in_field(path, topic, format!("schema `{schema_name}`, line {}: {}", e.line, e.message))
            })?;
            let plan = Plan::new(&reg, &fields);
            for c in mapped {
                if plan.num_slot(&c.field).is_none() {
                    return Err(Error::in_field(
                        path,
                        format!("{topic}.{}", c.field),
                        format!("the message type `{schema_name}` has no numeric field `{}`", c.field),
                    ));
                }
            }
            Decoder::Cdr { plan, buf: Decoded::default() }
        }
        ("json", _) => Decoder::Json,
        (m, s) => {
            return Err(Error::in_field(
                path,
                topic,
                format!("message encoding `{m}` with schema encoding `{s}` is not supported (cdr with ros2msg, or json)"),
            ))
        }
    };
    let (targets, names_slot, stamp) = match &decoder {
        Decoder::Cdr { plan, .. } => (
            mapped
                .iter()
                .enumerate()
                .map(|(i, c)| Target {
                    channel: base + i,
                    field: c.field.clone(),
                    slot: plan.num_slot(&c.field),
                    pick: c.pick.clone(),
                    factor: c.factor,
                    index: None,
                })
                .collect(),
            plan.str_slot(names_field),
            match (
                time,
                plan.num_slot("header.stamp.sec"),
                plan.num_slot("header.stamp.nanosec"),
            ) {
                (TimeSource::Header, Some(a), Some(b)) => Some((a, b)),
                (TimeSource::Header, _, _) => return Err(Error::in_field(
                    path,
                    topic,
                    "the testbed times samples by `header`, but this message has no header.stamp",
                )),
                _ => None,
            },
        ),
        Decoder::Json => (
            mapped
                .iter()
                .enumerate()
                .map(|(i, c)| Target {
                    channel: base + i,
                    field: c.field.clone(),
                    slot: None,
                    pick: c.pick.clone(),
                    factor: c.factor,
                    index: None,
                })
                .collect(),
            None,
            None,
        ),
    };
    Ok(ChannelState {
        topic: topic.to_owned(),
        decoder,
        targets,
        names_field: names_field.to_owned(),
        names_slot,
        last_names: Vec::new(),
        stamp,
        record: 0,
    })
}

fn json_path<'a>(v: &'a serde_json::Value, path: &str) -> Option<&'a serde_json::Value> {
    path.split('.').try_fold(v, |v, k| v.get(k))
}

fn extract(
    path: &Path,
    st: &mut ChannelState,
    log_time: u64,
    msg: &[u8],
    series: &mut [Raw],
    json_buf: &mut Vec<f64>,
) -> Result<()> {
    let record = st.record as usize - 1;
    let topic = st.topic.as_str();
    let fail = |field: &str, m: String| {
        Error::content(path, Place::Record(record), format!("{topic}.{field}"), m)
    };
    let mut ns = log_time;
    match &mut st.decoder {
        Decoder::Cdr { plan, buf } => {
            plan.decode(msg, buf).map_err(|e| {
                fail(
                    &e.field,
                    format!(
                        "the message bytes do not match its schema at byte {}: {}",
                        e.offset, e.message
                    ),
                )
            })?;
            if let Some((a, b)) = st.stamp {
                let (s, n) = (
                    buf.nums[a].first().copied().unwrap_or(0.0),
                    buf.nums[b].first().copied().unwrap_or(0.0),
                );
                ns = (s.max(0.0) as u64) * 1_000_000_000 + n.max(0.0) as u64;
            }
            // Names changed since the last message: resolve `path[name]` again.
            if let Some(ns_slot) = st.names_slot {
                let names = &buf.strs[ns_slot];
                let same = names.len() == st.last_names.len()
                    && names
                        .iter()
                        .zip(&st.last_names)
                        .all(|(r, n)| &msg[r.0..r.1] == n.as_slice());
                if !same {
                    st.last_names = names.iter().map(|r| msg[r.0..r.1].to_vec()).collect();
                    for t in &mut st.targets {
                        if let Pick::Name(n) = &t.pick {
                            t.index = st.last_names.iter().position(|x| x == n.as_bytes());
                        }
                    }
                }
            }
            let names = || {
                let n: Vec<String> = st
                    .last_names
                    .iter()
                    .map(|n| String::from_utf8_lossy(n).into_owned())
                    .collect();
                format!("`{}` ({})", st.names_field, n.join(", "))
            };
            for t in &st.targets {
                let vals = &buf.nums[t.slot.unwrap_or(0)];
                store(series, t, vals, t.index, ns, &names, &fail)?;
            }
        }
        Decoder::Json => {
            let v: serde_json::Value = serde_json::from_slice(msg)
                .map_err(|e| fail("", format!("not valid JSON: {e}")))?;
            let names: Vec<String> = json_path(&v, &st.names_field)
                .and_then(|n| n.as_array())
                .map(|a| {
                    a.iter()
                        .filter_map(|s| s.as_str().map(str::to_owned))
                        .collect()
                })
                .unwrap_or_default();
            for t in &st.targets {
                json_buf.clear();
                match json_path(&v, &t.field) {
                    Some(serde_json::Value::Number(n)) => {
                        json_buf.push(n.as_f64().unwrap_or(f64::NAN))
                    }
                    Some(serde_json::Value::Array(a)) => {
                        json_buf.extend(a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)))
                    }
                    Some(serde_json::Value::Null) => json_buf.push(f64::NAN),
                    _ => {
                        return Err(fail(
                            &t.field,
                            "no such numeric field in the JSON message".into(),
                        ))
                    }
                }
                let idx = match &t.pick {
                    Pick::Name(n) => names.iter().position(|x| x == n),
                    _ => None,
                };
                store(
                    series,
                    t,
                    json_buf,
                    idx,
                    ns,
                    &|| format!("`{}` ({})", st.names_field, names.join(", ")),
                    &fail,
                )?;
            }
        }
    }
    Ok(())
}

/// Picks a target's value out of its field's values and stores it, scaled;
/// a missing element or a non-finite value is an error naming the field.
fn store(
    series: &mut [Raw],
    t: &Target,
    vals: &[f64],
    index: Option<usize>,
    ns: u64,
    names: &dyn Fn() -> String,
    fail: &dyn Fn(&str, String) -> Error,
) -> Result<()> {
    let v = pick(vals, &t.pick, index)
        .ok_or_else(|| fail(&t.field, missing_message(&t.pick, vals.len(), names)))?;
    push(series, t.channel, ns, v * t.factor, &|m| fail(&t.field, m))
}

/// Why a selector found no value; `names` describes the names array (only
/// built when a name was missing).
fn missing_message(p: &Pick, n: usize, names: &dyn Fn() -> String) -> String {
    match p {
        Pick::Scalar => format!("expected one value, found {n}"),
        Pick::Index(i) => format!("no element {i}: the field has {n}"),
        Pick::Name(name) => format!("no element named `{name}` in {}", names()),
    }
}

fn pick(vals: &[f64], p: &Pick, index: Option<usize>) -> Option<f64> {
    match p {
        Pick::Scalar => (vals.len() == 1).then(|| vals[0]),
        Pick::Index(i) => vals.get(*i).copied(),
        Pick::Name(_) => index.and_then(|i| vals.get(i).copied()),
    }
}

fn push(
    series: &mut [Raw],
    channel: usize,
    t: u64,
    v: f64,
    fail: &dyn Fn(String) -> Error,
) -> Result<()> {
    if !v.is_finite() {
        return Err(fail(format!("value {v} is not a finite number")));
    }
    let s = &mut series[channel];
    s.ns.push(t);
    s.v.push(v);
    Ok(())
}
