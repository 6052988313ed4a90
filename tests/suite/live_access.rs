//! The live view's server on its own: subprotocols, Origin, token, and what
//! a hostile viewer can and cannot do. (`live_view.rs` watches real
//! sessions.)

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

use exobench::foxglove::server::{
    Access, Channel, Server, MAX_CLIENTS, MAX_PENDING, MAX_PENDING_PER_SOURCE,
};
use exobench::foxglove::Token;

const TOKEN: &str = "s3cret-token_of.the~lab";

fn channels() -> Vec<Channel> {
    ["/a", "/b"]
        .iter()
        .map(|t| Channel {
            topic: t.to_string(),
            encoding: "json",
            schema_name: format!("test{t}"),
            schema_encoding: "jsonschema",
            schema: r#"{"type":"object"}"#.into(),
        })
        .collect()
}

fn server(access: Access) -> Server {
    Server::bind("127.0.0.1:0".parse().unwrap(), "test", channels(), access).unwrap()
}

type Ws = WebSocket<MaybeTlsStream<TcpStream>>;

/// Connects with these headers: the socket and the subprotocol chosen, or
/// the HTTP status and body of the refusal.
fn connect(
    addr: SocketAddr,
    path: &str,
    headers: &[(&str, &str)],
) -> Result<(Ws, String), (u16, String)> {
    let mut req = format!("ws://{addr}{path}").into_client_request().unwrap();
    for (k, v) in headers {
        req.headers_mut().append(
            tungstenite::http::HeaderName::from_bytes(k.as_bytes()).unwrap(),
            v.parse().unwrap(),
        );
    }
    match tungstenite::connect(req) {
        Ok((mut ws, resp)) => {
            if let MaybeTlsStream::Plain(s) = ws.get_mut() {
                s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
            }
            let p = resp
                .headers()
                .get("sec-websocket-protocol")
                .map(|v| v.to_str().unwrap().to_owned())
                .unwrap_or_default();
            Ok((ws, p))
        }
        Err(tungstenite::Error::Http(r)) => Err((
            r.status().as_u16(),
            String::from_utf8_lossy(r.body().as_deref().unwrap_or(&[])).into_owned(),
        )),
        Err(e) => panic!("{e}"),
    }
}

const V1: (&str, &str) = ("Sec-WebSocket-Protocol", "foxglove.websocket.v1");

fn text(ws: &mut Ws) -> serde_json::Value {
    loop {
        match ws.read().unwrap() {
            Message::Text(t) => return serde_json::from_str(&t).unwrap(),
            Message::Ping(_) | Message::Pong(_) => continue,
            other => panic!("expected text, got {other:?}"),
        }
    }
}

#[test]
fn each_subprotocol_family_is_served_and_others_are_refused_by_name() {
    let s = server(Access::default());
    for (offered, chosen) in [
        ("foxglove.websocket.v1", "foxglove.websocket.v1"),
        ("foxglove.sdk.v1", "foxglove.sdk.v1"),
        ("foxglove.sdk.v1.1", "foxglove.sdk.v1.1"),
        // The newest the client offers, in any order.
        ("foxglove.websocket.v1, foxglove.sdk.v1", "foxglove.sdk.v1"),
    ] {
        let (mut ws, p) = connect(s.addr(), "/", &[("Sec-WebSocket-Protocol", offered)]).unwrap();
        assert_eq!(p, chosen, "offered {offered}");
        let info = text(&mut ws);
        assert_eq!(info["op"], "serverInfo");
        assert_eq!(info["name"], "test");
        let adv = text(&mut ws);
        assert_eq!(adv["op"], "advertise");
        let ch = adv["channels"].as_array().unwrap();
        assert_eq!(ch.len(), 2);
        assert_eq!(ch[0]["topic"], "/a");
        if chosen == "foxglove.sdk.v1.1" {
            // A schema table, and channels that point into it.
            let schemas = adv["schemas"].as_array().unwrap();
            let sid = &ch[1]["schemaId"];
            let sch = schemas.iter().find(|x| &x["id"] == sid).unwrap();
            assert_eq!(sch["name"], "test/b");
            assert_eq!(sch["encoding"], "jsonschema");
            assert!(ch[1].get("schema").is_none());
        } else {
            assert_eq!(ch[1]["schemaName"], "test/b");
            assert_eq!(ch[1]["schema"], r#"{"type":"object"}"#);
            assert_eq!(ch[1]["schemaEncoding"], "jsonschema");
        }
    }
    // Nothing served offered: 400, naming what is.
    for offered in [
        "foxglove.sdk.v2",
        "foxglove.sdk.v1.10",
        "foxglove.websocket",
    ] {
        let (code, body) =
            connect(s.addr(), "/", &[("Sec-WebSocket-Protocol", offered)]).unwrap_err();
        assert_eq!(code, 400, "{offered}");
        assert!(body.contains("foxglove.websocket.v1"), "{body}");
    }
    let (code, _) = connect(s.addr(), "/", &[]).unwrap_err();
    assert_eq!(code, 400);
}

#[test]
fn a_page_from_another_site_is_refused_and_this_machine_s_pages_are_not() {
    let s = server(Access {
        token: None,
        origins: vec!["https://viewer.lab.example".into()],
    });
    for bad in [
        "https://evil.example",
        "http://localhost.evil.example",
        "http://127.0.0.1.evil.example:80",
        "null",
        "https://app.foxglove.dev.evil.example",
        "http://[::1].evil",
        "http://localhost:80x",
    ] {
        let (code, body) = connect(s.addr(), "/", &[V1, ("Origin", bad)]).unwrap_err();
        assert_eq!(code, 403, "{bad}");
        assert!(body.contains("not allowed"), "{body}");
    }
    for good in [
        "http://localhost:5173",
        "http://127.0.0.1",
        "https://127.0.0.2:8443",
        "http://[::1]:3000",
        "https://app.foxglove.dev",
        "file://",
        "https://viewer.lab.example",
        "HTTPS://VIEWER.LAB.EXAMPLE",
    ] {
        connect(s.addr(), "/", &[V1, ("Origin", good)]).unwrap_or_else(|e| panic!("{good}: {e:?}"));
    }
    // Programs are not browsers and send none.
    connect(s.addr(), "/", &[V1]).unwrap();
    assert_eq!(s.refused(), 7);
}

#[test]
fn with_a_token_set_only_viewers_that_present_it_are_admitted() {
    let s = server(Access {
        token: Some(Token::new(TOKEN).unwrap()),
        origins: vec![],
    });
    let a = s.addr();
    let wrong = format!("{TOKEN}x");
    for (path, headers) in [
        ("/".to_owned(), vec![V1]),
        (format!("/?token={wrong}"), vec![V1]),
        ("/?token=".to_owned(), vec![V1]),
        (format!("/?token={}", &TOKEN[..TOKEN.len() - 1]), vec![V1]),
        (
            "/".to_owned(),
            vec![V1, ("Authorization", "Bearer nope-nope-nope-nope")],
        ),
    ] {
        let (code, body) = connect(a, &path, &headers).unwrap_err();
        assert_eq!(code, 401, "{path} {headers:?}");
        assert!(!body.contains(TOKEN), "{body}");
    }
    let bearer = format!("Bearer {TOKEN}");
    for (path, headers) in [
        (format!("/?token={TOKEN}"), vec![V1]),
        (format!("/?x=1&token={TOKEN}"), vec![V1]),
        ("/".to_owned(), vec![V1, ("Authorization", bearer.as_str())]),
    ] {
        let (mut ws, _) = connect(a, &path, &headers).unwrap();
        let info = text(&mut ws);
        assert!(!info.to_string().contains(TOKEN), "{info}");
    }
    // A browser page from elsewhere is refused even with the token.
    let (code, _) = connect(
        a,
        &format!("/?token={TOKEN}"),
        &[V1, ("Origin", "https://evil.example")],
    )
    .unwrap_err();
    assert_eq!(code, 403);
    assert_eq!(format!("{:?}", Token::new(TOKEN).unwrap()), "Token(…)");
    for weak in [
        "short",
        "has space in it, long enough",
        "ünïcode-ünïcode-ünïcode",
    ] {
        assert!(Token::new(weak).is_err(), "{weak}");
    }
}

/// Reads binary messages until `n` arrive: (subscription, log time, payload).
fn messages(ws: &mut Ws, n: usize) -> Vec<(u32, u64, Vec<u8>)> {
    let mut got = Vec::new();
    while got.len() < n {
        if let Message::Binary(b) = ws.read().unwrap() {
            assert_eq!(b[0], 1, "message data");
            got.push((
                u32::from_le_bytes(b[1..5].try_into().unwrap()),
                u64::from_le_bytes(b[5..13].try_into().unwrap()),
                b[13..].to_vec(),
            ));
        }
    }
    got
}

#[test]
fn a_viewer_gets_what_it_subscribed_to_and_bad_requests_get_a_status() {
    let s = server(Access::default());
    let (mut ws, _) = connect(s.addr(), "/", &[V1]).unwrap();
    text(&mut ws);
    text(&mut ws);
    let send = |ws: &mut Ws, v: serde_json::Value| ws.send(Message::text(v.to_string())).unwrap();
    send(
        &mut ws,
        serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": 2}]}),
    );
    // Bad requests: each answered with a status, the connection stays.
    ws.send(Message::text("not json")).unwrap();
    assert_eq!(text(&mut ws)["level"], 2);
    send(
        &mut ws,
        serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 8, "channelId": 99}, {"id": 7, "channelId": 1}, {"id": -1}]}),
    );
    let st = text(&mut ws);
    assert_eq!(st["op"], "status");
    let m = st["message"].as_str().unwrap();
    assert!(
        m.contains("channel 99 is not advertised") && m.contains("subscription 7 already exists"),
        "{m}"
    );
    send(
        &mut ws,
        serde_json::json!({"op": "setParameters\n\u{1b}[2J", "parameters": []}),
    );
    let st = text(&mut ws);
    assert_eq!(st["level"], 1);
    assert!(!st["message"].as_str().unwrap().contains('\n'), "{st}");
    ws.send(Message::binary(vec![1u8, 0, 0, 0, 0])).unwrap();
    assert!(text(&mut ws)["message"]
        .as_str()
        .unwrap()
        .contains("not served"));
    // Only channel 2 (index 1) reaches it, under its subscription id.
    let start = Instant::now();
    let mut got = Vec::new();
    while got.is_empty() {
        assert!(start.elapsed() < Duration::from_secs(5));
        s.publish(0, 1, b"{\"a\":1}");
        s.publish(1, 2, b"{\"b\":2}");
        std::thread::sleep(Duration::from_millis(20));
        if let MaybeTlsStream::Plain(t) = ws.get_mut() {
            t.set_read_timeout(Some(Duration::from_millis(100)))
                .unwrap();
        }
        match ws.read() {
            Ok(Message::Binary(b)) => got.push(b),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) => panic!("{e}"),
        }
    }
    assert_eq!(u32::from_le_bytes(got[0][1..5].try_into().unwrap()), 7);
    assert_eq!(u64::from_le_bytes(got[0][5..13].try_into().unwrap()), 2);
    assert_eq!(&got[0][13..], b"{\"b\":2}");
    if let MaybeTlsStream::Plain(t) = ws.get_mut() {
        t.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    }
    // After unsubscribing, nothing more; a new subscription to channel 1 gets /a.
    send(
        &mut ws,
        serde_json::json!({"op": "unsubscribe", "subscriptionIds": [7]}),
    );
    send(
        &mut ws,
        serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 9, "channelId": 1}]}),
    );
    std::thread::sleep(Duration::from_millis(100));
    // Drain what was queued before the unsubscribe arrived.
    for _ in 0..50 {
        s.publish(0, 3, b"{\"a\":3}");
    }
    let late = messages(&mut ws, 40);
    let after: Vec<_> = late.iter().skip_while(|m| m.0 == 7).collect();
    assert!(
        after.iter().all(|m| m.0 == 9 && m.2 == b"{\"a\":3}"),
        "{after:?}"
    );
}

/// A connection from `source` (an address of this machine's loopback) that
/// starts a request and never finishes it.
fn idle_from(source: [u8; 4], to: SocketAddr) -> TcpStream {
    use socket2::{Domain, Socket, Type};
    let s = Socket::new(Domain::IPV4, Type::STREAM, None).unwrap();
    s.bind(&SocketAddr::from((source, 0)).into()).unwrap();
    s.connect(&to.into()).unwrap();
    let mut t: TcpStream = s.into();
    t.write_all(b"GET / HT").unwrap();
    t
}

/// Whether the server closed `t` within `wait`.
fn closed_within(t: &mut TcpStream, wait: Duration) -> bool {
    t.set_read_timeout(Some(wait)).unwrap();
    let mut buf = [0u8; 256];
    loop {
        match t.read(&mut buf) {
            Ok(0) => return true,
            Ok(_) => continue,
            Err(e) => {
                return !matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                )
            }
        }
    }
}

#[test]
fn hostile_handshakes_are_bounded_and_hold_no_one_else_out() {
    let s = server(Access::default());
    let a = s.addr();
    // Endless headers: cut at 16 KiB.
    let mut big = TcpStream::connect(a).unwrap();
    big.write_all(b"GET / HTTP/1.1\r\nHost: x\r\n").unwrap();
    let line = format!("X-Filler: {}\r\n", "a".repeat(1000));
    let mut cut = false;
    for _ in 0..64 {
        if big.write_all(line.as_bytes()).is_err() {
            cut = true;
            break;
        }
    }
    let closed = cut || closed_within(&mut big, Duration::from_secs(3));
    assert!(closed, "an endless request was read on");
    // One source's waiting connections are capped: each one past the cap
    // closes its oldest at once, not at the deadline.
    let mut mine: Vec<TcpStream> = (0..MAX_PENDING_PER_SOURCE + 6)
        .map(|_| idle_from([127, 0, 0, 2], a))
        .collect();
    // Counted as evictions well before the 2 s handshake deadline could
    // close any (on a loaded machine the server takes a moment to accept).
    let opened = Instant::now();
    while s.evicted() < 6 && opened.elapsed() < Duration::from_millis(1500) {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(s.evicted() >= 6, "{} evicted", s.evicted());
    let cut_early = mine
        .iter_mut()
        .take(6)
        .map(|t| closed_within(t, Duration::from_millis(500)))
        .filter(|&c| c)
        .count();
    assert_eq!(cut_early, 6, "the oldest over the cap are closed at once");
    // The rest, within the handshake's 2 s.
    let start = Instant::now();
    for t in mine.iter_mut().skip(6) {
        assert!(closed_within(t, Duration::from_secs(4)));
    }
    assert!(start.elapsed() < Duration::from_secs(4));
    // Viewers that finished their handshake are capped at MAX_CLIENTS; one
    // more is turned away at once, with 503.
    let viewers: Vec<Ws> = (0..MAX_CLIENTS)
        .map(|_| {
            let (mut ws, _) = connect(a, "/", &[V1]).unwrap();
            assert_eq!(text(&mut ws)["op"], "serverInfo");
            ws
        })
        .collect();
    let (code, body) = connect(a, "/", &[V1]).unwrap_err();
    assert_eq!(code, 503, "{body}");
    drop(viewers);
    std::thread::sleep(Duration::from_millis(200));
    connect(a, "/", &[V1]).unwrap();
    s.stop();
}

#[test]
fn the_operator_gets_in_while_any_number_of_strangers_wait_in_their_handshake() {
    let s = server(Access {
        token: Some(Token::new(TOKEN).unwrap()),
        origins: vec![],
    });
    let a = s.addr();
    // Strangers from 40 addresses keep 8 idle connections each open and
    // renew them as they are closed: far more than every cap.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flood = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut held: Vec<TcpStream> = Vec::new();
            let mut opened = 0usize;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                for k in 0..40u8 {
                    held.push(idle_from([127, 0, 1, 2 + k], a));
                    opened += 1;
                }
                if held.len() > 40 * 8 {
                    held.drain(..40);
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            opened
        })
    };
    std::thread::sleep(Duration::from_millis(300));
    let auth = format!("/?token={TOKEN}");
    let mut viewers = Vec::new();
    for _ in 0..10 {
        // Up to MAX_CLIENTS at once: the earlier ones leave.
        if viewers.len() == MAX_CLIENTS {
            viewers.remove(0);
            std::thread::sleep(Duration::from_millis(50));
        }
        let (mut ws, _) = connect(a, &auth, &[V1]).expect("the operator is admitted");
        assert_eq!(text(&mut ws)["op"], "serverInfo");
        viewers.push(ws);
        std::thread::sleep(Duration::from_millis(100));
    }
    // A stranger that finishes its handshake without the token is refused.
    assert_eq!(connect(a, "/", &[V1]).unwrap_err().0, 401);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let opened = flood.join().unwrap();
    // Each address renews faster than the 2 s deadline, so what made room
    // was eviction: far more than the caps could hold were closed early.
    eprintln!(
        "{opened} idle connections opened, {} closed early",
        s.evicted()
    );
    assert!(opened >= 200, "{opened}");
    // All but those still waiting (at most MAX_PENDING) and a few the
    // accept loop had not reached yet.
    assert!(
        s.evicted() as usize + MAX_PENDING + 100 >= opened,
        "{opened} opened, {} evicted",
        s.evicted()
    );
    s.stop();
}

#[test]
fn stopping_the_server_closes_its_viewers_and_frees_the_port() {
    let s = server(Access::default());
    let a = s.addr();
    let (mut ws, _) = connect(a, "/", &[V1]).unwrap();
    text(&mut ws);
    text(&mut ws);
    let start = Instant::now();
    s.stop();
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "{:?}",
        start.elapsed()
    );
    // The viewer learns the end.
    loop {
        match ws.read() {
            Ok(Message::Close(_)) | Err(_) => break,
            Ok(_) => {}
        }
    }
    assert!(TcpStream::connect(a).is_err(), "still listening");
}
