//! A Foxglove WebSocket server: the protocol's server side for fixed,
//! advertised-once channels, on `tungstenite`'s WebSocket, with the access
//! control a live view of a worn device needs.
//!
//! Why not the `foxglove` crate: 0.30 negotiates only `foxglove.sdk.v1*`,
//! which refuses Lichtblick, older Foxglove Studio releases and the
//! reference client `@foxglove/ws-protocol` (they offer
//! `foxglove.websocket.v1`), and it has no hook for checking the Origin or a
//! token in the handshake. The part of the protocol a stream of fixed
//! channels needs (server info, advertise, subscribe, unsubscribe, message
//! data, status) is small; the WebSocket itself stays a well-kept crate's.
//!
//! ## Subprotocols
//! The first of these that the client offers is selected (exact match):
//! - `foxglove.sdk.v1.1`: channels name their schema by id, in a schema
//!   table sent with the advertisement;
//! - `foxglove.sdk.v1` and `foxglove.websocket.v1`: the same messages, with
//!   the schema inline in each channel.
//!
//! A client offering none of them gets HTTP 400 naming the ones served.
//!
//! ## Access
//! Who may watch is [`super::access`]: a browser page's Origin, the
//! viewer's token, the subprotocol offered.
//!
//! ## Bounds
//! - At most [`MAX_CLIENTS`] viewers. Only a connection whose handshake was
//!   admitted (origin, token, subprotocol) holds a viewer's slot, so
//!   connections that never finish their handshake cannot lock the
//!   operator out.
//! - Connections still in their handshake are capped apart: at most
//!   [`MAX_PENDING_PER_SOURCE`] from one address and [`MAX_PENDING`] in
//!   all. A new connection over either cap closes the oldest one waiting
//!   (of its address, or of all), so a newcomer always gets its turn: an
//!   operator's handshake takes milliseconds, an idle one is what gets cut.
//! - A handshake must arrive within 2 s and 16 KiB.
//! - A client message is at most 64 KiB; a client holds at most
//!   [`MAX_SUBSCRIPTIONS`] subscriptions.
//! - A viewer that cannot keep up loses messages (counted) and is dropped
//!   when 8 MiB wait for it: the session never waits for a viewer.

use std::io::{self, Read, Write};
use std::net::{IpAddr, Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::http::StatusCode;
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

use crate::error::{Error, Result};

use super::access::quote;
pub use super::access::{Access, Token, DEFAULT_ORIGINS, SUBPROTOCOLS};

/// Viewers served at once: connections whose handshake was admitted.
pub const MAX_CLIENTS: usize = 8;

/// Connections in their handshake from one address; one more closes the
/// oldest of them.
pub const MAX_PENDING_PER_SOURCE: usize = 4;

/// Connections in their handshake in all; one more closes the oldest.
pub const MAX_PENDING: usize = 64;

/// Subscriptions one viewer may hold.
pub const MAX_SUBSCRIPTIONS: usize = 256;

const HANDSHAKE_TIME: Duration = Duration::from_secs(2);
const HANDSHAKE_BYTES: usize = 16 * 1024;
const MAX_CLIENT_MESSAGE: usize = 64 * 1024;
const MAX_BACKLOG: usize = 8 * 1024 * 1024;
/// Messages queued for one viewer before new ones are dropped.
const QUEUE: usize = 4096;
/// How long a viewer's loop waits for its socket: its latency.
const POLL: Duration = Duration::from_millis(10);
/// One channel the server advertises.
#[derive(Debug, Clone)]
pub struct Channel {
    /// Its topic.
    pub topic: String,
    /// The message encoding (`cdr`, `json`).
    pub encoding: &'static str,
    /// The schema's name.
    pub schema_name: String,
    /// The schema's encoding (`ros2msg`, `jsonschema`: text, sent as it is).
    pub schema_encoding: &'static str,
    /// The schema.
    pub schema: String,
}

/// What the server counted.
#[derive(Debug, Default)]
struct Counts {
    refused: AtomicU64,
    dropped: AtomicU64,
    evicted: AtomicU64,
}

/// A message for the viewers: channel index, log time ns, payload.
type Out = (u32, u64, Arc<[u8]>);

/// A running server.
pub struct Server {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    viewers: Arc<Mutex<Vec<SyncSender<Out>>>>,
    counts: Arc<Counts>,
    accept: Option<JoinHandle<()>>,
}

impl Server {
    /// Listens on `addr` (port 0 picks one) for viewers of `channels`,
    /// whose ids are their indices plus one.
    pub fn bind(
        addr: SocketAddr,
        name: &str,
        channels: Vec<Channel>,
        access: Access,
    ) -> Result<Server> {
        let link = |e: io::Error| Error::Link {
            endpoint: format!("live view ws://{addr}"),
            source: e,
        };
        let listener = TcpListener::bind(addr).map_err(link)?;
        let bound = listener.local_addr().map_err(link)?;
        // Polled, so that stopping needs no connection to wake it.
        listener.set_nonblocking(true).map_err(link)?;
        let stop = Arc::new(AtomicBool::new(false));
        let viewers = Arc::new(Mutex::new(Vec::new()));
        let counts = Arc::new(Counts::default());
        let session = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let info = serde_json::json!({
            "op": "serverInfo",
            "name": name,
            "capabilities": [],
            "metadata": {"exobench": crate::version::VERSION},
            "sessionId": session.to_string(),
        })
        .to_string();
        let shared = Arc::new(Shared {
            channels,
            access,
            info,
            stop: stop.clone(),
            viewers: viewers.clone(),
            counts: counts.clone(),
            watching: AtomicUsize::new(0),
        });
        let accept = std::thread::Builder::new()
            .name("exobench-live-view".into())
            .spawn(move || accept_loop(listener, shared))
            .map_err(link)?;
        Ok(Server {
            addr: bound,
            stop,
            viewers,
            counts,
            accept: Some(accept),
        })
    }

    /// The address served.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Sends a message of channel `index` to the viewers subscribed to it;
    /// never waits.
    pub fn publish(&self, index: usize, log_time_ns: u64, data: &[u8]) {
        let Ok(mut viewers) = self.viewers.lock() else {
            return;
        };
        if viewers.is_empty() {
            return;
        }
        let data: Arc<[u8]> = Arc::from(data);
        viewers.retain(
            |tx| match tx.try_send((index as u32, log_time_ns, data.clone())) {
                Ok(()) => true,
                Err(TrySendError::Full(_)) => {
                    self.counts.dropped.fetch_add(1, Ordering::Relaxed);
                    true
                }
                Err(TrySendError::Disconnected(_)) => false,
            },
        );
    }

    /// Connections refused (origin, token, subprotocol, too many viewers, a
    /// bad handshake).
    pub fn refused(&self) -> u64 {
        self.counts.refused.load(Ordering::Relaxed)
    }

    /// Connections in their handshake closed to make room for a newer one
    /// ([`MAX_PENDING_PER_SOURCE`], [`MAX_PENDING`]).
    pub fn evicted(&self) -> u64 {
        self.counts.evicted.load(Ordering::Relaxed)
    }

    /// Messages a slow viewer lost.
    pub fn dropped(&self) -> u64 {
        self.counts.dropped.load(Ordering::Relaxed)
    }

    /// Closes every viewer's connection and stops listening.
    pub fn stop(mut self) {
        self.close();
    }

    fn close(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.accept.take() {
            let _ = h.join();
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.close();
    }
}

struct Shared {
    channels: Vec<Channel>,
    access: Access,
    info: String,
    stop: Arc<AtomicBool>,
    viewers: Arc<Mutex<Vec<SyncSender<Out>>>>,
    counts: Arc<Counts>,
    /// Viewers admitted and not yet gone: the slots taken.
    watching: AtomicUsize,
}

/// A connection in its handshake, as the accept loop keeps it: a handle to
/// close it by, and the flag its thread sets when the handshake is over.
struct Pending {
    source: IpAddr,
    socket: TcpStream,
    over: Arc<AtomicBool>,
}

fn accept_loop(listener: TcpListener, shared: Arc<Shared>) {
    let mut threads: Vec<JoinHandle<()>> = Vec::new();
    // Oldest first.
    let mut pending: Vec<Pending> = Vec::new();
    while !shared.stop.load(Ordering::Relaxed) {
        threads.retain(|h| !h.is_finished());
        pending.retain(|p| !p.over.load(Ordering::Relaxed));
        match listener.accept() {
            Ok((stream, peer)) => {
                make_room(&mut pending, peer.ip(), &shared.counts);
                let Ok(socket) = stream.try_clone() else {
                    shared.counts.refused.fetch_add(1, Ordering::Relaxed);
                    continue;
                };
                let over = Arc::new(AtomicBool::new(false));
                let (s, o) = (shared.clone(), over.clone());
                match std::thread::Builder::new()
                    .name("exobench-viewer".into())
                    .spawn(move || serve(stream, &s, &o))
                {
                    Ok(h) => {
                        threads.push(h);
                        pending.push(Pending {
                            source: peer.ip(),
                            socket,
                            over,
                        });
                    }
                    Err(_) => {
                        shared.counts.refused.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
            // Nothing to accept yet, or a connection that failed before it
            // was accepted: look again shortly.
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
    for p in &pending {
        let _ = p.socket.shutdown(Shutdown::Both);
    }
    for h in threads {
        let _ = h.join();
    }
}

/// Closes the oldest connection in its handshake when one more from
/// `source` would pass a cap: its thread's next read ends the handshake.
fn make_room(pending: &mut Vec<Pending>, source: IpAddr, counts: &Counts) {
    let mine = pending.iter().filter(|p| p.source == source).count();
    let victim = if mine >= MAX_PENDING_PER_SOURCE {
        pending.iter().position(|p| p.source == source)
    } else if pending.len() >= MAX_PENDING {
        Some(0)
    } else {
        None
    };
    if let Some(i) = victim {
        let p = pending.remove(i);
        let _ = p.socket.shutdown(Shutdown::Both);
        counts.evicted.fetch_add(1, Ordering::Relaxed);
    }
}

/// A viewer's slot, given back when the viewer goes.
struct Slot<'a>(&'a AtomicUsize);

impl<'a> Slot<'a> {
    fn take(watching: &'a AtomicUsize) -> Option<Slot<'a>> {
        watching
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                (n < MAX_CLIENTS).then_some(n + 1)
            })
            .ok()
            .map(|_| Slot(watching))
    }
}

impl Drop for Slot<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

/// A socket whose reads, during the handshake, end by a deadline and a byte
/// budget (a client trickling bytes or sending endless headers holds no
/// thread); after it, reads pass through with the socket's short timeout.
struct Bounded {
    s: TcpStream,
    budget: Option<(Instant, usize)>,
}

impl Read for Bounded {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let Some((deadline, left)) = self.budget.as_mut() else {
            return self.s.read(buf);
        };
        if *left == 0 {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "handshake too large",
            ));
        }
        let n = buf.len().min(*left);
        loop {
            if Instant::now() >= *deadline {
                return Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    "handshake too slow",
                ));
            }
            match self.s.read(&mut buf[..n]) {
                Ok(k) => {
                    *left -= k;
                    return Ok(k);
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                    ) => {}
                Err(e) => return Err(e),
            }
        }
    }
}

impl Write for Bounded {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.s.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.s.flush()
    }
}

fn serve(stream: TcpStream, shared: &Shared, over: &AtomicBool) {
    let refused = || {
        shared.counts.refused.fetch_add(1, Ordering::Relaxed);
    };
    // Accepted sockets may inherit the listener's non-blocking mode.
    if stream.set_nonblocking(false).is_err()
        || stream
            .set_read_timeout(Some(Duration::from_millis(500)))
            .is_err()
        || stream
            .set_write_timeout(Some(Duration::from_secs(1)))
            .is_err()
    {
        return refused();
    }
    let _ = stream.set_nodelay(true);
    let bounded = Bounded {
        s: stream,
        budget: Some((Instant::now() + HANDSHAKE_TIME, HANDSHAKE_BYTES)),
    };
    let mut chosen = "";
    let mut slot = None;
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_CLIENT_MESSAGE))
        .max_frame_size(Some(MAX_CLIENT_MESSAGE))
        .max_write_buffer_size(MAX_BACKLOG);
    let callback =
        |req: &Request, mut resp: Response| -> std::result::Result<Response, ErrorResponse> {
            let verdict = shared.access.admit(req).and_then(|p| {
                // Only an admitted viewer takes a slot, and only now.
                slot = Slot::take(&shared.watching);
                match slot {
                    Some(_) => Ok(p),
                    None => Err((
                        StatusCode::SERVICE_UNAVAILABLE,
                        format!("{MAX_CLIENTS} viewers are watching already"),
                    )),
                }
            });
            match verdict {
                Ok(p) => {
                    chosen = p;
                    resp.headers_mut()
                        .insert("sec-websocket-protocol", p.parse().expect("a header value"));
                    Ok(resp)
                }
                Err((status, why)) => {
                    let mut r = ErrorResponse::new(Some(why));
                    *r.status_mut() = status;
                    Err(r)
                }
            }
        };
    let handshake = tungstenite::accept_hdr_with_config(bounded, callback, Some(config));
    over.store(true, Ordering::Relaxed);
    let mut ws = match handshake {
        Ok(ws) => ws,
        Err(_) => return refused(),
    };
    let _slot = slot;
    ws.get_mut().budget = None;
    if ws.get_mut().s.set_read_timeout(Some(POLL)).is_err() {
        return;
    }
    let (tx, rx) = sync_channel::<Out>(QUEUE);
    if let Ok(mut v) = shared.viewers.lock() {
        v.push(tx);
    }
    let _ = session(&mut ws, chosen, shared, &rx);
    let _ = ws.close(None);
    let _ = ws.flush();
}

/// A viewer's connection after the handshake: introduce, advertise, then
/// answer its requests and forward its subscriptions' messages.
fn session(
    ws: &mut WebSocket<Bounded>,
    subprotocol: &str,
    shared: &Shared,
    rx: &Receiver<Out>,
) -> tungstenite::Result<()> {
    ws.send(Message::text(shared.info.clone()))?;
    ws.send(Message::text(advertise(&shared.channels, subprotocol)))?;
    // (subscription id, channel index)
    let mut subs: Vec<(u32, u32)> = Vec::new();
    while !shared.stop.load(Ordering::Relaxed) {
        match ws.read() {
            Ok(Message::Text(t)) => {
                if let Some(reply) = request(&t, &mut subs, shared.channels.len()) {
                    ws.send(Message::text(reply))?;
                }
            }
            Ok(Message::Binary(_)) => {
                ws.send(Message::text(status(2, "client publishing is not served")))?;
            }
            Ok(Message::Close(_)) => return Ok(()),
            Ok(_) => {}
            Err(e) if idle(&e) => {}
            Err(e) => return Err(e),
        }
        let mut wrote = false;
        while let Ok((channel, ns, data)) = rx.try_recv() {
            for &(sub, _) in subs.iter().filter(|(_, c)| *c == channel) {
                // Message data: opcode 1, subscription, log time, payload.
                let mut frame = Vec::with_capacity(13 + data.len());
                frame.push(1u8);
                frame.extend_from_slice(&sub.to_le_bytes());
                frame.extend_from_slice(&ns.to_le_bytes());
                frame.extend_from_slice(&data);
                match ws.write(Message::binary(frame)) {
                    Ok(()) => wrote = true,
                    // Queued: the next flush sends it.
                    Err(e) if idle(&e) => wrote = true,
                    Err(e) => return Err(e),
                }
            }
        }
        if wrote {
            match ws.flush() {
                Err(e) if !idle(&e) => return Err(e),
                _ => {}
            }
        }
    }
    Ok(())
}

/// Whether an error only says the socket had nothing for now (its short
/// timeout), not that the connection broke.
fn idle(e: &tungstenite::Error) -> bool {
    matches!(e, tungstenite::Error::Io(e)
        if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut))
}

fn advertise(channels: &[Channel], subprotocol: &str) -> String {
    let table = subprotocol == SUBPROTOCOLS[0];
    let chans: Vec<serde_json::Value> = channels
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let id = i as u64 + 1;
            if table {
                serde_json::json!({"id": id, "topic": c.topic, "encoding": c.encoding, "schemaId": id})
            } else {
                serde_json::json!({
                    "id": id,
                    "topic": c.topic,
                    "encoding": c.encoding,
                    "schemaName": c.schema_name,
                    "schemaEncoding": c.schema_encoding,
                    "schema": c.schema,
                })
            }
        })
        .collect();
    if table {
        let schemas: Vec<serde_json::Value> = channels
            .iter()
            .enumerate()
            .map(|(i, c)| {
                serde_json::json!({
                    "id": i as u64 + 1,
                    "name": c.schema_name,
                    "encoding": c.schema_encoding,
                    "data": c.schema,
                })
            })
            .collect();
        serde_json::json!({"op": "advertise", "schemas": schemas, "channels": chans}).to_string()
    } else {
        serde_json::json!({"op": "advertise", "channels": chans}).to_string()
    }
}

fn status(level: u8, message: &str) -> String {
    serde_json::json!({"op": "status", "level": level, "message": message}).to_string()
}

/// Applies one client request; the status to send back, if any.
fn request(text: &str, subs: &mut Vec<(u32, u32)>, channels: usize) -> Option<String> {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else {
        return Some(status(2, "a client message is a JSON object"));
    };
    let id32 = |x: &serde_json::Value| x.as_u64().and_then(|n| u32::try_from(n).ok());
    match v["op"].as_str() {
        Some("subscribe") => {
            let Some(list) = v["subscriptions"].as_array() else {
                return Some(status(2, "subscribe: `subscriptions` is a list"));
            };
            let mut problems = Vec::new();
            for s in list {
                let (Some(id), Some(ch)) = (id32(&s["id"]), id32(&s["channelId"])) else {
                    problems.push("a subscription needs integer `id` and `channelId`".to_owned());
                    continue;
                };
                if ch == 0 || ch as usize > channels {
                    problems.push(format!("channel {ch} is not advertised"));
                } else if subs.iter().any(|(i, _)| *i == id) {
                    problems.push(format!("subscription {id} already exists"));
                } else if subs.len() >= MAX_SUBSCRIPTIONS {
                    problems.push(format!("at most {MAX_SUBSCRIPTIONS} subscriptions"));
                } else {
                    subs.push((id, ch - 1));
                }
            }
            (!problems.is_empty())
                .then(|| status(1, &format!("subscribe: {}", problems.join("; "))))
        }
        Some("unsubscribe") => {
            let Some(list) = v["subscriptionIds"].as_array() else {
                return Some(status(2, "unsubscribe: `subscriptionIds` is a list"));
            };
            for id in list.iter().filter_map(id32) {
                subs.retain(|(i, _)| *i != id);
            }
            None
        }
        Some(op) => Some(status(1, &format!("`{}` is not served", quote(op)))),
        None => Some(status(2, "a client message needs a string `op`")),
    }
}
