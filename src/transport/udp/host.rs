//! The host's side of the link: [`UdpDevice`], the [`Device`] the driver
//! runs. It binds in three datagrams (a hello, the device's challenge, its
//! answer), says hello again every [`HELLO_RETRY_READS`] reads until the
//! bound session's first frame, and seeks the device again after
//! [`REBIND_READS`] silent reads.

use std::net::{SocketAddr, UdpSocket};

use crate::device::{
    Command, Device, OnboardEstimator, SafetyCounters, SensorFrame, STATUS_CHALLENGE,
};
use crate::error::{Error, Result};
use crate::transport::wire::{
    self, Control, DeviceReport, Key, WireError, COMMAND_FRAME, CONTROL_FRAME, MAX_FRAME,
};

use super::link::{would_block, Link, Verdict};
use super::MAX_DRAIN;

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
