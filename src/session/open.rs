//! The device a session runs on: opened before anything is recorded,
//! what opening it set up said and kept, and whether it may be armed.

use std::collections::BTreeMap;

use super::{DriveOptions, PhaseSource, Source};
use crate::config::testbed::Testbed;
use crate::error::{Error, Result};
use crate::names::meta;
use crate::transport::Opened;

/// The transport's device, opened, if the session runs on one, and the
/// device's name in the recording.
pub(super) fn open_device(
    opts: &DriveOptions,
    testbed: &Testbed,
) -> Result<(Option<Opened>, String)> {
    Ok(match &opts.source {
        Source::Device(spec) => {
            let given = crate::transport::Given {
                secret: opts.secret.as_deref(),
                interface: opts.ros2_interface.as_deref(),
                node: opts.ros2_node.as_deref(),
            };
            let o = crate::transport::registry::open(spec.as_deref(), testbed, given)?;
            let name = o.name.clone();
            (Some(o), name)
        }
        Source::Replay(p) => (None, format!("replay:{}", p.display())),
        Source::Sim { .. } => (None, "sim".to_owned()),
    })
}

/// What opening the device set up, said before the session: each note
/// printed and kept in the metadata `md`, with whether the session is on
/// a bench and the channels a replay fills. Whether arming must wait for a bench.
pub(super) fn said(
    opts: &DriveOptions,
    opened: Option<&Opened>,
    md: &mut BTreeMap<String, String>,
) -> Result<bool> {
    let notes = opened.map_or(&[][..], |o| &o.notes[..]);
    for n in notes {
        eprintln!("drive: {n}");
    }
    if !notes.is_empty() {
        md.insert(meta::DEVICE_NOTES.into(), notes.join("\n"));
    }
    if opened.is_some_and(|o| o.holds_until_armed) {
        md.insert(meta::HOLDS_UNTIL_ARMED.into(), "true".into());
    }
    let replayed = opened.and_then(|o| o.replayed.clone());
    let bench_only = bench_only(opts, replayed.as_deref())?;
    if opts.bench {
        md.insert(
            meta::BENCH.into(),
            replayed
                .as_deref()
                .map_or("no channel replayed".into(), |r| format!("replayed: {r}")),
        );
    }
    Ok(bench_only)
}

/// Whether arming must wait for a bench: some channels come from a
/// replay and the session is not on a bench. Asked to arm at the start then,
/// the session is refused, naming them.
fn bench_only(opts: &DriveOptions, replayed: Option<&str>) -> Result<bool> {
    match replayed {
        Some(r) if opts.bench => {
            eprintln!(
                "drive: on a bench: channels from a replay ({r}); nobody may wear the device"
            );
            Ok(false)
        }
        Some(r) if opts.arm => Err(Error::BenchOnly {
            channels: r.to_owned(),
        }),
        Some(r) => {
            eprintln!("drive: channels from a replay ({r}): arming is refused, not on a bench");
            Ok(true)
        }
        None => Ok(false),
    }
}

/// Whether the device can run the controller onboard, on a network.
pub(super) fn onboard_possible(
    opts: &DriveOptions,
    opened: Option<&mut Opened>,
    source: &dyn PhaseSource,
) -> Result<()> {
    if opened.is_none_or(|o| o.device.onboard().is_none()) {
        return Err(Error::Usage(
            "an onboard controller: this device runs none of its own".into(),
        ));
    }
    if source.network().is_none() && !opts.online {
        return Err(Error::Usage(
            "an onboard controller runs a network: give an MLP model, or train online".into(),
        ));
    }
    Ok(())
}
