//! The real device over UDP (the [`super::wire`] format, version 2): the
//! only code in exobench that touches sockets.
//!
//! Both sides authenticate every datagram with the session key, check the
//! session nonces and take sequence numbers strictly increasing within a
//! window ([`wire::SeqWindow`]). The host's socket is connected to the
//! device's address, so the kernel drops datagrams from anyone else before
//! they reach its buffer, and every read drains what is waiting (at most
//! [`MAX_DRAIN`] datagrams, so a flood cannot hold up the tick). Nothing
//! allocates after construction but a weight update.
//!
//! [`DeviceServer`] is the device side (`exobench device-sim`): every
//! command passes its [`Guard`] before the simulated motors, whatever the
//! network said.

use std::net::{SocketAddr, UdpSocket};

use std::path::PathBuf;

use crate::config::testbed::Testbed;
use crate::device::{
    Command, Device, DeviceController, Mode, OnboardEstimator, SafetyCounters, SensorFrame,
    STATUS_CHALLENGE,
};
use crate::error::{Error, Result};
use crate::transport::guard::Guard;
use crate::transport::wire::{
    self, Control, DeviceReport, Key, SeqVerdict, SeqWindow, Session, WireError, COMMAND_FRAME,
    CONTROL_FRAME, MAX_FRAME,
};
use crate::transport::{Endpoint, Opened, Transport};

/// The testbed's `device.udp` section.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UdpSection {
    /// The device's address, `host:port`.
    pub address: String,
    /// The host's address, `host:port` (a loopback device is reached from
    /// loopback whatever this says).
    pub local: String,
    /// The session key's file (64 hex digits, readable by its owner only;
    /// `exobench keygen` makes one), shared by the host and the device. A
    /// relative path is taken from the working folder. The key itself is
    /// never in a testbed, a recording or a log.
    #[serde(default)]
    pub key_file: Option<PathBuf>,
    /// How long a session waits for the device's first frame, ms: the
    /// handshake retries until then, and the session then ends with an
    /// error naming the link.
    #[serde(default = "start_timeout_ms")]
    pub start_timeout_ms: u32,
}

fn start_timeout_ms() -> u32 {
    5000
}

impl UdpSection {
    /// The testbed's section, its addresses checked.
    pub fn of(testbed: &Testbed) -> Result<UdpSection> {
        let s: UdpSection = testbed.device_section(Udp.scheme())?.ok_or_else(|| {
            Error::in_field(&testbed.origin, "device.udp", "no section for the UDP link")
        })?;
        for (key, addr) in [
            ("device.udp.address", &s.address),
            ("device.udp.local", &s.local),
        ] {
            addr.parse::<SocketAddr>().map_err(|e| {
                Error::in_field(
                    &testbed.origin,
                    key,
                    format!("`{addr}` is not host:port ({e})"),
                )
            })?;
        }
        Ok(s)
    }

    /// The session key: `given` (a command line's), else the section's file.
    pub fn key(&self, given: Option<&std::path::Path>, testbed: &Testbed) -> Result<Key> {
        Key::resolve(given, self.key_file.as_deref(), &testbed.origin)
    }
}

/// The UDP transport: exobench's own authenticated wire format
/// ([`wire`]), as `exobench device-sim` serves it.
#[derive(Debug, Clone, Copy)]
pub struct Udp;

impl Transport for Udp {
    fn scheme(&self) -> &'static str {
        "udp"
    }

    fn describe(&self) -> &'static str {
        "exobench's authenticated UDP link, udp:HOST:PORT"
    }

    fn default_address(&self, testbed: &Testbed) -> Result<Option<String>> {
        Ok(testbed
            .device_section::<UdpSection>(self.scheme())?
            .map(|s| s.address))
    }

    fn open(&self, e: &Endpoint) -> Result<Opened> {
        let section = UdpSection::of(e.testbed)?;
        let address = e.address.unwrap_or(&section.address);
        let peer: SocketAddr = address.parse().map_err(|err| {
            Error::Usage(format!("--device udp:{address}: not host:port ({err})"))
        })?;
        let local: SocketAddr = if peer.ip().is_loopback() {
            SocketAddr::from(([127, 0, 0, 1], 0))
        } else {
            // Checked by `UdpSection::of`.
            section.local.parse().expect("checked")
        };
        let key = section.key(e.secret, e.testbed)?;
        Ok(Opened {
            device: Box::new(UdpDevice::connect(local, peer, key)?),
            name: format!("udp:{peer}"),
            frame_sync: 0.5,
            first_frame_s: f64::from(section.start_timeout_ms) / 1000.0,
            threads: Vec::new(),
        })
    }
}

/// Most datagrams one read takes: the rest waits for the next tick, so a
/// flood costs bounded work per tick.
pub const MAX_DRAIN: usize = 256;

/// What the link saw: every datagram received is in exactly one count.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Valid sensor frames taken (the newest of each read).
    pub frames: u64,
    /// Valid frames passed over because a newer one came in the same read.
    pub superseded: u64,
    /// From an address other than the peer.
    pub foreign: u64,
    /// Wrong size.
    pub bad_size: u64,
    /// Not the format's magic, or another version.
    pub bad_version: u64,
    /// Not a sensor frame.
    pub bad_kind: u64,
    /// Not authentic: a bad tag (not sent by a holder of the key, or altered).
    pub auth_failed: u64,
    /// Authentic but of another session: not echoing this host's nonce, or
    /// from another device session than the one bound.
    pub replayed: u64,
    /// Sequence number not above the last frame taken (late or repeated).
    pub stale: u64,
    /// Sequence number too far ahead of the last one taken.
    pub out_of_window: u64,
    /// Sequence numbers skipped between frames taken (frames lost or
    /// superseded on the way).
    pub gaps: u64,
    /// Commands sent.
    pub commands: u64,
    /// Control messages sent (hello, arm, disarm, emergency stop).
    pub controls: u64,
    /// Weight updates sent.
    pub weights_sent: u64,
    /// Challenges answered (a device's frame with no data, to bind).
    pub challenges: u64,
    /// Bindings renewed after [`REBIND_READS`] reads with no frame: the
    /// host said hello again and took a new device session's challenge.
    pub rebinds: u64,
}

/// Reads with no frame after which a bound host says hello again (the
/// device unbinds a host its watchdog lost: after a stall or a flood, they
/// bind afresh).
pub const REBIND_READS: u32 = 25;

/// Reads without a frame between two hellos while binding: a hello, a
/// challenge or its answer lost on the way costs a few periods, not
/// [`REBIND_READS`].
pub const HELLO_RETRY_READS: u32 = 3;

/// One side's session: its nonce, the peer's once heard, the numbers.
#[derive(Clone, Copy)]
struct Link {
    own: u64,
    peer: Option<u64>,
    rx: SeqWindow,
    tx: u64,
}

/// How an authentic datagram's session fields stood.
enum Verdict {
    Take { gap: u64 },
    OtherSession,
    Stale,
    OutOfWindow,
}

impl Link {
    fn new() -> Result<Link> {
        Ok(Link {
            own: wire::nonce()?,
            peer: None,
            rx: SeqWindow::default(),
            tx: 0,
        })
    }

    fn next(&mut self) -> Session {
        self.tx += 1;
        Session {
            sender: self.own,
            peer: self.peer.unwrap_or(0),
            seq: self.tx,
        }
    }

    /// Judges a datagram that must echo our nonce; binds the peer's nonce
    /// on the first one, or (with `rebind`: a host seeking its device
    /// again, and a challenge, which carries no data) on a new one.
    fn check(&mut self, s: &Session, rebind: bool) -> Verdict {
        let other = self.peer.is_some_and(|p| p != s.sender);
        if s.peer != self.own || (other && !rebind) {
            return Verdict::OtherSession;
        }
        let mut rx = if self.peer.is_some() && !other {
            self.rx
        } else {
            SeqWindow::default()
        };
        match rx.accept(s.seq) {
            SeqVerdict::New { gap } => {
                self.peer = Some(s.sender);
                self.rx = rx;
                Verdict::Take { gap }
            }
            SeqVerdict::Replay => Verdict::Stale,
            SeqVerdict::OutOfWindow => Verdict::OutOfWindow,
        }
    }
}

/// The device behind a UDP peer.
#[derive(Debug)]
pub struct UdpDevice {
    socket: UdpSocket,
    peer: SocketAddr,
    key: Key,
    link: Link,
    heartbeat: u32,
    status: u32,
    report: DeviceReport,
    counters: LinkCounters,
    /// Reads in a row with no frame taken, while bound.
    silent: u32,
    /// Seeking the device again after [`REBIND_READS`] silent reads.
    seeking: bool,
    /// A frame of the device session bound has been taken (a challenge
    /// alone binds the session, not yet the device to us).
    framed: bool,
    /// Reads since the last hello or challenge answered, while binding
    /// (`None`: none sent yet, or bound).
    since_hello: Option<u32>,
    buf: [u8; MAX_FRAME + 1],
}

impl std::fmt::Debug for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Link(bound: {})", self.peer.is_some())
    }
}

/// Nothing to take now: no datagram waiting, or (on some systems) a
/// previous send's ICMP "port unreachable", the peer not listening yet.
fn would_block(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::ConnectionRefused
    )
}

impl UdpDevice {
    /// Binds `local` and talks to `peer` with the session `key`.
    pub fn connect(local: SocketAddr, peer: SocketAddr, key: Key) -> Result<UdpDevice> {
        let io = |source| Error::Link {
            endpoint: format!("{local} → {peer}"),
            source,
        };
        let socket = UdpSocket::bind(local).map_err(io)?;
        // Connected: the kernel drops every datagram not from the device.
        socket.connect(peer).map_err(io)?;
        socket.set_nonblocking(true).map_err(io)?;
        Ok(UdpDevice {
            socket,
            peer,
            key,
            link: Link::new()?,
            heartbeat: 0,
            status: 0,
            report: DeviceReport::default(),
            counters: LinkCounters::default(),
            silent: 0,
            seeking: false,
            framed: false,
            since_hello: None,
            buf: [0; MAX_FRAME + 1],
        })
    }

    /// The local address (to tell a peer where to send).
    pub fn local_addr(&self) -> Result<SocketAddr> {
        self.socket.local_addr().map_err(|source| Error::Link {
            endpoint: format!("? → {}", self.peer),
            source,
        })
    }

    /// The counters so far.
    pub fn counters(&self) -> LinkCounters {
        self.counters
    }

    /// The device's own safety counters, as its newest frame said.
    pub fn device_report(&self) -> DeviceReport {
        self.report
    }

    /// Whether a frame of the device session bound has been taken.
    pub fn bound(&self) -> bool {
        self.framed
    }

    /// Binding: no frame yet of the session bound, or seeking the device
    /// again. A challenge from a new device session is then taken.
    fn handshaking(&self) -> bool {
        !self.framed || self.seeking
    }

    /// Sends one datagram: true when it went out. A full send buffer or an
    /// unreachable peer loses it (false): the next tick sends a fresh
    /// command, and the device's watchdog covers a silent link.
    fn send(&self, bytes: &[u8]) -> Result<bool> {
        match self.socket.send(bytes) {
            Ok(_) => Ok(true),
            Err(e) if would_block(&e) => Ok(false),
            Err(source) => Err(Error::Link {
                endpoint: format!("send to {}", self.peer),
                source,
            }),
        }
    }

    /// Sends a control message.
    pub fn control(&mut self, op: Control) -> Result<()> {
        let mut out = [0u8; CONTROL_FRAME];
        let s = self.link.next();
        wire::encode_control(&self.key, &s, op, &mut out);
        if self.send(&out)? {
            self.counters.controls += 1;
        }
        Ok(())
    }
}

impl OnboardEstimator for UdpDevice {
    /// Sends a network (layer sizes and weights, on raw values) to a device
    /// that runs the estimator itself (the reference's design), as update
    /// number `update`; false when it does not fit one datagram. Not for
    /// the tick: call it between ticks.
    fn push_weights(&mut self, update: u64, sizes: &[usize], weights: &[f64]) -> Result<bool> {
        let mut out = [0u8; MAX_FRAME];
        let s = self.link.next();
        let Some(n) = wire::encode_weights(&self.key, &s, update, sizes, weights, &mut out) else {
            return Ok(false);
        };
        if self.send(&out[..n])? {
            self.counters.weights_sent += 1;
        }
        Ok(true)
    }
}

impl Device for UdpDevice {
    fn read(&mut self) -> Result<Option<SensorFrame>> {
        let mut newest: Option<(SensorFrame, u64)> = None;
        let mut challenged = false;
        let handshaking = self.handshaking();
        for _ in 0..MAX_DRAIN {
            let n = match self.socket.recv(&mut self.buf) {
                Ok(n) => n,
                Err(e) if would_block(&e) => break,
                Err(source) => {
                    return Err(Error::Link {
                        endpoint: format!("receive from {}", self.peer),
                        source,
                    })
                }
            };
            let c = &mut self.counters;
            match wire::decode_sensor(&self.key, &self.buf[..n]) {
                Ok((s, f, report)) => match self
                    .link
                    .check(&s, handshaking && f.status & STATUS_CHALLENGE != 0)
                {
                    // Bound to the device's session now; it binds this host
                    // when the next command echoes its nonce. (A late copy
                    // of a challenge answered before, once frames come, is
                    // counted only.)
                    Verdict::Take { .. } if f.status & STATUS_CHALLENGE != 0 => {
                        c.challenges += 1;
                        if self.seeking {
                            c.rebinds += 1;
                        }
                        challenged |= handshaking;
                    }
                    Verdict::Take { gap } => {
                        if let Some((_, g)) = newest.replace((f, gap)) {
                            c.superseded += 1;
                            // The superseded frame's number is skipped too.
                            newest = newest.map(|(f, _)| (f, g + 1 + gap));
                        }
                        self.report = report;
                        self.status = f.status;
                    }
                    Verdict::OtherSession => c.replayed += 1,
                    Verdict::Stale => c.stale += 1,
                    Verdict::OutOfWindow => c.out_of_window += 1,
                },
                Err(WireError::Size) => c.bad_size += 1,
                Err(WireError::Magic | WireError::Version(_)) => c.bad_version += 1,
                Err(WireError::Kind(_)) => c.bad_kind += 1,
                Err(WireError::Auth) => c.auth_failed += 1,
            }
        }
        if challenged && newest.is_none() {
            // Answered at once with zero torque, which echoes the device's
            // nonce: the device binds this host, and frames follow.
            self.write(&Command::default())?;
        }
        if let Some((f, gap)) = newest {
            // Gaps are between frames taken: what came before the first
            // one (numbers the device used before, frames it superseded)
            // is none.
            if self.counters.frames > 0 {
                self.counters.gaps += gap;
            }
            self.counters.frames += 1;
            self.silent = 0;
            self.seeking = false;
            self.framed = true;
            self.since_hello = None;
            return Ok(Some(f));
        }
        if challenged {
            // A binding under way: the answer just went out; until a frame
            // of it comes, hellos follow every few reads (the answer, or
            // the challenge, may be lost).
            self.seeking = false;
            self.framed = false;
            self.silent = 0;
            self.since_hello = Some(0);
            return Ok(None);
        }
        if self.framed {
            self.silent = self.silent.saturating_add(1);
            // Not answered for a while: the device may have unbound us (its
            // watchdog, after a stall or a flood). Say hello again, and take
            // its challenge from a new device session; its frames of the
            // old one are still taken if it kept us.
            self.seeking = self.silent >= REBIND_READS;
        }
        if !self.framed || self.seeking {
            // Not heard from yet (or no more): a hello, to which the device
            // answers with a challenge that echoes our nonce; again every
            // few reads until a frame comes, whatever was lost.
            match self.since_hello {
                Some(n) if n + 1 < HELLO_RETRY_READS => self.since_hello = Some(n + 1),
                _ => {
                    self.since_hello = Some(0);
                    self.control(Control::Hello)?;
                }
            }
        }
        Ok(None)
    }

    fn write(&mut self, cmd: &Command) -> Result<()> {
        let mut out = [0u8; COMMAND_FRAME];
        self.heartbeat = self.heartbeat.wrapping_add(1);
        let s = self.link.next();
        wire::encode_command(&self.key, &s, cmd, self.heartbeat, &mut out);
        if self.send(&out)? {
            self.counters.commands += 1;
        }
        Ok(())
    }

    fn finished(&self) -> bool {
        false
    }

    fn arm(&mut self) -> Result<()> {
        // The device then says so in its next frame; its emergency stop
        // stays latched whatever is asked.
        self.control(Control::Arm)
    }

    fn disarm(&mut self) -> Result<()> {
        self.control(Control::Disarm)
    }

    fn emergency_stop(&mut self) -> Result<()> {
        self.control(Control::EmergencyStop)
    }

    fn onboard(&mut self) -> Option<&mut dyn OnboardEstimator> {
        Some(self)
    }

    fn link_report(&self) -> Vec<(&'static str, u64)> {
        let c = &self.counters;
        vec![
            ("frames", c.frames),
            ("superseded", c.superseded),
            ("foreign", c.foreign),
            ("bad_size", c.bad_size),
            ("bad_version", c.bad_version),
            ("bad_kind", c.bad_kind),
            ("auth_failed", c.auth_failed),
            ("replayed", c.replayed),
            ("stale", c.stale),
            ("out_of_window", c.out_of_window),
            ("gaps", c.gaps),
            ("commands", c.commands),
            ("controls", c.controls),
            ("weights_sent", c.weights_sent),
            ("challenges", c.challenges),
            ("rebinds", c.rebinds),
        ]
    }

    fn safety(&self) -> SafetyCounters {
        let c = &self.counters;
        let r = &self.report;
        SafetyCounters {
            host_rejected: c.auth_failed + c.bad_size + c.bad_version + c.bad_kind,
            host_stale: c.replayed + c.stale + c.out_of_window,
            device_rejected: u64::from(r.auth_failed),
            device_stale: u64::from(r.replayed),
            device_clamped: u64::from(r.clamped),
            device_refused: u64::from(r.refused),
            device_watchdog: u64::from(r.watchdog),
            status: self.status,
            ..SafetyCounters::default()
        }
    }
}

/// What a served device saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ServeCounters {
    /// Sensor frames sent.
    pub frames: u64,
    /// Valid commands taken.
    pub commands: u64,
    /// Control messages taken (hello, arm, disarm, emergency stop).
    pub controls: u64,
    /// Datagrams not taken: malformed or not authentic, replayed, of
    /// another session, or from another address than the bound host.
    pub dropped: u64,
    /// From another address than the bound host.
    pub foreign: u64,
    /// Ticks with the watchdog tripped (no fresh heartbeat within its
    /// time): the device was disarmed, zero torque.
    pub watchdog_ticks: u64,
    /// Weight updates taken by the device's own controller.
    pub weight_updates: u64,
    /// Weight updates refused (wrong shape, not finite, out of order, or
    /// no onboard controller to take them).
    pub weights_refused: u64,
    /// Hellos of a host session bound before, refused as replays.
    pub replayed_hellos: u64,
    /// Commands taken on the bound host's own socket (apart from any flood).
    pub on_session_socket: u64,
}

/// A device served over UDP in the [`wire`] format, in real time: the
/// stand-in for the real exoskeleton (`exobench device-sim`). The first
/// host that echoes the device's nonce is bound; frames go to it only.
#[derive(Debug)]
pub struct DeviceServer {
    socket: UdpSocket,
    local: SocketAddr,
    key: Key,
}

/// Host nonces a device remembers having bound: a hello that names one is
/// a replay.
const PAST_HOSTS: usize = 16;

/// The device side's state between ticks.
struct Served {
    link: Link,
    host: Option<SocketAddr>,
    /// A socket on the device's own address connected to the bound host:
    /// the kernel queues the host's datagrams there, apart from everyone
    /// else's, and it is drained first.
    session: Option<UdpSocket>,
    /// The host sessions bound before, each nonce with the last number
    /// taken from it (a ring).
    past: [(u64, u64); PAST_HOSTS],
    bound: usize,
    heartbeat: Option<u32>,
    last_fed: f64,
    held: Command,
}

impl Served {
    /// Whether a hello of host session `nonce` numbered `seq` is a replay:
    /// that session was bound before (or is now) and sent later numbers.
    /// A host that says hello again after a stall numbers on.
    fn replayed_hello(&self, nonce: u64, seq: u64) -> bool {
        let now = self.link.peer.map(|p| (p, self.link.rx.last()));
        self.past[..self.bound.min(PAST_HOSTS)]
            .iter()
            .chain(now.iter())
            .any(|&(n, last)| n == nonce && seq <= last)
    }

    /// The host at `from` bound, with the nonce its datagram gave.
    fn bind(&mut self, from: SocketAddr, local: SocketAddr, now: f64) {
        self.host = Some(from);
        self.last_fed = now;
        // Without its own socket the host shares the listening one: slower
        // under a flood, not wrong.
        self.session = shared_socket(local)
            .and_then(|s| s.connect(from).map(|()| s))
            .ok();
    }

    /// The host gone silent past the watchdog: unbound, with a new nonce,
    /// so nothing recorded from the old binding can be replayed into a
    /// new one.
    fn unbind(&mut self) -> Result<()> {
        if let Some(n) = self.link.peer {
            self.past[self.bound % PAST_HOSTS] = (n, self.link.rx.last());
            self.bound += 1;
        }
        self.host = None;
        self.session = None;
        self.link = Link::new()?;
        self.heartbeat = None;
        Ok(())
    }
}

/// A non-blocking UDP socket on `addr` that another may share
/// (`SO_REUSEADDR`): the device's listening socket, and its session
/// socket connected to the bound host.
fn shared_socket(addr: SocketAddr) -> std::io::Result<UdpSocket> {
    use socket2::{Domain, Protocol, Socket, Type};
    let s = Socket::new(Domain::for_address(addr), Type::DGRAM, Some(Protocol::UDP))?;
    s.set_reuse_address(true)?;
    s.bind(&addr.into())?;
    s.set_nonblocking(true)?;
    Ok(s.into())
}

impl DeviceServer {
    /// Binds `listen` (port 0 picks a free one) with the session `key`.
    pub fn bind(listen: SocketAddr, key: Key) -> Result<DeviceServer> {
        let io = |source| Error::Link {
            endpoint: format!("listen {listen}"),
            source,
        };
        let socket = shared_socket(listen).map_err(io)?;
        let local = socket.local_addr().map_err(io)?;
        Ok(DeviceServer { socket, local, key })
    }

    /// The address bound.
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Serves `device` every `period` seconds of wall time until it
    /// finishes, `duration` seconds pass, or `stop` is set; every command
    /// passes `guard`. Without a fresh heartbeat for `watchdog` seconds the
    /// device is disarmed.
    pub fn run<D: Device>(
        &self,
        device: &mut D,
        guard: &mut Guard,
        period: f64,
        duration: Option<f64>,
        watchdog: f64,
        stop: &std::sync::atomic::AtomicBool,
    ) -> Result<ServeCounters> {
        self.run_with(device, guard, period, duration, watchdog, stop, None)
    }

    /// [`DeviceServer::run`] with the device's own controller: commands in
    /// [`Mode::Onboard`] have it make the torque from the newest frame,
    /// with the network of the last weight update taken; its torque passes
    /// the guard as the host's would.
    #[allow(clippy::too_many_arguments)]
    pub fn run_with<D: Device>(
        &self,
        device: &mut D,
        guard: &mut Guard,
        period: f64,
        duration: Option<f64>,
        watchdog: f64,
        stop: &std::sync::atomic::AtomicBool,
        mut onboard: Option<&mut dyn DeviceController>,
    ) -> Result<ServeCounters> {
        use crate::device::{Clock, RealClock};
        let mut clock = RealClock::default();
        let mut counters = ServeCounters::default();
        let mut st = Served {
            link: Link::new()?,
            host: None,
            session: None,
            past: [(0, 0); PAST_HOSTS],
            bound: 0,
            heartbeat: None,
            last_fed: 0.0,
            held: Command::default(),
        };
        let mut buf = [0u8; MAX_FRAME + 1];
        let mut out = [0u8; wire::SENSOR_FRAME];
        let mut last: Option<SensorFrame> = None;
        let mut next = 0.0;
        while !device.finished()
            && !stop.load(std::sync::atomic::Ordering::Relaxed)
            && duration.is_none_or(|d| next < d)
        {
            clock.wait_until(next);
            let now = clock.now();
            // The bound host first, on its own socket; then everyone else.
            // (Taken out while drained: a binding in the listening drain
            // opens a new one, which then stays.)
            let session = st.session.take();
            let mut challenge = None;
            for (socket, own) in session
                .iter()
                .map(|s| (s, true))
                .chain([(&self.socket, false)])
            {
                let before = counters.commands;
                let c = self.drain(
                    socket,
                    &mut buf,
                    &mut st,
                    guard,
                    onboard.as_deref_mut(),
                    now,
                    &mut counters,
                );
                if own {
                    counters.on_session_socket += counters.commands - before;
                }
                challenge = challenge.or(c?);
            }
            st.session = st.session.take().or(session);
            if st.host.is_some() && now - st.last_fed > watchdog {
                if guard.armed() {
                    guard.watchdog_trip();
                }
                counters.watchdog_ticks += 1;
                st.held = Command::default();
                // A host silent past the watchdog, the device disarmed: a new
                // host session may bind (the host restarted, or answers again
                // after a stall).
                st.unbind()?;
            }
            // The device runs once a host is bound, then every tick.
            if st.host.is_some() || last.is_some() {
                let want = match (st.held.mode, onboard.as_deref_mut(), last) {
                    (Mode::Onboard, Some(o), Some(f)) => o.command(&f, st.held.seq),
                    (Mode::Onboard, ..) => Command::default(),
                    _ => st.held,
                };
                if want.mode != Mode::Onboard {
                    if let Some(o) = onboard.as_deref_mut() {
                        o.zero();
                    }
                }
                let applied = guard.apply(&want, period);
                device.write(&applied)?;
                if let Some(mut f) = device.read()? {
                    f.status |= guard.status();
                    last = Some(f);
                }
            }
            let frame = last.unwrap_or_default();
            // The bound host gets the frame; a host answering a hello gets
            // a challenge, with no sensor data, until it proves it heard it.
            // No challenge once a host bound in this tick's drain: its
            // frame follows, and nothing else of the session is numbered.
            let challenge = challenge.filter(|_| st.host.is_none());
            let targets = [
                st.host.map(|h| (h, st.link.peer, false)),
                challenge.map(|(to, peer)| (to, peer, true)),
            ];
            for (to, peer, challenging) in targets.into_iter().flatten() {
                let s = Session {
                    peer: peer.unwrap_or(0),
                    ..st.link.next()
                };
                let (f, report) = if challenging {
                    let f = SensorFrame {
                        seq: s.seq,
                        status: STATUS_CHALLENGE,
                        ..SensorFrame::default()
                    };
                    (f, DeviceReport::default())
                } else {
                    (
                        SensorFrame {
                            seq: s.seq,
                            ..frame
                        },
                        guard.report(),
                    )
                };
                wire::encode_sensor(&self.key, &s, &f, &report, &mut out);
                match self.socket.send_to(&out, to) {
                    Ok(_) => counters.frames += 1,
                    Err(e) if would_block(&e) => {}
                    Err(source) => {
                        return Err(Error::Link {
                            endpoint: format!("{} → {to}", self.local),
                            source,
                        })
                    }
                }
            }
            next += period;
        }
        Ok(counters)
    }

    /// Takes what is waiting (at most [`MAX_DRAIN`] datagrams): the newest
    /// command is held, controls go to the guard, weights to the onboard
    /// controller. Returns where to answer a hello from a host not bound
    /// (one per tick), with the nonce to echo.
    #[allow(clippy::too_many_arguments)]
    fn drain<'o>(
        &self,
        socket: &UdpSocket,
        buf: &mut [u8; MAX_FRAME + 1],
        st: &mut Served,
        guard: &mut Guard,
        mut onboard: Option<&mut (dyn DeviceController + 'o)>,
        now: f64,
        counters: &mut ServeCounters,
    ) -> Result<Option<(SocketAddr, Option<u64>)>> {
        let mut challenge = None;
        let mut newest: Option<(Command, u32)> = None;
        for _ in 0..MAX_DRAIN {
            let (n, from) = match socket.recv_from(buf) {
                Ok(x) => x,
                Err(e) if would_block(&e) => break,
                Err(source) => {
                    return Err(Error::Link {
                        endpoint: format!("{} ← host", self.local),
                        source,
                    })
                }
            };
            let report = guard.report_mut();
            // Cheap first: a bound device takes nothing from elsewhere, and
            // reports it as refused (a stranger talking to the device is
            // an event for the audit).
            if st.host.is_some_and(|h| h != from) {
                counters.foreign += 1;
                counters.dropped += 1;
                report.auth_failed = report.auth_failed.saturating_add(1);
                continue;
            }
            let d = &buf[..n];
            let kind = match wire::open(&self.key, d) {
                Ok((k, s, _)) => (k, s),
                Err(_) => {
                    report.auth_failed = report.auth_failed.saturating_add(1);
                    counters.dropped += 1;
                    continue;
                }
            };
            if kind.0 == wire::KIND_CONTROL {
                if let Ok((s, Control::Hello)) = wire::decode_control(&self.key, d) {
                    if st.replayed_hello(s.sender, s.seq) {
                        // A hello of a host session that was bound before:
                        // recorded, answered with nothing.
                        report.replayed = report.replayed.saturating_add(1);
                        counters.dropped += 1;
                        counters.replayed_hellos += 1;
                        continue;
                    }
                    if st.host.is_none() {
                        challenge = Some((from, Some(s.sender)));
                    }
                    counters.controls += 1;
                    continue;
                }
            }
            match st.link.check(&kind.1, false) {
                Verdict::Take { .. } => {}
                _ => {
                    report.replayed = report.replayed.saturating_add(1);
                    counters.dropped += 1;
                    continue;
                }
            }
            if st.host.is_none() {
                st.bind(from, self.local, now);
            }
            match kind.0 {
                wire::KIND_COMMAND => match wire::decode_command(&self.key, d) {
                    Ok((_, c, beat)) => {
                        counters.commands += 1;
                        newest = Some((c, beat));
                    }
                    Err(_) => {
                        report.auth_failed = report.auth_failed.saturating_add(1);
                        counters.dropped += 1;
                    }
                },
                wire::KIND_CONTROL => match wire::decode_control(&self.key, d) {
                    Ok((_, op)) => {
                        counters.controls += 1;
                        guard.control(op);
                        if op != Control::Arm {
                            st.held = Command::default();
                        }
                    }
                    Err(_) => counters.dropped += 1,
                },
                wire::KIND_WEIGHTS => {
                    match (wire::decode_weights(&self.key, d), onboard.as_deref_mut()) {
                        (Ok((_, u)), Some(o)) => {
                            if o.set_weights(u.update, u.sizes, u.weights) {
                                counters.weight_updates += 1;
                            } else {
                                counters.weights_refused += 1;
                            }
                        }
                        (Ok(_), None) => counters.weights_refused += 1,
                        (Err(_), _) => counters.dropped += 1,
                    }
                }
                _ => counters.dropped += 1,
            }
        }
        if let Some((c, beat)) = newest {
            // The watchdog is fed only by a heartbeat that moved: a host stuck
            // sending the same command does not keep the device armed.
            if st.heartbeat != Some(beat) {
                st.last_fed = now;
                st.heartbeat = Some(beat);
            }
            st.held = c;
        }
        Ok(challenge)
    }
}
