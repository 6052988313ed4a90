//! Who may watch a live view: the handshake's verdict on a browser's
//! Origin, the viewer's token and the subprotocol it offers.
//!
//! - **Origin.** A browser page says where it comes from; one from elsewhere
//!   could otherwise read the session through the operator's browser. A
//!   request with an `Origin` header is admitted only from a page on this
//!   machine (`http(s)://localhost`, `127.0.0.0/8` or `[::1]`, any port),
//!   `file://`, `https://app.foxglove.dev`, or an origin the operator
//!   allows; `null` (a sandboxed frame, from any site) is refused. Programs
//!   that send no `Origin` are not browsers and are let through to the
//!   token check. Refused: HTTP 403.
//! - **Token.** When one is set, the client must give it, as the query
//!   parameter `token` (`ws://host:port/?token=…`, which the Foxglove app's
//!   URL field takes) or as `Authorization: Bearer …`. Missing or wrong:
//!   HTTP 401. Compared by digest, so the time taken tells nothing of it.
//!   The token is never logged, recorded nor sent.
//!

use sha2::{Digest as _, Sha256};
use tungstenite::handshake::server::Request;
use tungstenite::http::StatusCode;

use crate::error::{Error, Result};

/// The subprotocols served, in the order of preference.
pub const SUBPROTOCOLS: [&str; 3] = [
    "foxglove.sdk.v1.1",
    "foxglove.sdk.v1",
    "foxglove.websocket.v1",
];

/// Origins admitted besides pages on this machine.
pub const DEFAULT_ORIGINS: [&str; 2] = ["https://app.foxglove.dev", "file://"];

/// A shared secret a viewer must present. Not `PartialEq`: a derived `==`
/// returns at the first differing byte; `Token::matches` does not.
#[derive(Clone)]
pub struct Token(String);

impl Token {
    /// A token: 16 to 256 characters a URL carries as they are (letters,
    /// digits, `-._~`).
    pub fn new(s: &str) -> Result<Token> {
        let ok = (16..=256).contains(&s.len())
            && s.bytes()
                .all(|b| b.is_ascii_alphanumeric() || b"-._~".contains(&b));
        if !ok {
            return Err(Error::Usage(
                "a live-view token is 16 to 256 characters among letters, digits and -._~".into(),
            ));
        }
        Ok(Token(s.to_owned()))
    }

    fn matches(&self, given: &str) -> bool {
        let (a, b) = (
            Sha256::digest(self.0.as_bytes()),
            Sha256::digest(given.as_bytes()),
        );
        a.iter()
            .zip(b.iter())
            .fold(0u8, |acc, (x, y)| acc | (x ^ y))
            == 0
    }
}

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Token(…)")
    }
}

/// Who may watch.
#[derive(Debug, Clone, Default)]
pub struct Access {
    /// Required of every viewer when set.
    pub token: Option<Token>,
    /// Origins admitted besides this machine's pages and [`DEFAULT_ORIGINS`]
    /// (`scheme://host[:port]`, compared without regard to case).
    pub origins: Vec<String>,
}

impl Access {
    /// Whether a page from `origin` may connect.
    pub fn origin_allowed(&self, origin: &str) -> bool {
        let o = origin.trim();
        if DEFAULT_ORIGINS
            .iter()
            .copied()
            .chain(self.origins.iter().map(String::as_str))
            .any(|a| a.eq_ignore_ascii_case(o))
        {
            return true;
        }
        let Some(rest) = o
            .strip_prefix("http://")
            .or_else(|| o.strip_prefix("https://"))
        else {
            return false;
        };
        let host = if let Some(v6) = rest.strip_prefix('[') {
            match v6.split_once(']') {
                Some((h, port))
                    if port.is_empty() || port.strip_prefix(':').is_some_and(is_port) =>
                {
                    h
                }
                _ => return false,
            }
        } else {
            match rest.split_once(':') {
                Some((h, port)) if is_port(port) => h,
                Some(_) => return false,
                None => rest,
            }
        };
        host.eq_ignore_ascii_case("localhost")
            || host
                .parse::<std::net::IpAddr>()
                .is_ok_and(|ip| ip.is_loopback())
    }

    /// The handshake's verdict: the subprotocol, or the refusal.
    pub(super) fn admit(
        &self,
        req: &Request,
    ) -> std::result::Result<&'static str, (StatusCode, String)> {
        let headers = req.headers();
        if let Some(origin) = headers.get("origin") {
            let o = origin.to_str().unwrap_or("");
            if !self.origin_allowed(o) {
                return Err((
                    StatusCode::FORBIDDEN,
                    format!("origin `{}` is not allowed", quote(o)),
                ));
            }
        }
        if let Some(t) = &self.token {
            let query = req.uri().query().unwrap_or("");
            let from_query = query
                .split('&')
                .filter_map(|kv| kv.strip_prefix("token="))
                .next_back();
            let from_header = headers
                .get("authorization")
                .and_then(|v| v.to_str().ok())
                .and_then(|v| v.strip_prefix("Bearer "));
            let given = from_query.or(from_header).unwrap_or("");
            if !t.matches(given.trim()) {
                return Err((
                    StatusCode::UNAUTHORIZED,
                    "a token is required (ws://host:port/?token=…)".into(),
                ));
            }
        }
        let offered: Vec<&str> = headers
            .get_all("sec-websocket-protocol")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(','))
            .map(str::trim)
            .collect();
        SUBPROTOCOLS
            .iter()
            .find(|p| offered.contains(p))
            .copied()
            .ok_or_else(|| {
                (
                    StatusCode::BAD_REQUEST,
                    format!(
                        "no subprotocol served was offered; served: {}",
                        SUBPROTOCOLS.join(", ")
                    ),
                )
            })
    }
}

/// A client's text, short and on one line, for a reply.
pub(super) fn quote(s: &str) -> String {
    s.chars()
        .take(80)
        .collect::<String>()
        .escape_debug()
        .to_string()
}

fn is_port(s: &str) -> bool {
    !s.is_empty() && s.len() <= 5 && s.bytes().all(|b| b.is_ascii_digit())
}
