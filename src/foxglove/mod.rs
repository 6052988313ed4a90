//! The live view of a session in Foxglove: the recording's topics, with the
//! same ROS 2 types and CDR bytes, streamed over the Foxglove WebSocket
//! protocol while the session runs, plus `/exo/live_scores` (JSON): the live
//! indicators and the controller's state. Open
//! `ws://<host>:<port>` in Foxglove (or Lichtblick) and the panels made for
//! a recording work on the live session. The server ([`server`]) speaks
//! both the `foxglove.sdk.v1*` and the `foxglove.websocket.v1` subprotocols;
//! who may watch ([`access`]): a browser's Origin is checked, and, when a
//! [`Token`] is given, only the viewers that present it are admitted.
//!
//! Like the recorder, the tick hands a `Copy` record to a bounded queue
//! (dropped and counted when full); a thread encodes and logs. Frames are
//! thinned to at most 100 per second, enough for a display.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use crate::error::{Error, Result};
use crate::names::topic;
use crate::pi::live::{Headline, LiveView};
use crate::record::{cdr::Cdr, encode_tick, session_topics, TOPICS};
use crate::tick::{tick_queue, Backpressure, Recorder, TickReceiver, TickRecord, TickSender};

pub mod access;
pub mod server;

pub use access::{Access, Token};
use server::{Channel, Server};

/// The live stream of a session.
pub struct FoxgloveStream {
    queue: TickSender,
    handle: Option<JoinHandle<()>>,
    server: Option<Arc<Server>>,
    addr: SocketAddr,
}

impl FoxgloveStream {
    /// Serves the stream on `addr` (port 0 picks one) to the viewers
    /// `access` admits, for a session ticking at `rate_hz`; `view` adds the
    /// live scores.
    pub fn start(
        addr: SocketAddr,
        access: Access,
        rate_hz: f64,
        view: Option<Arc<Mutex<LiveView>>>,
    ) -> Result<Self> {
        let mut channels: Vec<Channel> = session_topics()
            .into_iter()
            .map(|t| Channel {
                topic: t.topic,
                encoding: "cdr",
                schema_name: t.schema_name.to_owned(),
                schema_encoding: "ros2msg",
                schema: t.schema.to_owned(),
            })
            .collect();
        channels.push(Channel {
            topic: topic::LIVE_SCORES.to_owned(),
            encoding: "json",
            schema_name: "exobench.LiveScores".to_owned(),
            schema_encoding: "jsonschema",
            // Derived from the headline's own serialization.
            schema: Headline::json_schema().to_string(),
        });
        let server = Arc::new(Server::bind(addr, "exobench", channels, access)?);
        let bound = server.addr();
        let (queue, rx) = tick_queue(4096, Backpressure::Drop);
        let every = (rate_hz / 100.0).round().max(1.0) as u64;
        let out = server.clone();
        let handle = std::thread::Builder::new()
            .name("exobench-foxglove".into())
            .spawn(move || stream_loop(rx, &out, view, every))
            .map_err(|e| Error::Link {
                endpoint: format!("live view ws://{bound}"),
                source: e,
            })?;
        Ok(FoxgloveStream {
            queue,
            handle: Some(handle),
            server: Some(server),
            addr: bound,
        })
    }

    /// The address served.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Records the queue dropped.
    pub fn dropped(&self) -> u64 {
        self.queue.dropped()
    }

    /// Viewers refused (origin, token, subprotocol, too many) so far.
    pub fn refused(&self) -> u64 {
        self.server.as_ref().map_or(0, |s| s.refused())
    }

    /// Streams what is queued, then closes the server.
    pub fn stop(mut self) {
        self.close();
    }

    fn close(&mut self) {
        self.queue.close();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
        // The stream thread's copy went with it: the server stops here.
        self.server.take();
    }
}

impl Drop for FoxgloveStream {
    fn drop(&mut self) {
        self.close();
    }
}

impl Recorder for FoxgloveStream {
    fn record(&mut self, r: &TickRecord) {
        self.queue.push(r);
    }
}

fn stream_loop(rx: TickReceiver, server: &Server, view: Option<Arc<Mutex<LiveView>>>, every: u64) {
    let mut cdr = Cdr::default();
    let mut n = 0u64;
    let mut next_scores = f64::NEG_INFINITY;
    let _ = rx.for_each(|r| -> std::result::Result<(), ()> {
        n += 1;
        if !(n - 1).is_multiple_of(every) {
            return Ok(());
        }
        let _ = encode_tick(&mut cdr, r, |i, ns, data| {
            server.publish(i, ns, data);
            Ok::<(), ()>(())
        });
        if r.frame.time < next_scores {
            return Ok(());
        }
        next_scores = r.frame.time + 0.5;
        let Some(v) = view.as_ref().and_then(|v| v.lock().ok().map(|g| g.clone())) else {
            return Ok(());
        };
        let msg = serde_json::to_string(&v.headline()).unwrap_or_default();
        let ns = (r.frame.time.max(0.0) * 1e9).round() as u64;
        server.publish(TOPICS, ns, msg.as_bytes());
        Ok(())
    });
}
