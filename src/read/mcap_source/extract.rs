//! A mapped message's values taken out: decoded, picked by index or by
//! name, scaled, checked finite and stored with their time, all of a
//! message's targets or none.

use std::path::Path;

use super::channel::{ChannelState, Decoder, Target};
use crate::config::ingest_map::Pick;
use crate::error::{Error, Place, Result};
use crate::read::mcap::decode_error;

/// Samples as decoded: absolute times in ns (exact) and values.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Raw {
    pub ns: Vec<u64>,
    pub v: Vec<f64>,
}

fn json_path<'a>(v: &'a serde_json::Value, path: &str) -> Option<&'a serde_json::Value> {
    path.split('.').try_fold(v, |v, k| v.get(k))
}

pub(crate) fn extract(
    path: &Path,
    st: &mut ChannelState,
    record: usize,
    log_time: u64,
    msg: &[u8],
    series: &mut [Raw],
    json_buf: &mut Vec<f64>,
) -> Result<()> {
    let topic = st.topic.as_str();
    let fail = |field: &str, m: String| {
        Error::content(path, Place::Record(record), format!("{topic}.{field}"), m)
    };
    let mut ns = log_time;
    match &mut st.decoder {
        Decoder::Cdr { plan, buf } => {
            plan.decode(msg, buf)
                .map_err(|e| decode_error(path, record, topic, &e))?;
            if let Some((a, b)) = st.stamp {
                let (s, n) = (
                    buf.nums[a].first().copied().unwrap_or(0.0),
                    buf.nums[b].first().copied().unwrap_or(0.0),
                );
                ns = stamp_ns(s, n).map_err(|(field, m)| fail(field, m))?;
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
            for (i, t) in st.targets.iter().enumerate() {
                let vals = &buf.nums[t.slot.unwrap_or(0)];
                store(series, t, vals, t.index, ns, &names, &fail)
                    .inspect_err(|_| unstore(series, &st.targets[..i]))?;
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
            for (i, t) in st.targets.iter().enumerate() {
                json_buf.clear();
                let found = match json_path(&v, &t.field) {
                    Some(serde_json::Value::Number(n)) => {
                        json_buf.push(n.as_f64().unwrap_or(f64::NAN));
                        Ok(())
                    }
                    Some(serde_json::Value::Array(a)) => {
                        json_buf.extend(a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)));
                        Ok(())
                    }
                    Some(serde_json::Value::Null) => {
                        json_buf.push(f64::NAN);
                        Ok(())
                    }
                    _ => Err(fail(
                        &t.field,
                        "no such numeric field in the JSON message".into(),
                    )),
                };
                let idx = match &t.pick {
                    Pick::Name(n) => names.iter().position(|x| x == n),
                    _ => None,
                };
                found
                    .and_then(|()| {
                        store(
                            series,
                            t,
                            json_buf,
                            idx,
                            ns,
                            &|| format!("`{}` ({})", st.names_field, names.join(", ")),
                            &fail,
                        )
                    })
                    .inspect_err(|_| unstore(series, &st.targets[..i]))?;
            }
        }
    }
    Ok(())
}

/// A header stamp in ns, checked: whole seconds from 0 on, nanoseconds
/// below 1e9, and a sum that fits in u64 (a lab's schema may declare the
/// fields wider than ROS 2's int32 / uint32). Errors name the field.
fn stamp_ns(sec: f64, nanosec: f64) -> std::result::Result<u64, (&'static str, String)> {
    if !(sec >= 0.0 && sec.fract() == 0.0 && sec < u64::MAX as f64) {
        return Err((
            "header.stamp.sec",
            format!("{sec} is not a time in whole seconds from 0"),
        ));
    }
    if !(nanosec >= 0.0 && nanosec.fract() == 0.0 && nanosec < 1e9) {
        return Err((
            "header.stamp.nanosec",
            format!("{nanosec} is not in 0..1e9"),
        ));
    }
    (sec as u64)
        .checked_mul(1_000_000_000)
        .and_then(|s| s.checked_add(nanosec as u64))
        .ok_or_else(|| {
            (
                "header.stamp.sec",
                format!("{sec} s does not fit in 64-bit nanoseconds"),
            )
        })
}

/// Picks a target's value out of its field's values and stores it, scaled;
/// a missing element or a non-finite value is an error naming the field.
#[inline]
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

/// Takes back the samples one message stored before a later target of it
/// failed: a message's targets are stored all or none, so they keep the
/// same timestamps (the streaming preparation relies on it).
fn unstore(series: &mut [Raw], done: &[Target]) {
    for t in done {
        let s = &mut series[t.channel];
        s.ns.pop();
        s.v.pop();
    }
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

#[inline]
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
