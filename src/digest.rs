//! The one digest behind every id and hash exobench writes: SHA-256, hex.
//!
//! A [`Digest`] takes fields, each length-prefixed so that no two sequences
//! of fields give the same bytes, and values in a canonical serialization
//! (JSON of the value: struct fields in declaration order, maps sorted,
//! floats in shortest round-trip form). Never `Debug` text, never a path:
//! the same content gives the same id wherever it was read from.

use std::io::Read;
use std::path::Path;

use sha2::{Digest as _, Sha256};

use crate::error::{Error, Result};

/// Hex digits of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    use std::fmt::Write as _;
    bytes
        .iter()
        .fold(String::with_capacity(2 * bytes.len()), |mut s, b| {
            let _ = write!(s, "{b:02x}");
            s
        })
}

/// A SHA-256 over fields.
#[derive(Debug, Clone, Default)]
pub struct Digest(Sha256);

impl Digest {
    /// An empty digest.
    pub fn new() -> Digest {
        Digest::default()
    }

    /// Adds one field of bytes.
    pub fn bytes(&mut self, b: &[u8]) -> &mut Digest {
        self.0.update((b.len() as u64).to_le_bytes());
        self.0.update(b);
        self
    }

    /// Adds one field of text.
    pub fn text(&mut self, s: &str) -> &mut Digest {
        self.bytes(s.as_bytes())
    }

    /// Adds a value in its canonical serialization.
    pub fn value<T: serde::Serialize + ?Sized>(&mut self, v: &T) -> &mut Digest {
        let json = serde_json::to_vec(v).expect("exobench's values serialize to JSON");
        self.bytes(&json)
    }

    /// The digest, 64 hex digits.
    pub fn hex(&self) -> String {
        hex(&self.0.clone().finalize())
    }

    /// The first `n` hex digits, for names (`n` even, at most 64).
    pub fn short(&self, n: usize) -> String {
        let mut h = self.hex();
        h.truncate(n);
        h
    }
}

/// SHA-256 of `bytes`, hex.
pub fn sha256(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// The first 8 bytes of SHA-256 of `bytes`, big-endian: a stable number
/// from a name (a shard, a seed), the same on every machine.
pub fn sha256_u64(bytes: &[u8]) -> u64 {
    let d = Sha256::digest(bytes);
    u64::from_be_bytes(d[..8].try_into().expect("a SHA-256 has 32 bytes"))
}

/// SHA-256 of a file's bytes, hex.
pub fn sha256_file(path: &Path) -> Result<String> {
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf).map_err(|e| Error::io(path, e))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(hex(&h.finalize()))
}
