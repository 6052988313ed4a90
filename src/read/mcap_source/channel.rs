//! A mapped channel compiled: its decoder (CDR by the file's ros2msg
//! schema, or JSON) and, for each standardized channel the testbed maps
//! onto it, where the value is found.

use std::path::Path;

use crate::config::ingest_map::{Channel, Pick, TimeSource};
use crate::config::limits::Limits;
use crate::error::{Error, Result};
use crate::read::cdr::{Decoded, Plan};
use crate::read::mcap::{ros2_plan, ChannelDesc};

#[derive(Clone)]
pub(crate) enum Decoder {
    Cdr { plan: Plan, buf: Decoded },
    Json,
}

/// How one of a channel's mapped values is found.
#[derive(Clone)]
pub(crate) struct Target {
    pub channel: usize,
    pub field: String,
    pub slot: Option<usize>,
    pub pick: Pick,
    pub factor: f64,
    /// Resolved element index for `Pick::Name`, cached per name layout.
    pub index: Option<usize>,
}

/// A mapped channel's decoder and targets, and the names it last saw.
#[derive(Clone)]
pub(crate) struct ChannelState {
    pub topic: String,
    pub decoder: Decoder,
    pub targets: Vec<Target>,
    pub names_field: String,
    pub names_slot: Option<usize>,
    pub last_names: Vec<Vec<u8>>,
    pub stamp: Option<(usize, usize)>,
}

const STAMP_SEC: &str = "header.stamp.sec";
const STAMP_NANOSEC: &str = "header.stamp.nanosec";

/// Compiles a channel the testbed maps onto `mapped`, which are appended
/// to `all` (the targets index them there).
pub(crate) fn channel_state(
    path: &Path,
    desc: &ChannelDesc<'_>,
    mapped: &[Channel],
    names_field: &str,
    time: TimeSource,
    limits: &Limits,
    all: &mut Vec<Channel>,
) -> Result<ChannelState> {
    let topic = desc.topic;
    let base = all.len();
    all.extend(mapped.iter().cloned());
    let decoder = if desc.is_ros2() {
        let mut fields: Vec<&str> = mapped.iter().map(|c| c.field.as_str()).collect();
        let numeric = fields.clone();
        fields.extend([names_field, STAMP_SEC, STAMP_NANOSEC]);
        let plan = ros2_plan(path, desc, &fields, &numeric, limits)?;
        Decoder::Cdr {
            plan,
            buf: Decoded::default(),
        }
    } else if desc.msg_encoding == "json" {
        Decoder::Json
    } else {
        return Err(Error::in_field(
            path,
            topic,
            format!(
                "message encoding `{}` with schema encoding `{}` is not supported (cdr with ros2msg, or json)",
                desc.msg_encoding, desc.schema_encoding
            ),
        ));
    };
    let plan = match &decoder {
        Decoder::Cdr { plan, .. } => Some(plan),
        Decoder::Json => None,
    };
    let targets = mapped
        .iter()
        .enumerate()
        .map(|(i, c)| Target {
            channel: base + i,
            field: c.field.clone(),
            slot: plan.and_then(|p| p.num_slot(&c.field)),
            pick: c.pick.clone(),
            factor: c.factor,
            index: None,
        })
        .collect();
    let names_slot = plan.and_then(|p| p.str_slot(names_field));
    let stamp = match (time, plan) {
        (TimeSource::Header, Some(p)) => {
            match (p.num_slot(STAMP_SEC), p.num_slot(STAMP_NANOSEC)) {
                (Some(a), Some(b)) => Some((a, b)),
                _ => return Err(Error::in_field(
                    path,
                    topic,
                    "the testbed times samples by `header`, but this message has no header.stamp",
                )),
            }
        }
        _ => None,
    };
    Ok(ChannelState {
        topic: topic.to_owned(),
        decoder,
        targets,
        names_field: names_field.to_owned(),
        names_slot,
        last_names: Vec::new(),
        stamp,
    })
}
