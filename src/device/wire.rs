//! The device link's wire format: one frame per UDP datagram, little-endian,
//! fixed layouts, versioned and checksummed.
//!
//! Every frame starts with an 8-byte header and ends with a CRC-32 (IEEE,
//! as zlib computes it) of everything before it:
//!
//! | bytes | field |
//! |---|---|
//! | 0–3 | magic `EXOB` |
//! | 4 | format version ([`VERSION`]) |
//! | 5 | kind: 1 sensor frame, 2 command, 3 weight update |
//! | 6–7 | payload length in bytes (u16) |
//! | 8… | payload |
//! | last 4 | CRC-32 of bytes 0 to the end of the payload (u32) |
//!
//! Sensor frame payload (404 bytes): `seq` u64, device `time` f64 (s), joint
//! angles `q` 6 × f64 (rad: l_hip, l_knee, l_ankle, r_hip, r_knee, r_ankle),
//! velocities `qd` 6 × f64 (rad/s), `fsr` 8 × f64 (N: left heel, met1, met5,
//! toe, then right), cuff wrenches 4 × 6 × f64 (l_thigh, l_shin, r_thigh,
//! r_shin; force x y z N, torque x y z N.m), measured torques 4 × f64 (N.m:
//! l_hip, l_knee, r_hip, r_knee), `status` u32 (bit 0 fault, bit 1 a joint at
//! its limit).
//!
//! Command payload (56 bytes): `seq` u64, host `time` f64 (s), torques 4 ×
//! f64 (N.m), `mode` u8 (0 off, 1 torque, 2 the device's own controller),
//! 3 zero bytes, `heartbeat` u32
//! (increments with every command; the device's watchdog looks at it).
//!
//! Weight update payload (variable, at most [`MAX_WEIGHTS`] weights): `seq`
//! u64, layer count u8, then that many layer sizes as u16, then the
//! network's weights as f64 in [`crate::estimate::net::Net`]'s order, for a
//! device that runs the estimator in its own controller (the reference's
//! design).
//!
//! Decoding never panics: a datagram of the wrong size, magic, version or
//! kind, or with a bad checksum, is an [`WireError`] that the UDP device
//! counts and drops.

use crate::device::{Command, Mode, SensorFrame, ACTUATED};

/// Format version written and accepted.
pub const VERSION: u8 = 1;
/// Header bytes.
pub const HEADER: usize = 8;
/// Sensor frame payload bytes.
pub const SENSOR_PAYLOAD: usize = 8 + 8 + 6 * 8 + 6 * 8 + 8 * 8 + 24 * 8 + ACTUATED * 8 + 4;
/// Whole sensor frame bytes.
pub const SENSOR_FRAME: usize = HEADER + SENSOR_PAYLOAD + 4;
/// Command payload bytes.
pub const COMMAND_PAYLOAD: usize = 8 + 8 + ACTUATED * 8 + 1 + 3 + 4;
/// Whole command frame bytes.
pub const COMMAND_FRAME: usize = HEADER + COMMAND_PAYLOAD + 4;
/// Most weights one update carries (fits one 1500-byte Ethernet datagram
/// with the layer sizes).
pub const MAX_WEIGHTS: usize = 160;
/// Largest datagram of the format.
pub const MAX_FRAME: usize = HEADER + 8 + 1 + 2 * 16 + 8 * MAX_WEIGHTS + 4;

const MAGIC: [u8; 4] = *b"EXOB";
const KIND_SENSOR: u8 = 1;
const KIND_COMMAND: u8 = 2;
const KIND_WEIGHTS: u8 = 3;

/// Why a datagram was not a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WireError {
    /// Shorter than a header, or its length disagrees with the header.
    Size,
    /// Not `EXOB`.
    Magic,
    /// Another format version.
    Version(u8),
    /// Not the kind expected here.
    Kind(u8),
    /// The CRC-32 does not match.
    Checksum,
}

impl std::fmt::Display for WireError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WireError::Size => write!(f, "wrong size"),
            WireError::Magic => write!(f, "not an exobench frame"),
            WireError::Version(v) => write!(f, "format version {v}, expected {VERSION}"),
            WireError::Kind(k) => write!(f, "frame kind {k} not expected here"),
            WireError::Checksum => write!(f, "bad checksum"),
        }
    }
}

/// Writes little-endian values into a buffer.
struct Writer<'a> {
    buf: &'a mut [u8],
    at: usize,
}

impl Writer<'_> {
    fn bytes(&mut self, b: &[u8]) {
        self.buf[self.at..self.at + b.len()].copy_from_slice(b);
        self.at += b.len();
    }
    fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.bytes(&x.to_le_bytes());
        }
    }
}

/// Reads little-endian values from a checked frame.
struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let b: [u8; N] = self.buf[self.at..self.at + N]
            .try_into()
            .expect("length checked before reading");
        self.at += N;
        b
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
    fn f64s<const N: usize>(&mut self) -> [f64; N] {
        std::array::from_fn(|_| self.f64())
    }
}

fn header(w: &mut Writer<'_>, kind: u8, payload: usize) {
    w.bytes(&MAGIC);
    w.bytes(&[VERSION, kind]);
    w.bytes(&(payload as u16).to_le_bytes());
}

fn seal(buf: &mut [u8], end: usize) -> usize {
    let crc = crc32fast::hash(&buf[..end]);
    buf[end..end + 4].copy_from_slice(&crc.to_le_bytes());
    end + 4
}

/// Checks a datagram's header and checksum; returns its kind and payload.
pub fn open(datagram: &[u8]) -> Result<(u8, &[u8]), WireError> {
    if datagram.len() < HEADER + 4 {
        return Err(WireError::Size);
    }
    if datagram[..4] != MAGIC {
        return Err(WireError::Magic);
    }
    if datagram[4] != VERSION {
        return Err(WireError::Version(datagram[4]));
    }
    let len = u16::from_le_bytes([datagram[6], datagram[7]]) as usize;
    if datagram.len() != HEADER + len + 4 {
        return Err(WireError::Size);
    }
    let end = HEADER + len;
    let crc = u32::from_le_bytes(datagram[end..end + 4].try_into().expect("4 bytes"));
    if crc32fast::hash(&datagram[..end]) != crc {
        return Err(WireError::Checksum);
    }
    Ok((datagram[5], &datagram[HEADER..end]))
}

/// Encodes a sensor frame.
pub fn encode_sensor(f: &SensorFrame, buf: &mut [u8; SENSOR_FRAME]) {
    let mut w = Writer { buf, at: 0 };
    header(&mut w, KIND_SENSOR, SENSOR_PAYLOAD);
    w.bytes(&f.seq.to_le_bytes());
    w.f64s(&[f.time]);
    w.f64s(&f.q);
    w.f64s(&f.qd);
    w.f64s(&f.fsr);
    for c in &f.wrench {
        w.f64s(c);
    }
    w.f64s(&f.torque);
    w.bytes(&f.status.to_le_bytes());
    let end = w.at;
    seal(buf, end);
}

/// Decodes a sensor frame.
pub fn decode_sensor(datagram: &[u8]) -> Result<SensorFrame, WireError> {
    let (kind, payload) = open(datagram)?;
    if kind != KIND_SENSOR {
        return Err(WireError::Kind(kind));
    }
    if payload.len() != SENSOR_PAYLOAD {
        return Err(WireError::Size);
    }
    let mut r = Reader {
        buf: payload,
        at: 0,
    };
    Ok(SensorFrame {
        seq: r.u64(),
        time: r.f64(),
        q: r.f64s(),
        qd: r.f64s(),
        fsr: r.f64s(),
        wrench: std::array::from_fn(|_| r.f64s()),
        torque: r.f64s(),
        status: r.u32(),
    })
}

/// Encodes a command with its heartbeat counter.
pub fn encode_command(c: &Command, heartbeat: u32, buf: &mut [u8; COMMAND_FRAME]) {
    let mut w = Writer { buf, at: 0 };
    header(&mut w, KIND_COMMAND, COMMAND_PAYLOAD);
    w.bytes(&c.seq.to_le_bytes());
    w.f64s(&[c.time]);
    w.f64s(&c.torque);
    w.bytes(&[c.mode.code(), 0, 0, 0]);
    w.bytes(&heartbeat.to_le_bytes());
    let end = w.at;
    seal(buf, end);
}

/// Decodes a command and its heartbeat; an unknown mode is read as off.
pub fn decode_command(datagram: &[u8]) -> Result<(Command, u32), WireError> {
    let (kind, payload) = open(datagram)?;
    if kind != KIND_COMMAND {
        return Err(WireError::Kind(kind));
    }
    if payload.len() != COMMAND_PAYLOAD {
        return Err(WireError::Size);
    }
    let mut r = Reader {
        buf: payload,
        at: 0,
    };
    let seq = r.u64();
    let time = r.f64();
    let torque = r.f64s();
    let [mode, ..] = r.take::<4>();
    let heartbeat = r.u32();
    let mode = Mode::from_code(mode);
    Ok((
        Command {
            seq,
            time,
            torque,
            mode,
        },
        heartbeat,
    ))
}

/// Encodes a weight update; returns the datagram's length, or `None` when
/// the network does not fit one datagram (more than 16 layers or
/// [`MAX_WEIGHTS`] weights).
pub fn encode_weights(
    seq: u64,
    sizes: &[usize],
    weights: &[f64],
    buf: &mut [u8; MAX_FRAME],
) -> Option<usize> {
    if sizes.len() > 16 || weights.len() > MAX_WEIGHTS || sizes.iter().any(|&s| s > 0xFFFF) {
        return None;
    }
    let payload = 8 + 1 + 2 * sizes.len() + 8 * weights.len();
    let mut w = Writer { buf, at: 0 };
    header(&mut w, KIND_WEIGHTS, payload);
    w.bytes(&seq.to_le_bytes());
    w.bytes(&[sizes.len() as u8]);
    for s in sizes {
        w.bytes(&(*s as u16).to_le_bytes());
    }
    w.f64s(weights);
    let end = w.at;
    Some(seal(buf, end))
}

/// Decodes a weight update: sequence number, layer sizes, weights.
pub fn decode_weights(datagram: &[u8]) -> Result<(u64, Vec<usize>, Vec<f64>), WireError> {
    let (kind, payload) = open(datagram)?;
    if kind != KIND_WEIGHTS {
        return Err(WireError::Kind(kind));
    }
    if payload.len() < 9 {
        return Err(WireError::Size);
    }
    let layers = payload[8] as usize;
    let rest = payload.len() - 9;
    if rest < 2 * layers || !(rest - 2 * layers).is_multiple_of(8) {
        return Err(WireError::Size);
    }
    let mut r = Reader {
        buf: payload,
        at: 0,
    };
    let seq = r.u64();
    r.at += 1;
    let sizes = (0..layers)
        .map(|_| u16::from_le_bytes(r.take()) as usize)
        .collect();
    let weights = (0..(rest - 2 * layers) / 8).map(|_| r.f64()).collect();
    Ok((seq, sizes, weights))
}
