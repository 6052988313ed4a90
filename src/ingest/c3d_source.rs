//! C3D files (motion-capture labs): model outputs such as Plug-in Gait's
//! joint angles (stored as points, `LKneeAngles` with x = flexion) and the
//! file's own foot strike / foot off events, read with the `c3dio` crate.
//!
//! c3dio 0.8 reads the event times (`EVENT:TIMES`) as zeros (its loop over
//! the [minutes, seconds] pairs runs `len % 2` times), so the times are read
//! here from the parameter section itself; labels and contexts come from
//! c3dio, in the same order. Floats are read as the file's processor type
//! stores them: IEEE little-endian (Intel), IEEE big-endian (MIPS), or DEC
//! (VAX F-float: the two 16-bit words swapped, and a value 4 times the IEEE
//! reading of those bytes, as the exponent bias differs by 2).
//!
//! ```yaml
//! ingest:
//!   rate_hz: 100
//!   c3d:
//!     unit: deg
//!     points: { "LHipAngles[0]": jointAngles.l_hip_y }   # label (any `subject:` prefix) and component
//!     events: true
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::{Error, Result};
use crate::format::events::GaitEvents;
use crate::ingest::align::Series;
use crate::ingest::map::{C3dMap, Channel, Pick, TopicMap};

/// Reads the `EVENT:TIMES` parameter (seconds) from a C3D file's bytes.
pub fn event_times(path: &Path, bytes: &[u8]) -> Result<Vec<f64>> {
    let bad = |m: &str| Error::in_field(path, "EVENT:TIMES", m.to_owned());
    let block = *bytes.first().ok_or_else(|| bad("empty file"))? as usize;
    let start = block
        .checked_sub(1)
        .ok_or_else(|| bad("no parameter section"))?
        * 512;
    let head = bytes
        .get(start..start + 4)
        .ok_or_else(|| bad("the parameter section is cut short"))?;
    #[derive(Clone, Copy, PartialEq)]
    enum Proc {
        Intel,
        Dec,
        Mips,
    }
    let proc = match head[3] {
        84 => Proc::Intel,
        85 => Proc::Dec,
        86 => Proc::Mips,
        other => return Err(bad(&format!("unknown processor type {other}"))),
    };
    let big = proc == Proc::Mips;
    let i16_at = |p: usize| {
        bytes.get(p..p + 2).map(|b| {
            if big {
                i16::from_be_bytes([b[0], b[1]])
            } else {
                i16::from_le_bytes([b[0], b[1]])
            }
        })
    };
    let mut groups: BTreeMap<i8, String> = BTreeMap::new();
    let mut params: Vec<(i8, String, usize)> = Vec::new();
    let mut p = start + 4;
    // Two passes in one: remember groups and every parameter's record position.
    while let Some(&n) = bytes.get(p) {
        let n = (n as i8).unsigned_abs() as usize;
        if n == 0 {
            break;
        }
        let id = *bytes
            .get(p + 1)
            .ok_or_else(|| bad("a parameter record is cut short"))? as i8;
        let name = bytes
            .get(p + 2..p + 2 + n)
            .ok_or_else(|| bad("a parameter name is cut short"))?;
        let name = String::from_utf8_lossy(name).trim().to_uppercase();
        let off_pos = p + 2 + n;
        let off = i16_at(off_pos).ok_or_else(|| bad("a parameter record is cut short"))?;
        if id < 0 {
            groups.insert(-id, name);
        } else {
            params.push((id, name, off_pos + 2));
        }
        if off <= 0 {
            break;
        }
        p = off_pos + off as usize;
    }
    let Some((&gid, _)) = groups.iter().find(|(_, n)| n.as_str() == "EVENT") else {
        return Ok(Vec::new());
    };
    let Some(&(_, _, at)) = params.iter().find(|(g, n, _)| *g == gid && n == "TIMES") else {
        return Ok(Vec::new());
    };
    let ty = *bytes.get(at).ok_or_else(|| bad("cut short"))? as i8;
    if ty != 4 {
        return Err(bad(&format!("type {ty}, expected floats (4)")));
    }
    let nd = *bytes.get(at + 1).ok_or_else(|| bad("cut short"))? as usize;
    let dims = bytes
        .get(at + 2..at + 2 + nd)
        .ok_or_else(|| bad("cut short"))?;
    let count: usize = dims.iter().map(|d| *d as usize).product();
    let data = bytes
        .get(at + 2 + nd..at + 2 + nd + 4 * count)
        .ok_or_else(|| bad("cut short"))?;
    let f: Vec<f64> = data
        .chunks_exact(4)
        .map(|c| {
            f64::from(match proc {
                Proc::Intel => f32::from_le_bytes([c[0], c[1], c[2], c[3]]),
                Proc::Mips => f32::from_be_bytes([c[0], c[1], c[2], c[3]]),
                Proc::Dec => f32::from_le_bytes([c[2], c[3], c[0], c[1]]) / 4.0,
            })
        })
        .collect();
    // [minutes, seconds] per event; the f32 read as the decimal it stands for.
    Ok(f.chunks_exact(2)
        .map(|m| (m[0] * 60.0 + m[1]) as f32)
        .map(|x| format!("{x}").parse().unwrap_or(f64::from(x)))
        .collect())
}

/// Mapped channels with their samples.
pub type Mapped = Vec<(Channel, Series)>;

/// The mapped point series and the file's events.
pub fn read_c3d(
    path: &Path,
    map: &C3dMap,
    map_file: &Path,
) -> Result<(Mapped, Option<GaitEvents>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let c3d = c3dio::C3d::from_bytes(&bytes)
        .map_err(|e| Error::in_field(path, "", format!("C3D: {e:?}")))?;
    let pts = &c3d.points;
    let rate = f64::from(pts.frame_rate);
    if !rate.is_finite() || rate <= 0.0 {
        return Err(Error::in_field(
            path,
            "POINT:RATE",
            format!("{rate} is not a frame rate"),
        ));
    }
    let first = f64::from(pts.first_frame.max(1)) - 1.0;
    let entry = TopicMap {
        topic: "c3d".into(),
        unit: map.unit,
        names: None,
        channels: map.points.clone(),
        optional: false,
    };
    let mut out = Vec::new();
    for c in entry.parsed(map_file, "ingest.c3d")? {
        let Pick::Index(k) = c.pick else {
            return Err(Error::in_field(
                map_file,
                format!("ingest.c3d.points.{}", c.field),
                "give the component: `Label[0]`, `[1]` or `[2]`",
            ));
        };
        let col = pts
            .labels
            .iter()
            .position(|l| {
                l.trim() == c.field || l.trim().rsplit(':').next() == Some(c.field.as_str())
            })
            .ok_or_else(|| {
                Error::in_field(
                    path,
                    c.field.as_str(),
                    format!(
                        "no such point label (the file has {})",
                        pts.labels.join(", ")
                    ),
                )
            })?;
        if k > 2 {
            return Err(Error::in_field(
                map_file,
                format!("ingest.c3d.points.{}", c.field),
                "a point has components 0, 1, 2",
            ));
        }
        let mut s = Series::default();
        for i in 0..pts.points.rows() {
            if let Some(m) = pts.points.get(i, col) {
                let v = f64::from(m.point[k]);
                if v.is_finite() {
                    s.t.push((first + i as f64) / rate);
                    s.v.push(v * c.factor);
                }
            }
        }
        out.push((c, s));
    }
    let events = if map.events {
        let times = event_times(path, &bytes)?;
        let mut ev = GaitEvents::default();
        for (e, t) in c3d.events.iter().zip(times) {
            let label = e.label.to_lowercase();
            let ctx = e.context.to_lowercase();
            let list = match (ctx.as_str(), label.as_str()) {
                ("left", "foot strike") => &mut ev.l_heel_strike,
                ("left", "foot off") => &mut ev.l_toe_off,
                ("right", "foot strike") => &mut ev.r_heel_strike,
                ("right", "foot off") => &mut ev.r_toe_off,
                _ => continue,
            };
            list.push(t);
        }
        for l in [
            &mut ev.l_heel_strike,
            &mut ev.l_toe_off,
            &mut ev.r_heel_strike,
            &mut ev.r_toe_off,
        ] {
            l.sort_by(f64::total_cmp);
        }
        Some(ev)
    } else {
        None
    };
    Ok((out, events))
}
