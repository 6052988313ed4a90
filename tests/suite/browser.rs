//! A headless Chromium driven over the DevTools protocol (one WebSocket,
//! JSON messages), for the tests that open exobench's pages in a real
//! browser. Without Chromium, [`Browser::launch`] says so and gives none.

use std::io::ErrorKind;
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

use super::common::{tmp, TempDir};

/// The browser binary: `EXOBENCH_CHROMIUM`, else Debian's and the usual names.
fn binary() -> Option<PathBuf> {
    let named = std::env::var_os("EXOBENCH_CHROMIUM").map(PathBuf::from);
    named
        .into_iter()
        .chain(
            [
                "/usr/bin/chromium",
                "/usr/bin/chromium-browser",
                "/usr/bin/google-chrome",
            ]
            .map(PathBuf::from),
        )
        .find(|p| p.is_file())
}

/// One page of a headless Chromium.
pub struct Browser {
    child: Child,
    ws: WebSocket<MaybeTlsStream<TcpStream>>,
    session: String,
    next: u64,
    /// Every event received, in order.
    pub events: Vec<Value>,
    _profile: TempDir,
}

impl Browser {
    /// A fresh browser with an empty profile and no network services of its
    /// own, or `None` (with a message) where Chromium is absent or does not
    /// start.
    pub fn launch() -> Option<Browser> {
        let Some(bin) = binary() else {
            super::skip::skip(
                "Chromium (or EXOBENCH_CHROMIUM naming one)",
                "apt-get install chromium",
            );
            return None;
        };
        let profile = tmp();
        let child = Command::new(&bin)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--disable-extensions",
                "--hide-scrollbars",
                "--window-size=1280,1600",
                "--remote-debugging-port=0",
            ])
            .arg(format!("--user-data-dir={}", profile.path().display()))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn();
        let mut child = match child {
            Ok(c) => c,
            Err(e) => {
                super::skip::skip(
                    &format!("a Chromium that starts ({}: {e})", bin.display()),
                    "apt-get install chromium",
                );
                return None;
            }
        };
        // Chromium writes its port and the browser's WebSocket path here.
        let port_file = profile.path().join("DevToolsActivePort");
        let t0 = Instant::now();
        let endpoint = loop {
            if let Ok(text) = std::fs::read_to_string(&port_file) {
                let mut lines = text.lines();
                if let (Some(port), Some(path)) = (lines.next(), lines.next()) {
                    break format!("ws://127.0.0.1:{port}{path}");
                }
            }
            if t0.elapsed() > Duration::from_secs(30) || child.try_wait().ok().flatten().is_some() {
                let _ = child.kill();
                super::skip::skip(
                    &format!("a Chromium with DevTools ({} started none)", bin.display()),
                    "apt-get install chromium",
                );
                return None;
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        let (ws, _) = tungstenite::connect(endpoint.as_str()).expect("DevTools WebSocket");
        if let MaybeTlsStream::Plain(s) = ws.get_ref() {
            s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
        }
        let mut b = Browser {
            child,
            ws,
            session: String::new(),
            next: 0,
            events: Vec::new(),
            _profile: profile,
        };
        let target = b.call("Target.createTarget", json!({"url": "about:blank"}), false);
        let id = target["targetId"].as_str().expect("a target").to_owned();
        let attached = b.call(
            "Target.attachToTarget",
            json!({"targetId": id, "flatten": true}),
            false,
        );
        b.session = attached["sessionId"]
            .as_str()
            .expect("a session")
            .to_owned();
        for domain in ["Page.enable", "Network.enable", "Runtime.enable"] {
            b.command(domain, json!({}));
        }
        Some(b)
    }

    /// Sends `method` (to the page's session when `paged`) and waits for
    /// its result, keeping the events that come before it.
    fn call(&mut self, method: &str, params: Value, paged: bool) -> Value {
        self.next += 1;
        let id = self.next;
        let mut msg = json!({"id": id, "method": method, "params": params});
        if paged {
            msg["sessionId"] = json!(self.session);
        }
        self.ws
            .send(Message::text(msg.to_string()))
            .expect("DevTools send");
        loop {
            let v = self.receive();
            if v["id"].as_u64() == Some(id) {
                assert!(v.get("error").is_none(), "{method}: {v}");
                return v["result"].clone();
            }
            self.events.push(v);
        }
    }

    fn receive(&mut self) -> Value {
        loop {
            match self.ws.read() {
                Ok(Message::Text(t)) => return serde_json::from_str(t.as_str()).expect("JSON"),
                Ok(_) => continue,
                Err(tungstenite::Error::Io(e)) if e.kind() == ErrorKind::WouldBlock => {
                    panic!("the browser did not answer in 60 s")
                }
                Err(e) => panic!("DevTools: {e}"),
            }
        }
    }

    /// A command to the page.
    pub fn command(&mut self, method: &str, params: Value) -> Value {
        self.call(method, params, true)
    }

    /// Opens `path` and waits for its load event.
    pub fn open(&mut self, path: &Path) {
        let url = format!("file://{}", path.display());
        let seen = self.events.len();
        self.command("Page.navigate", json!({"url": url}));
        let loaded = |e: &Value| e["method"] == "Page.loadEventFired";
        if self.events[seen..].iter().any(loaded) {
            return;
        }
        loop {
            let v = self.receive();
            let done = loaded(&v);
            self.events.push(v);
            if done {
                return;
            }
        }
    }

    /// The value of a JavaScript expression in the page.
    pub fn eval(&mut self, js: &str) -> Value {
        let r = self.command(
            "Runtime.evaluate",
            json!({"expression": js, "returnByValue": true}),
        );
        assert!(r.get("exceptionDetails").is_none(), "{js}: {r}");
        r["result"]["value"].clone()
    }

    /// A PNG of the page as it shows.
    pub fn screenshot(&mut self) -> Vec<u8> {
        use base64::Engine as _;
        let r = self.command("Page.captureScreenshot", json!({"format": "png"}));
        base64::engine::general_purpose::STANDARD
            .decode(r["data"].as_str().expect("image data"))
            .expect("base64")
    }

    /// Asserts that every text of the open SVG lies inside it and clear of
    /// every other (glyph boxes of neighbouring lines may touch by a
    /// pixel); `what` names it in the failure.
    pub fn assert_texts_apart(&mut self, what: &str) {
        let got = self.eval(
            "(() => { const r = document.documentElement.getBoundingClientRect(); \
             return [r.width, r.height, Array.from(document.querySelectorAll('text')) \
               .filter(t => t.textContent.trim()) \
               .map(t => { const b = t.getBoundingClientRect(); \
                 return [b.left, b.top, b.right, b.bottom, t.textContent.trim()]; })]; })()",
        );
        let (w, h) = (got[0].as_f64().unwrap(), got[1].as_f64().unwrap());
        let boxes: Vec<(f64, f64, f64, f64, String)> = got[2]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| {
                let n = |i: usize| b[i].as_f64().unwrap();
                (n(0), n(1), n(2), n(3), b[4].as_str().unwrap().to_owned())
            })
            .collect();
        assert!(boxes.len() > 8, "{what}: {} texts", boxes.len());
        for (l, t, r, bt, text) in &boxes {
            assert!(
                *l >= -1.0 && *t >= -1.0 && *r <= w + 1.0 && *bt <= h + 1.0,
                "{what}: `{text}` at ({l}, {t})–({r}, {bt}) is outside {w} × {h}"
            );
        }
        for (i, a) in boxes.iter().enumerate() {
            for b in &boxes[i + 1..] {
                let dx = a.2.min(b.2) - a.0.max(b.0);
                let dy = a.3.min(b.3) - a.1.max(b.1);
                assert!(
                    dx <= 1.0 || dy <= 1.0,
                    "{what}: `{}` and `{}` overlap",
                    a.4,
                    b.4
                );
            }
        }
    }

    /// Every URL the page asked for since it was launched.
    pub fn requests(&self) -> Vec<String> {
        self.events
            .iter()
            .filter(|e| e["method"] == "Network.requestWillBeSent")
            .filter_map(|e| e["params"]["request"]["url"].as_str().map(str::to_owned))
            .collect()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
