//! What both sides of the link keep of a session: their own nonce, the
//! peer's once heard, the numbers taken and sent; and how an authentic
//! datagram's session fields stand against them.

use crate::error::Result;
use crate::transport::wire::{self, SeqVerdict, SeqWindow, Session};

/// One side's session: its nonce, the peer's once heard, the numbers.
#[derive(Clone, Copy)]
pub(super) struct Link {
    pub(super) own: u64,
    pub(super) peer: Option<u64>,
    pub(super) rx: SeqWindow,
    pub(super) tx: u64,
}

/// How an authentic datagram's session fields stood.
pub(super) enum Verdict {
    Take { gap: u64 },
    OtherSession,
    Stale,
    OutOfWindow,
}

impl Link {
    pub(super) fn new() -> Result<Link> {
        Ok(Link {
            own: wire::nonce()?,
            peer: None,
            rx: SeqWindow::default(),
            tx: 0,
        })
    }

    pub(super) fn next(&mut self) -> Session {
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
    pub(super) fn check(&mut self, s: &Session, rebind: bool) -> Verdict {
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

impl std::fmt::Debug for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Link(bound: {})", self.peer.is_some())
    }
}

/// Nothing to take now: no datagram waiting, or (on some systems) a
/// previous send's ICMP "port unreachable", the peer not listening yet.
pub(super) fn would_block(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::ConnectionRefused
    )
}
