//! The device's side of the link: [`DeviceServer`] (`exobench
//! device-sim`), which binds the first host that echoes its nonce, sends
//! frames to it only, and passes every command through its [`Guard`].

use std::net::{SocketAddr, UdpSocket};

use crate::device::{Command, Device, DeviceController, Mode, SensorFrame, STATUS_CHALLENGE};
use crate::error::{Error, Result};
use crate::transport::guard::Guard;
use crate::transport::wire::{self, Control, DeviceReport, Key, Session, MAX_FRAME};

use super::link::{would_block, Link, Verdict};
use super::MAX_DRAIN;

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
