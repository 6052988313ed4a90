//! The real device over UDP (the [`super::wire`] format): the only code in
//! exobench that touches sockets.
//!
//! The socket is non-blocking. [`UdpDevice::read`] drains every datagram
//! waiting and returns the newest valid sensor frame not seen before;
//! datagrams from another address than the peer, of the wrong size, version
//! or kind, or with a bad checksum are dropped and counted, as are frames
//! whose sequence number is not above the last one taken (stale or
//! duplicated). Nothing allocates after construction.

use std::net::{SocketAddr, UdpSocket};

use crate::device::wire::{self, WireError, COMMAND_FRAME, MAX_FRAME};
use crate::device::{Command, Device, SensorFrame};
use crate::error::{Error, Result};

/// What the link saw: every datagram is in exactly one count.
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
    /// Bad checksum.
    pub bad_checksum: u64,
    /// Sequence number not above the last frame taken (late or repeated).
    pub stale: u64,
    /// Sequence numbers skipped between frames taken (frames lost or
    /// superseded on the way).
    pub gaps: u64,
    /// Commands sent.
    pub commands: u64,
    /// Weight updates sent.
    pub weights_sent: u64,
}

/// The device behind a UDP peer.
#[derive(Debug)]
pub struct UdpDevice {
    socket: UdpSocket,
    peer: SocketAddr,
    last_seq: Option<u64>,
    heartbeat: u32,
    counters: LinkCounters,
    buf: [u8; MAX_FRAME + 1],
}

impl UdpDevice {
    /// Binds `local` and talks to `peer`.
    pub fn connect(local: SocketAddr, peer: SocketAddr) -> Result<UdpDevice> {
        let io = |source| Error::Link {
            endpoint: format!("{local} → {peer}"),
            source,
        };
        let socket = UdpSocket::bind(local).map_err(io)?;
        socket.set_nonblocking(true).map_err(io)?;
        Ok(UdpDevice {
            socket,
            peer,
            last_seq: None,
            heartbeat: 0,
            counters: LinkCounters::default(),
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

    /// Sends one datagram to the peer: true when it went out. A full send
    /// buffer or an unreachable peer loses it (false): the next tick sends
    /// a fresh command, and the device's watchdog covers a silent link.
    fn send(&self, bytes: &[u8]) -> Result<bool> {
        match self.socket.send_to(bytes, self.peer) {
            Ok(_) => Ok(true),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::ConnectionRefused
                ) =>
            {
                Ok(false)
            }
            Err(source) => Err(Error::Link {
                endpoint: format!("send to {}", self.peer),
                source,
            }),
        }
    }

    /// Sends a network to a device that runs the estimator itself (the
    /// reference's design), as update number `seq`; false when it does not
    /// fit one datagram. Not for the tick: call it between ticks.
    pub fn push_weights(&mut self, seq: u64, net: &crate::estimate::net::Net) -> Result<bool> {
        let mut out = [0u8; MAX_FRAME];
        let Some(n) = wire::encode_weights(seq, &net.sizes, &net.w, &mut out) else {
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
        let mut newest: Option<SensorFrame> = None;
        loop {
            let (n, from) = match self.socket.recv_from(&mut self.buf) {
                Ok(x) => x,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                // A previous send's ICMP "port unreachable" shows up here on
                // some systems: the peer is not listening yet; not fatal.
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => continue,
                Err(source) => {
                    return Err(Error::Link {
                        endpoint: format!("receive from {}", self.peer),
                        source,
                    })
                }
            };
            let c = &mut self.counters;
            if from != self.peer {
                c.foreign += 1;
                continue;
            }
            match wire::decode_sensor(&self.buf[..n]) {
                Ok(f) => {
                    if self.last_seq.is_some_and(|s| f.seq <= s)
                        || newest.is_some_and(|m| f.seq <= m.seq)
                    {
                        c.stale += 1;
                    } else {
                        if newest.is_some() {
                            c.superseded += 1;
                        }
                        newest = Some(f);
                    }
                }
                Err(WireError::Size) => c.bad_size += 1,
                Err(WireError::Magic | WireError::Version(_)) => c.bad_version += 1,
                Err(WireError::Kind(_)) => c.bad_kind += 1,
                Err(WireError::Checksum) => c.bad_checksum += 1,
            }
        }
        if let Some(f) = newest {
            if let Some(s) = self.last_seq {
                self.counters.gaps += f.seq - s - 1;
            }
            self.last_seq = Some(f.seq);
            self.counters.frames += 1;
        } else if self.last_seq.is_none() {
            // Not heard from yet: announce ourselves with a zero-torque
            // command, since the device sends only to a host it has heard.
            self.write(&Command::default())?;
        }
        Ok(newest)
    }

    fn write(&mut self, cmd: &Command) -> Result<()> {
        let mut out = [0u8; COMMAND_FRAME];
        self.heartbeat = self.heartbeat.wrapping_add(1);
        wire::encode_command(cmd, self.heartbeat, &mut out);
        if self.send(&out)? {
            self.counters.commands += 1;
        }
        Ok(())
    }

    fn finished(&self) -> bool {
        false
    }
}

/// What a served device saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ServeCounters {
    /// Sensor frames sent.
    pub frames: u64,
    /// Valid commands received.
    pub commands: u64,
    /// Datagrams that were not valid commands, or came from another host
    /// than the first one heard.
    pub dropped: u64,
    /// Ticks with the watchdog tripped (no command within its time): the
    /// device was given zero torque.
    pub watchdog_ticks: u64,
    /// Weight updates taken by the device's own controller.
    pub weight_updates: u64,
    /// Weight updates refused (wrong shape, not finite, out of order, or
    /// no onboard controller to take them).
    pub weights_refused: u64,
}

/// A device served over UDP in the [`wire`] format, in real time: the
/// stand-in for the real exoskeleton (`exobench device-sim`). The first
/// host whose valid command arrives is the peer; frames go to it only.
#[derive(Debug)]
pub struct DeviceServer {
    socket: UdpSocket,
    local: SocketAddr,
}

impl DeviceServer {
    /// Binds `listen` (port 0 picks a free one).
    pub fn bind(listen: SocketAddr) -> Result<DeviceServer> {
        let io = |source| Error::Link {
            endpoint: format!("listen {listen}"),
            source,
        };
        let socket = UdpSocket::bind(listen).map_err(io)?;
        socket.set_nonblocking(true).map_err(io)?;
        let local = socket.local_addr().map_err(io)?;
        Ok(DeviceServer { socket, local })
    }

    /// The address bound.
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Serves `device` every `period` seconds of wall time until it
    /// finishes, `duration` seconds pass, or `stop` is set. Without a
    /// command for `watchdog` seconds the device gets zero torque.
    pub fn run<D: Device>(
        &self,
        device: &mut D,
        period: f64,
        duration: Option<f64>,
        watchdog: f64,
        stop: &std::sync::atomic::AtomicBool,
    ) -> Result<ServeCounters> {
        self.run_with(device, period, duration, watchdog, stop, None)
    }

    /// [`DeviceServer::run`] with the device's own controller: commands in
    /// [`Mode::Onboard`](crate::device::Mode::Onboard) have it make the
    /// torque from the newest frame, with the network of the last weight
    /// update taken.
    pub fn run_with<D: Device>(
        &self,
        device: &mut D,
        period: f64,
        duration: Option<f64>,
        watchdog: f64,
        stop: &std::sync::atomic::AtomicBool,
        mut onboard: Option<&mut crate::device::onboard::Onboard>,
    ) -> Result<ServeCounters> {
        use crate::device::{Clock, Mode, RealClock};
        let mut clock = RealClock::default();
        let mut counters = ServeCounters::default();
        let mut peer: Option<SocketAddr> = None;
        let mut buf = [0u8; MAX_FRAME + 1];
        let mut out = [0u8; wire::SENSOR_FRAME];
        let mut last_command = f64::NEG_INFINITY;
        let mut held = Command::default();
        let mut last: Option<SensorFrame> = None;
        let mut next = 0.0;
        while !device.finished()
            && !stop.load(std::sync::atomic::Ordering::Relaxed)
            && duration.is_none_or(|d| next < d)
        {
            clock.wait_until(next);
            let now = clock.now();
            // The newest valid command of the tick.
            let mut cmd: Option<Command> = None;
            loop {
                match self.socket.recv_from(&mut buf) {
                    Ok((n, from)) => match wire::decode_command(&buf[..n]) {
                        Ok((c, _)) if peer.is_none_or(|p| p == from) => {
                            peer = Some(from);
                            counters.commands += 1;
                            if cmd.is_none_or(|m| c.seq >= m.seq) {
                                cmd = Some(c);
                            }
                        }
                        Err(wire::WireError::Kind(_)) if peer == Some(from) => {
                            match (wire::decode_weights(&buf[..n]), onboard.as_deref_mut()) {
                                (Ok((seq, sizes, w)), Some(o)) => {
                                    if o.set_weights(seq, sizes, w) {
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
                    },
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                    Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => continue,
                    Err(source) => {
                        return Err(Error::Link {
                            endpoint: format!("{} ← host", self.local),
                            source,
                        })
                    }
                }
            }
            // A device holds its last command until the watchdog trips.
            match cmd {
                Some(c) => {
                    last_command = now;
                    held = c;
                }
                None if now - last_command > watchdog => {
                    counters.watchdog_ticks += 1;
                    held = Command {
                        mode: Mode::Off,
                        ..Command::default()
                    };
                }
                None => {}
            }
            // The device starts when a host is heard, then runs every tick.
            let frame = match peer {
                Some(p) => {
                    let out = match (held.mode, onboard.as_deref_mut(), last) {
                        // The device's own controller, on the newest frame.
                        (Mode::Onboard, Some(o), Some(f)) => o.command(&f, held.seq),
                        (Mode::Onboard, ..) => {
                            if let Some(o) = onboard.as_deref_mut() {
                                o.zero();
                            }
                            Command::default()
                        }
                        _ => {
                            if let Some(o) = onboard.as_deref_mut() {
                                o.zero();
                            }
                            held
                        }
                    };
                    device.write(&out)?;
                    device.read()?.map(|f| (p, f))
                }
                None => None,
            };
            if let Some((_, f)) = frame {
                last = Some(f);
            }
            if let Some((p, frame)) = frame {
                wire::encode_sensor(&frame, &mut out);
                match self.socket.send_to(&out, p) {
                    Ok(_) => counters.frames += 1,
                    Err(e)
                        if matches!(
                            e.kind(),
                            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::ConnectionRefused
                        ) => {}
                    Err(source) => {
                        return Err(Error::Link {
                            endpoint: format!("{} → {p}", self.local),
                            source,
                        })
                    }
                }
            }
            next += period;
        }
        Ok(counters)
    }
}
