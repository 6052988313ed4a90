//! C3D files (motion-capture labs): model outputs such as Plug-in Gait's
//! joint angles (stored as points, `LKneeAngles` with x = flexion) and the
//! file's own foot strike / foot off events.
//!
//! ```yaml
//! ingest:
//!   rate_hz: 100
//!   c3d:
//!     unit: deg
//!     points: { "LHipAngles[0]": jointAngles.l_hip_y }   # label (any `subject:` prefix) and component
//!     events: true
//! ```
//!
//! Read here, not with the `c3dio` crate: c3dio 0.8 trusts the header (it
//! allocates the frames promised, and a file cut short silently gives
//! fewer), indexes parameter records without bounds checks (a crafted file
//! panics it), multiplies untrusted dimensions unchecked, and reads the
//! event times as zeros (its loop over the [minutes, seconds] pairs runs
//! `len % 2` times). This reader takes only what ingestion needs (the
//! header, the parameter records, point data, events), every offset and
//! product checked against the bytes present, and the test suite compares
//! it with c3dio on a real file.
//!
//! Numbers are read as the file's processor type stores them: IEEE
//! little-endian (Intel), IEEE big-endian (MIPS), or DEC (VAX F-float: the
//! two 16-bit words swapped, and a value 4 times the IEEE reading of those
//! bytes, as the exponent bias differs by 2). Points are float32 or int16
//! times `|POINT:SCALE|` (a negative scale in the header means float). A
//! point whose residual is negative is invalid (the C3D convention) and
//! gives no sample.

use std::path::Path;

use crate::config::ingest_map::{C3dMap, Channel, Pick, TopicMap};
use crate::error::{Error, Place, Result};
use crate::format::events::GaitEvents;
use crate::read::align::Series;

/// A C3D file's processor type: how its numbers are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Proc {
    /// IEEE little-endian.
    Intel,
    /// DEC (VAX) floats, little-endian integers.
    Dec,
    /// IEEE big-endian.
    Mips,
}

impl Proc {
    /// From the fourth byte of the parameter section.
    fn of(b: u8) -> Option<Proc> {
        match b {
            84 => Some(Proc::Intel),
            85 => Some(Proc::Dec),
            86 => Some(Proc::Mips),
            _ => None,
        }
    }

    fn u16(self, b: [u8; 2]) -> u16 {
        match self {
            Proc::Mips => u16::from_be_bytes(b),
            Proc::Intel | Proc::Dec => u16::from_le_bytes(b),
        }
    }

    fn i16(self, b: [u8; 2]) -> i16 {
        self.u16(b) as i16
    }

    fn f32(self, c: [u8; 4]) -> f32 {
        match self {
            Proc::Intel => f32::from_le_bytes(c),
            Proc::Mips => f32::from_be_bytes(c),
            Proc::Dec => f32::from_le_bytes([c[2], c[3], c[0], c[1]]) / 4.0,
        }
    }
}

/// What a C3D file's header says, checked against the bytes present.
#[derive(Debug, Clone, PartialEq)]
pub struct C3dHeader {
    /// Frames the header promises (last − first + 1).
    pub promised: usize,
    /// Whole frames the data section holds.
    pub present: usize,
    /// First frame number.
    pub first: u16,
    /// Points per frame.
    pub markers: usize,
    /// Analog samples per frame (all channels).
    pub analog: usize,
    /// Points stored as float32 (else int16 times the scale).
    pub float: bool,
    /// `|scale|` of integer points.
    pub scale: f32,
    /// Frame rate, Hz.
    pub rate: f32,
    /// Processor type.
    pub proc: Proc,
    /// Byte where the parameter section starts.
    pub params: usize,
    /// Byte where the data section starts.
    pub data: usize,
}

impl C3dHeader {
    /// Bytes of one point: x, y, z and residual.
    fn point_bytes(&self) -> usize {
        if self.float {
            16
        } else {
            8
        }
    }

    /// Bytes of one frame: its points and its analog samples.
    fn frame_bytes(&self) -> usize {
        self.markers * self.point_bytes() + self.analog * if self.float { 4 } else { 2 }
    }
}

/// Checks the header of a C3D file's `bytes`; errors name the header word.
pub fn check_header(path: &Path, bytes: &[u8]) -> Result<C3dHeader> {
    let bad = |field: &str, m: String| Error::in_field(path, format!("header.{field}"), m);
    if bytes.len() < 512 {
        return Err(bad(
            "",
            format!("{} bytes, shorter than the 512-byte header", bytes.len()),
        ));
    }
    if bytes[1] != 0x50 {
        return Err(bad(
            "key",
            format!("byte 2 is {}, not 80: not a C3D file", bytes[1]),
        ));
    }
    let param_block = usize::from(bytes[0]);
    if param_block < 2 || bytes.len() < param_block * 512 {
        return Err(bad(
            "parameter_block",
            format!(
                "block {param_block} is not in the file ({} bytes)",
                bytes.len()
            ),
        ));
    }
    let params = (param_block - 1) * 512;
    let proc = Proc::of(bytes[params + 3]).ok_or_else(|| {
        bad(
            "processor",
            format!("unknown processor type {}", bytes[params + 3]),
        )
    })?;
    let word = |i: usize| proc.u16([bytes[2 * i], bytes[2 * i + 1]]);
    let scale = proc.f32([bytes[12], bytes[13], bytes[14], bytes[15]]);
    let rate = proc.f32([bytes[20], bytes[21], bytes[22], bytes[23]]);
    let data_block = usize::from(word(8));
    if data_block <= param_block || bytes.len() < (data_block - 1) * 512 {
        return Err(bad(
            "data_block",
            format!(
                "block {data_block} is not after the parameters (block {param_block}) within the file ({} bytes)",
                bytes.len()
            ),
        ));
    }
    if !(1e-3..=1e6).contains(&rate) {
        return Err(bad(
            "frame_rate",
            format!("{rate} is not a frame rate (0.001 to 10^6 Hz)"),
        ));
    }
    let (first, last) = (word(3), word(4));
    if last < first {
        return Err(bad(
            "last_frame",
            format!("{last} is before the first frame {first}"),
        ));
    }
    let mut h = C3dHeader {
        promised: usize::from(last - first) + 1,
        present: 0,
        first,
        markers: usize::from(word(1)),
        analog: usize::from(word(2)),
        float: scale <= 0.0,
        scale: scale.abs(),
        rate,
        proc,
        params,
        data: (data_block - 1) * 512,
    };
    let held = bytes.len() - h.data;
    h.present = match h.frame_bytes() {
        0 => h.promised,
        n => held / n,
    };
    Ok(h)
}

/// One parameter record: its group's and its own name, type and
/// dimensions, and its data within the file.
#[derive(Debug, Clone)]
struct Param<'a> {
    group: String,
    name: String,
    /// -1 chars, 1 bytes, 2 int16, 4 float.
    ty: i8,
    dims: Vec<usize>,
    data: &'a [u8],
}

impl Param<'_> {
    /// Strings of a character array (`dims` = [length, count]).
    fn strings(&self) -> Vec<String> {
        let width = self.dims.first().copied().unwrap_or(self.data.len()).max(1);
        self.data
            .chunks(width)
            .map(|c| String::from_utf8_lossy(c).trim().to_owned())
            .collect()
    }

    /// The numbers of an int16 or float array.
    fn numbers(&self, proc: Proc) -> Vec<f64> {
        match self.ty {
            2 => self
                .data
                .chunks_exact(2)
                .map(|c| f64::from(proc.i16([c[0], c[1]])))
                .collect(),
            4 => self
                .data
                .chunks_exact(4)
                .map(|c| f64::from(proc.f32([c[0], c[1], c[2], c[3]])))
                .collect(),
            _ => self.data.iter().map(|&b| f64::from(b)).collect(),
        }
    }
}

/// The parameter records of the section between the header's parameter
/// and data blocks: each offset and size checked against that section,
/// each record after the one before, so the walk ends within its bytes.
fn parameters<'a>(path: &Path, bytes: &'a [u8], h: &C3dHeader) -> Result<Vec<Param<'a>>> {
    let section = &bytes[h.params..h.data];
    let mut groups: Vec<(i8, String)> = Vec::new();
    let mut raw: Vec<(i8, String, usize)> = Vec::new();
    let mut p = 4;
    while let Some(&n) = section.get(p) {
        crate::budget::charge(1);
        let at = h.params + p;
        let bad = |m: &str| Error::content(path, Place::Byte(at as u64), "parameters", m);
        let n = usize::from((n as i8).unsigned_abs());
        if n == 0 {
            break;
        }
        let id = *section
            .get(p + 1)
            .ok_or_else(|| bad("a record is cut short"))? as i8;
        let name = section
            .get(p + 2..p + 2 + n)
            .ok_or_else(|| bad("a record's name is cut short"))?;
        let name = String::from_utf8_lossy(name).trim().to_uppercase();
        let off_at = p + 2 + n;
        let off = section
            .get(off_at..off_at + 2)
            .map(|b| h.proc.i16([b[0], b[1]]))
            .ok_or_else(|| bad("a record is cut short"))?;
        if id < 0 {
            groups.push((-id, name));
        } else if id > 0 {
            raw.push((id, name, off_at + 2));
        }
        if off <= 0 {
            break;
        }
        p = off_at + off as usize;
    }
    let mut out = Vec::with_capacity(raw.len());
    for (gid, name, at) in raw {
        let group = groups
            .iter()
            .find(|g| g.0 == gid)
            .map(|g| g.1.clone())
            .unwrap_or_default();
        let field = format!("{group}:{name}");
        let bad = |m: &str| Error::in_field(path, field.as_str(), m.to_owned());
        let ty = *section.get(at).ok_or_else(|| bad("cut short"))? as i8;
        let unit = match ty {
            -1 | 1 => 1usize,
            2 => 2,
            4 => 4,
            other => return Err(bad(&format!("type {other} is not -1, 1, 2 or 4"))),
        };
        let nd = usize::from(*section.get(at + 1).ok_or_else(|| bad("cut short"))?);
        let dims: Vec<usize> = section
            .get(at + 2..at + 2 + nd)
            .ok_or_else(|| bad("its dimensions are cut short"))?
            .iter()
            .map(|&d| usize::from(d))
            .collect();
        // The product of the dimensions, checked: a wrap would read the wrong bytes.
        let size = dims
            .iter()
            .try_fold(unit, |n, &d| n.checked_mul(d))
            .ok_or_else(|| bad("the dimensions' product overflows"))?;
        let data = section
            .get(at + 2 + nd..)
            .and_then(|b| b.get(..size))
            .ok_or_else(|| bad(&format!("its {size} bytes of data are cut short")))?;
        out.push(Param {
            group,
            name,
            ty,
            dims,
            data,
        });
    }
    Ok(out)
}

/// The frame count of a long file: `TRIAL:ACTUAL_END_FIELD` −
/// `ACTUAL_START_FIELD` + 1 (each two 16-bit words, low first), else
/// `POINT:LONG_FRAMES`.
fn long_frames(params: &[Param<'_>], proc: Proc) -> Option<usize> {
    let field = |name: &str| {
        let p = find(params, "TRIAL", name)?;
        let w: Vec<u32> = p
            .data
            .chunks_exact(2)
            .map(|c| u32::from(proc.u16([c[0], c[1]])))
            .collect();
        (p.ty == 2 && w.len() == 2).then(|| w[0] + (w[1] << 16))
    };
    if let (Some(a), Some(b)) = (field("ACTUAL_START_FIELD"), field("ACTUAL_END_FIELD")) {
        return (b >= a).then(|| (b - a) as usize + 1);
    }
    let n = find(params, "POINT", "LONG_FRAMES")?.numbers(proc);
    n.first()
        .filter(|x| x.is_finite() && **x >= 1.0 && **x < 1e9)
        .map(|x| *x as usize)
}

fn find<'p, 'a>(params: &'p [Param<'a>], group: &str, name: &str) -> Option<&'p Param<'a>> {
    params.iter().find(|p| p.group == group && p.name == name)
}

/// Reads the `EVENT:TIMES` parameter (seconds) from a C3D file's bytes.
pub fn event_times(path: &Path, bytes: &[u8]) -> Result<Vec<f64>> {
    let h = check_header(path, bytes)?;
    let params = parameters(path, bytes, &h)?;
    Ok(events_of(path, &params, h.proc)?
        .into_iter()
        .map(|e| e.2)
        .collect())
}

/// (label, context, time in s) of every event the EVENT group lists.
fn events_of(path: &Path, params: &[Param<'_>], proc: Proc) -> Result<Vec<(String, String, f64)>> {
    let Some(times) = find(params, "EVENT", "TIMES") else {
        return Ok(Vec::new());
    };
    if times.ty != 4 {
        return Err(Error::in_field(
            path,
            "EVENT:TIMES",
            format!("type {}, expected floats (4)", times.ty),
        ));
    }
    let strings = |name: &str| {
        find(params, "EVENT", name)
            .map(Param::strings)
            .unwrap_or_default()
    };
    let (labels, contexts) = (strings("LABELS"), strings("CONTEXTS"));
    // [minutes, seconds] per event; the f32 read as the decimal it stands for.
    let t = times.numbers(proc);
    Ok(t.chunks_exact(2)
        .enumerate()
        .map(|(i, m)| {
            let x = (m[0] * 60.0 + m[1]) as f32;
            (
                labels.get(i).cloned().unwrap_or_default(),
                contexts.get(i).cloned().unwrap_or_default(),
                format!("{x}").parse().unwrap_or(f64::from(x)),
            )
        })
        .collect())
}

/// Mapped channels with their samples.
pub type Mapped = Vec<(Channel, Series)>;

/// What [`read_c3d`] read.
#[derive(Debug, Clone, PartialEq)]
pub struct C3dRead {
    /// The mapped point series.
    pub channels: Mapped,
    /// The file's events, when the map asks for them.
    pub events: Option<GaitEvents>,
    /// Where a salvaged file was cut, in words.
    pub cut: Option<String>,
}

/// The file's foot strikes and foot offs as gait events, each list in
/// time order.
fn gait_events(path: &Path, params: &[Param], proc: Proc) -> Result<GaitEvents> {
    let mut ev = GaitEvents::default();
    for (label, ctx, t) in events_of(path, params, proc)? {
        let list = match (ctx.to_lowercase().as_str(), label.to_lowercase().as_str()) {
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
    Ok(ev)
}

/// The mapped point series and the file's events. A file holding fewer
/// frames than its header promises is an error, or with `salvage` is read
/// as far as it goes, the cut recorded.
pub fn read_c3d(path: &Path, map: &C3dMap, map_file: &Path, salvage: bool) -> Result<C3dRead> {
    let bytes = crate::budget::read_file(path, crate::budget::FILE_BYTES)?;
    let h = check_header(path, &bytes)?;
    let params = parameters(path, &bytes, &h)?;
    // A file of more than 65 535 frames says how many in its parameters.
    let (promised, field) = match long_frames(&params, h.proc) {
        Some(n) if n > h.promised => (n, "TRIAL:ACTUAL_END_FIELD"),
        _ => (h.promised, "header.last_frame"),
    };
    let mut cut = None;
    let mut frames = promised;
    if h.present < promised {
        let what = format!(
            "the header promises {promised} frames, the file holds {}",
            h.present
        );
        if !salvage || h.present == 0 {
            return Err(Error::in_field(path, field, what));
        }
        frames = h.present;
        cut = Some(format!("{what}; {} kept", h.present));
    }
    let labels: Vec<String> = find(&params, "POINT", "LABELS")
        .map(Param::strings)
        .unwrap_or_default()
        .into_iter()
        .take(h.markers)
        .collect();
    let first = f64::from(h.first.max(1)) - 1.0;
    let rate = f64::from(h.rate);
    let entry = TopicMap {
        topic: "c3d".into(),
        unit: map.unit,
        names: None,
        channels: map.points.clone(),
        optional: false,
        msg_type: None,
    };
    let mut out = Vec::new();
    for c in entry.parsed(map_file, "ingest.c3d")? {
        let key = format!("ingest.c3d.points.{}", c.field);
        let k = match c.pick {
            Pick::Index(k) if k <= 2 => k,
            Pick::Index(_) => {
                return Err(Error::in_field(
                    map_file,
                    key,
                    "a point has components 0, 1, 2",
                ))
            }
            _ => {
                return Err(Error::in_field(
                    map_file,
                    key,
                    "give the component: `Label[0]`, `[1]` or `[2]`",
                ))
            }
        };
        let col = labels
            .iter()
            .position(|l| *l == c.field || l.rsplit(':').next() == Some(c.field.as_str()))
            .ok_or_else(|| {
                Error::in_field(
                    path,
                    c.field.as_str(),
                    format!(
                        "no such point label (the file has {})",
                        crate::format::table::listing(&labels)
                    ),
                )
            })?;
        let mut s = Series::default();
        for i in 0..frames {
            crate::budget::charge(1);
            // Within the data present: frames ≤ present, col < markers.
            let at = h.data + i * h.frame_bytes() + col * h.point_bytes();
            let value = |j: usize| -> f64 {
                if h.float {
                    let b = &bytes[at + 4 * j..at + 4 * j + 4];
                    f64::from(h.proc.f32([b[0], b[1], b[2], b[3]]))
                } else {
                    let b = &bytes[at + 2 * j..at + 2 * j + 2];
                    f64::from(h.proc.i16([b[0], b[1]])) * f64::from(h.scale)
                }
            };
            let v = value(k);
            // The fourth word's sign is the point's validity, in both formats.
            if value(3) >= 0.0 && v.is_finite() {
                s.t.push((first + i as f64) / rate);
                s.v.push(v * c.factor);
            }
        }
        out.push((c, s));
    }
    let events = if map.events {
        Some(gait_events(path, &params, h.proc)?)
    } else {
        None
    };
    Ok(C3dRead {
        channels: out,
        events,
        cut,
    })
}
