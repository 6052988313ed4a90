//! The device link's wire format, version 2: one message per UDP datagram,
//! little-endian, fixed layouts, authenticated with a pre-shared key.
//!
//! A person wears the device, so nothing that arrives over the network is
//! trusted: every datagram carries an HMAC-SHA256 tag under the session key
//! (a 32-byte key from a key file the testbed names, [`Key::read`]), each
//! side's session nonce and the nonce it last heard from the other side, and
//! a sequence number that increases strictly within a bounded window
//! ([`SeqWindow`]). A stranger cannot make a datagram that passes; an old
//! datagram replayed carries an old nonce or an old number and is refused.
//!
//! ## Layout
//!
//! | bytes | field |
//! |---|---|
//! | 0–3 | magic `EXOB` |
//! | 4 | format version ([`VERSION`], 2) |
//! | 5 | kind: 1 sensor frame, 2 command, 3 weight update, 4 control |
//! | 6–7 | payload length in bytes (u16) |
//! | 8–15 | `sender`: the sender's session nonce (u64, random per session) |
//! | 16–23 | `peer`: the receiver's nonce as the sender last heard it (0: none yet) |
//! | 24–31 | `seq`: the sender's sequence number in its session (u64, from 1) |
//! | 32… | body (the payload is these 24 bytes and the body) |
//! | last 32 | HMAC-SHA256 under the key of every byte before it |
//!
//! Bodies:
//! - **sensor frame** (416 bytes): device `time` f64 (s), joint angles `q`
//!   6 × f64 (rad: l_hip, l_knee, l_ankle, r_hip, r_knee, r_ankle),
//!   velocities `qd` 6 × f64 (rad/s), `fsr` 8 × f64 (N: left heel, met1,
//!   met5, toe, then right), cuff wrenches 4 × 6 × f64 (l_thigh, l_shin,
//!   r_thigh, r_shin; force x y z N, torque x y z N.m), measured torques
//!   4 × f64 (N.m: l_hip, l_knee, r_hip, r_knee), `status` u32 (bit 0
//!   fault, 1 a joint at its limit, 2 armed, 3 emergency stop latched,
//!   4 watchdog tripped), then the device's safety counters
//!   ([`DeviceReport`]), 5 × u32, saturating: datagrams refused as
//!   unauthentic (or, once a host is bound, from any other address),
//!   refused as replays or out of window, commanded torques clamped to the
//!   limits, commands refused (not finite, or not armed), watchdog trips;
//!   the frame's own sequence number is the header's `seq`.
//! - **command** (48 bytes): host `time` f64 (s), torques 4 × f64 (N.m),
//!   `mode` u8 (0 off, 1 torque, 2 the device's own controller), 3 zero
//!   bytes, `heartbeat` u32 (increments with every command; the device's
//!   watchdog is fed only by a heartbeat that moved).
//! - **weight update** (variable, at most [`MAX_WEIGHTS`] weights): the
//!   update's number u64, layer count u8, that many layer sizes as u16,
//!   then the weights as f64 in the network's order.
//! - **control** (8 bytes): `op` u8 (1 hello, 2 arm, 3 disarm, 4 emergency
//!   stop), 7 zero bytes.
//!
//! ## The session
//!
//! The host sends *hello* until the device answers with a sensor frame
//! whose `peer` is the host's nonce (the device answers a hello without
//! taking the host on). The first datagram that echoes the device's nonce
//! binds the device to that host (address and nonce) until the host falls
//! silent past the watchdog while the device is disarmed. The device starts
//! disarmed and applies no torque until an *arm*; an *emergency stop*
//! latches zero torque until the device is restarted. The device enforces
//! its own torque and rate limits and finiteness whatever it receives.
//!
//! Decoding never panics: a datagram of the wrong size, magic, version or
//! kind, or with a bad tag, is a [`WireError`] that the receiver counts and
//! drops. Test vectors for a device's firmware: `tests/data/wire_vectors/`.

use std::path::Path;

use hmac::{Hmac, Mac};
use sha2::Sha256;

use crate::device::{Command, Mode, SensorFrame, ACTUATED};
use crate::error::{Error, Result};

/// Format version written and accepted.
pub const VERSION: u8 = 2;
/// Header bytes.
pub const HEADER: usize = 8;
/// Session fields at the start of every payload: sender, peer, seq.
pub const SESSION: usize = 24;
/// Tag bytes (HMAC-SHA256).
pub const TAG: usize = 32;
/// Sensor frame body bytes.
pub const SENSOR_BODY: usize = 8 + 6 * 8 + 6 * 8 + 8 * 8 + 24 * 8 + ACTUATED * 8 + 4 + 5 * 4;
/// Whole sensor frame bytes.
pub const SENSOR_FRAME: usize = HEADER + SESSION + SENSOR_BODY + TAG;
/// Command body bytes.
pub const COMMAND_BODY: usize = 8 + ACTUATED * 8 + 1 + 3 + 4;
/// Whole command bytes.
pub const COMMAND_FRAME: usize = HEADER + SESSION + COMMAND_BODY + TAG;
/// Control body bytes.
pub const CONTROL_BODY: usize = 8;
/// Whole control message bytes.
pub const CONTROL_FRAME: usize = HEADER + SESSION + CONTROL_BODY + TAG;
/// Most weights one update carries (fits one 1500-byte Ethernet datagram
/// with the layer sizes).
pub const MAX_WEIGHTS: usize = 160;
/// Most layers one update carries.
pub const MAX_LAYERS: usize = 16;
/// Largest datagram of the format.
pub const MAX_FRAME: usize = HEADER + SESSION + 8 + 1 + 2 * MAX_LAYERS + 8 * MAX_WEIGHTS + TAG;

const MAGIC: [u8; 4] = *b"EXOB";
/// Kind byte of a sensor frame.
pub const KIND_SENSOR: u8 = 1;
/// Kind byte of a command.
pub const KIND_COMMAND: u8 = 2;
/// Kind byte of a weight update.
pub const KIND_WEIGHTS: u8 = 3;
/// Kind byte of a control message.
pub const KIND_CONTROL: u8 = 4;

/// Why a datagram was not a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WireError {
    /// Shorter than a header, or its length disagrees with the header.
    Size,
    /// Not `EXOB`.
    Magic,
    /// Another format version.
    Version(u8),
    /// Not the kind expected here, or a field with no meaning.
    Kind(u8),
    /// The tag does not match: not sent by a holder of the key, or altered.
    Auth,
}

impl std::fmt::Display for WireError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WireError::Size => write!(f, "wrong size"),
            WireError::Magic => write!(f, "not an exobench frame"),
            WireError::Version(v) => write!(f, "format version {v}, expected {VERSION}"),
            WireError::Kind(k) => write!(f, "message kind {k} not expected here"),
            WireError::Auth => write!(f, "not authentic (bad tag)"),
        }
    }
}

/// The pre-shared session key. Its bytes never appear in `Debug` output,
/// metadata, recordings or logs.
#[derive(Clone, PartialEq, Eq)]
pub struct Key([u8; 32]);

impl std::fmt::Debug for Key {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Key(…)")
    }
}

impl Key {
    /// A key from its 32 bytes.
    pub fn from_bytes(b: [u8; 32]) -> Key {
        Key(b)
    }

    /// A key from 64 hex digits (surrounding white space ignored).
    pub fn from_hex(text: &str) -> Option<Key> {
        let t = text.trim();
        if t.len() != 64 || !t.is_ascii() {
            return None;
        }
        let mut b = [0u8; 32];
        for (i, out) in b.iter_mut().enumerate() {
            *out = u8::from_str_radix(&t[2 * i..2 * i + 2], 16).ok()?;
        }
        Some(Key(b))
    }

    /// The key as 64 hex digits (for `exobench keygen` only).
    pub fn to_hex(&self) -> String {
        crate::digest::hex(&self.0)
    }

    /// A fresh random key from the operating system.
    pub fn generate() -> Result<Key> {
        let mut b = [0u8; 32];
        getrandom::fill(&mut b)
            .map_err(|e| Error::Data(format!("no randomness from the system: {e}")))?;
        Ok(Key(b))
    }

    /// Reads a key file: 64 hex digits. On Unix the file must be readable
    /// by its owner only (mode 0600 or 0400), as a private SSH key must.
    pub fn read(path: &Path) -> Result<Key> {
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(path)
                .map_err(|e| Error::io(path, e))?
                .permissions()
                .mode();
            if mode & 0o077 != 0 {
                return Err(Error::in_field(
                    path,
                    "",
                    format!(
                        "the key file is readable by others (mode {:o}): chmod 600 it",
                        mode & 0o777
                    ),
                ));
            }
        }
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Key::from_hex(&text)
            .ok_or_else(|| Error::in_field(path, "", "not a key: 64 hex digits expected"))
    }

    /// Writes a new random key to `path` (which must not exist), readable
    /// by its owner only; returns the key.
    pub fn create(path: &Path) -> Result<Key> {
        use std::io::Write;
        let key = Key::generate()?;
        let mut opts = std::fs::OpenOptions::new();
        opts.write(true).create_new(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt;
            opts.mode(0o600);
        }
        let mut f = opts.open(path).map_err(|e| Error::io(path, e))?;
        f.write_all(format!("{}\n", key.to_hex()).as_bytes())
            .and_then(|()| f.sync_all())
            .map_err(|e| Error::io(path, e))?;
        Ok(key)
    }

    /// The session key: the file given (`explicit`), else the testbed's
    /// `device.udp.key_file` (`testbed` names the testbed in the error).
    pub fn resolve(
        explicit: Option<&Path>,
        configured: Option<&Path>,
        testbed: &Path,
    ) -> Result<Key> {
        match explicit.or(configured) {
            Some(p) => Key::read(p),
            None => Err(Error::in_field(
                testbed,
                "device.udp.key_file",
                "the device link needs a session key file, shared by the host and the \
                 device (`exobench keygen` makes one)",
            )),
        }
    }

    /// HMAC-SHA256 of `bytes` under this key, as hex: a digest only the
    /// key's holder can make (a site's subject pseudonyms).
    pub fn keyed_digest(&self, bytes: &[u8]) -> String {
        let mut m = self.mac();
        m.update(bytes);
        crate::digest::hex(&m.finalize().into_bytes())
    }

    fn mac(&self) -> Hmac<Sha256> {
        <Hmac<Sha256> as Mac>::new_from_slice(&self.0).expect("HMAC takes any key length")
    }
}

/// A random session nonce (never 0, which means "none yet").
pub fn nonce() -> Result<u64> {
    loop {
        let n = getrandom::u64()
            .map_err(|e| Error::Data(format!("no randomness from the system: {e}")))?;
        if n != 0 {
            return Ok(n);
        }
    }
}

/// The session fields of a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Session {
    /// The sender's session nonce.
    pub sender: u64,
    /// The receiver's nonce as the sender last heard it (0: none yet).
    pub peer: u64,
    /// The sender's sequence number (from 1).
    pub seq: u64,
}

/// What the device reports of its own safety in every frame: counters
/// since it started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DeviceReport {
    /// Datagrams refused as unauthentic (bad tag), malformed, or, once a
    /// host is bound, from any other address. Saturates, as every count.
    pub auth_failed: u32,
    /// Authentic datagrams refused as replays: an old nonce, a sequence
    /// number not above the last, or out of the window.
    pub replayed: u32,
    /// Commands with a torque clamped to the device's torque or rate limit.
    pub clamped: u32,
    /// Commands refused: a torque not finite, or torque while disarmed.
    pub refused: u32,
    /// Watchdog trips (no fresh heartbeat within the watchdog's time).
    pub watchdog: u32,
}

/// A control message's operation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Asks the device for a frame that echoes the sender's nonce.
    Hello,
    /// Allows torque.
    Arm,
    /// Zero torque, motors off, until armed again.
    Disarm,
    /// Zero torque, latched until the device restarts.
    EmergencyStop,
}

impl Control {
    /// As sent.
    pub fn code(self) -> u8 {
        match self {
            Control::Hello => 1,
            Control::Arm => 2,
            Control::Disarm => 3,
            Control::EmergencyStop => 4,
        }
    }

    /// From [`Control::code`].
    pub fn from_code(c: u8) -> Option<Control> {
        Some(match c {
            1 => Control::Hello,
            2 => Control::Arm,
            3 => Control::Disarm,
            4 => Control::EmergencyStop,
            _ => return None,
        })
    }
}

/// How a sequence number stood against the ones before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqVerdict {
    /// Above the last taken and within the window: `gap` numbers skipped.
    New {
        /// Numbers skipped since the last one taken.
        gap: u64,
    },
    /// Not above the last taken: a duplicate or a replay.
    Replay,
    /// Too far ahead of the last taken (or a first number past the window).
    OutOfWindow,
}

/// Strictly increasing sequence numbers within a bounded window, so a
/// replay is refused and no single number, however large, can make every
/// later one look old.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SeqWindow {
    last: u64,
}

impl SeqWindow {
    /// How far ahead of the last number taken a new one may be (at 1 kHz,
    /// a minute of lost messages).
    pub const SPAN: u64 = 1 << 16;

    /// Judges `seq`, taking it when new.
    pub fn accept(&mut self, seq: u64) -> SeqVerdict {
        if seq <= self.last {
            return SeqVerdict::Replay;
        }
        let gap = seq - self.last - 1;
        if gap >= Self::SPAN {
            return SeqVerdict::OutOfWindow;
        }
        self.last = seq;
        SeqVerdict::New { gap }
    }

    /// The last number taken (0: none).
    pub fn last(&self) -> u64 {
        self.last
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
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.bytes(&x.to_le_bytes());
        }
    }
}

/// Reads little-endian values from a checked payload.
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

fn start<'a>(buf: &'a mut [u8], kind: u8, body: usize, s: &Session) -> Writer<'a> {
    let mut w = Writer { buf, at: 0 };
    w.bytes(&MAGIC);
    w.bytes(&[VERSION, kind]);
    w.bytes(&((SESSION + body) as u16).to_le_bytes());
    w.u64(s.sender);
    w.u64(s.peer);
    w.u64(s.seq);
    w
}

/// Appends the tag; the datagram's length.
fn seal(key: &Key, w: Writer<'_>) -> usize {
    let end = w.at;
    let mut mac = key.mac();
    mac.update(&w.buf[..end]);
    w.buf[end..end + TAG].copy_from_slice(&mac.finalize().into_bytes());
    end + TAG
}

/// Checks a datagram's header and tag; returns its kind, session fields
/// and body.
pub fn open<'a>(
    key: &Key,
    datagram: &'a [u8],
) -> std::result::Result<(u8, Session, &'a [u8]), WireError> {
    if datagram.len() < HEADER + SESSION + TAG {
        return Err(WireError::Size);
    }
    if datagram[..4] != MAGIC {
        return Err(WireError::Magic);
    }
    if datagram[4] != VERSION {
        return Err(WireError::Version(datagram[4]));
    }
    let len = u16::from_le_bytes([datagram[6], datagram[7]]) as usize;
    if len < SESSION || datagram.len() != HEADER + len + TAG {
        return Err(WireError::Size);
    }
    let end = HEADER + len;
    let mut mac = key.mac();
    mac.update(&datagram[..end]);
    // Constant time, so the tag cannot be guessed byte by byte.
    mac.verify_slice(&datagram[end..])
        .map_err(|_| WireError::Auth)?;
    let mut r = Reader {
        buf: &datagram[HEADER..end],
        at: 0,
    };
    let s = Session {
        sender: r.u64(),
        peer: r.u64(),
        seq: r.u64(),
    };
    Ok((datagram[5], s, &datagram[HEADER + SESSION..end]))
}

fn body<'a>(
    key: &Key,
    datagram: &'a [u8],
    kind: u8,
    size: Option<usize>,
) -> std::result::Result<(Session, Reader<'a>), WireError> {
    let (k, s, b) = open(key, datagram)?;
    if k != kind {
        return Err(WireError::Kind(k));
    }
    if size.is_some_and(|n| b.len() != n) {
        return Err(WireError::Size);
    }
    Ok((s, Reader { buf: b, at: 0 }))
}

/// Encodes a sensor frame (its `seq` is the session's).
pub fn encode_sensor(
    key: &Key,
    s: &Session,
    f: &SensorFrame,
    report: &DeviceReport,
    buf: &mut [u8; SENSOR_FRAME],
) {
    let mut w = start(buf, KIND_SENSOR, SENSOR_BODY, s);
    w.f64s(&[f.time]);
    w.f64s(&f.q);
    w.f64s(&f.qd);
    w.f64s(&f.fsr);
    for c in &f.wrench {
        w.f64s(c);
    }
    w.f64s(&f.torque);
    w.u32(f.status);
    for c in [
        report.auth_failed,
        report.replayed,
        report.clamped,
        report.refused,
        report.watchdog,
    ] {
        w.u32(c);
    }
    seal(key, w);
}

/// Decodes a sensor frame: the session fields, the frame (its `seq` the
/// session's) and the device's safety report.
pub fn decode_sensor(
    key: &Key,
    datagram: &[u8],
) -> std::result::Result<(Session, SensorFrame, DeviceReport), WireError> {
    let (s, mut r) = body(key, datagram, KIND_SENSOR, Some(SENSOR_BODY))?;
    let f = SensorFrame {
        seq: s.seq,
        time: r.f64(),
        q: r.f64s(),
        qd: r.f64s(),
        fsr: r.f64s(),
        wrench: std::array::from_fn(|_| r.f64s()),
        torque: r.f64s(),
        status: r.u32(),
    };
    let report = DeviceReport {
        auth_failed: r.u32(),
        replayed: r.u32(),
        clamped: r.u32(),
        refused: r.u32(),
        watchdog: r.u32(),
    };
    Ok((s, f, report))
}

/// Encodes a command with its heartbeat counter.
pub fn encode_command(
    key: &Key,
    s: &Session,
    c: &Command,
    heartbeat: u32,
    buf: &mut [u8; COMMAND_FRAME],
) {
    let mut w = start(buf, KIND_COMMAND, COMMAND_BODY, s);
    w.f64s(&[c.time]);
    w.f64s(&c.torque);
    w.bytes(&[c.mode.code(), 0, 0, 0]);
    w.u32(heartbeat);
    seal(key, w);
}

/// Decodes a command (its `seq` is the host's command number, kept as
/// sent) and its heartbeat; a mode of no meaning is a [`WireError::Kind`].
pub fn decode_command(
    key: &Key,
    datagram: &[u8],
) -> std::result::Result<(Session, Command, u32), WireError> {
    let (s, mut r) = body(key, datagram, KIND_COMMAND, Some(COMMAND_BODY))?;
    let time = r.f64();
    let torque = r.f64s();
    let [mode, ..] = r.take::<4>();
    let heartbeat = r.u32();
    let mode = match mode {
        0 => Mode::Off,
        1 => Mode::Torque,
        2 => Mode::Onboard,
        m => return Err(WireError::Kind(m)),
    };
    Ok((
        s,
        Command {
            seq: s.seq,
            time,
            torque,
            mode,
        },
        heartbeat,
    ))
}

/// Encodes a control message.
pub fn encode_control(key: &Key, s: &Session, op: Control, buf: &mut [u8; CONTROL_FRAME]) {
    let mut w = start(buf, KIND_CONTROL, CONTROL_BODY, s);
    w.bytes(&[op.code(), 0, 0, 0, 0, 0, 0, 0]);
    seal(key, w);
}

/// Decodes a control message.
pub fn decode_control(
    key: &Key,
    datagram: &[u8],
) -> std::result::Result<(Session, Control), WireError> {
    let (s, mut r) = body(key, datagram, KIND_CONTROL, Some(CONTROL_BODY))?;
    let [op, ..] = r.take::<8>();
    Control::from_code(op)
        .map(|c| (s, c))
        .ok_or(WireError::Kind(op))
}

/// Encodes a weight update numbered `update`; returns the datagram's
/// length, or `None` when the network does not fit one datagram (more than
/// [`MAX_LAYERS`] layers or [`MAX_WEIGHTS`] weights).
pub fn encode_weights(
    key: &Key,
    s: &Session,
    update: u64,
    sizes: &[usize],
    weights: &[f64],
    buf: &mut [u8; MAX_FRAME],
) -> Option<usize> {
    if sizes.len() > MAX_LAYERS || weights.len() > MAX_WEIGHTS || sizes.iter().any(|&n| n > 0xFFFF)
    {
        return None;
    }
    let body = 8 + 1 + 2 * sizes.len() + 8 * weights.len();
    let mut w = start(buf, KIND_WEIGHTS, body, s);
    w.u64(update);
    w.bytes(&[sizes.len() as u8]);
    for n in sizes {
        w.bytes(&(*n as u16).to_le_bytes());
    }
    w.f64s(weights);
    Some(seal(key, w))
}

/// A decoded weight update.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightUpdate {
    /// The update's number.
    pub update: u64,
    /// Layer sizes.
    pub sizes: Vec<usize>,
    /// Weights.
    pub weights: Vec<f64>,
}

/// Decodes a weight update.
pub fn decode_weights(
    key: &Key,
    datagram: &[u8],
) -> std::result::Result<(Session, WeightUpdate), WireError> {
    let (s, mut r) = body(key, datagram, KIND_WEIGHTS, None)?;
    if r.buf.len() < 9 {
        return Err(WireError::Size);
    }
    let layers = r.buf[8] as usize;
    let rest = r.buf.len() - 9;
    if layers > MAX_LAYERS || rest < 2 * layers || !(rest - 2 * layers).is_multiple_of(8) {
        return Err(WireError::Size);
    }
    let update = r.u64();
    r.at += 1;
    let sizes = (0..layers)
        .map(|_| u16::from_le_bytes(r.take()) as usize)
        .collect();
    let weights = (0..(rest - 2 * layers) / 8).map(|_| r.f64()).collect();
    Ok((
        s,
        WeightUpdate {
            update,
            sizes,
            weights,
        },
    ))
}
