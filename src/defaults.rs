//! The default protocol, testbeds and PI definitions, compiled into the
//! binary, so `exobench` runs from any folder.
//!
//! A configuration path is resolved in this order:
//! 1. `builtin:NAME` is the built-in file NAME (e.g.
//!    `builtin:testbeds/wearable_walker_sim.yaml`), whatever is on disk;
//! 2. a file that exists at the path is read (a path given on the command
//!    line, or the checkout's own `testbeds/…` when run from it);
//! 3. a relative path that names a built-in file is that file, and is
//!    recorded as `builtin:NAME`.
//!
//! Provenance never depends on where a default came from: ids and digests
//! are computed from the text, which is byte for byte the checkout's file.
//! `exobench defaults --out DIR` writes the built-in files out for editing.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

include!(concat!(env!("OUT_DIR"), "/defaults.rs"));

/// How a built-in file is named in provenance and on the command line.
pub const BUILTIN: &str = "builtin:";

/// The default protocol.
pub const PROTOCOL: &str = "protocols/exosmooth.yaml";
/// The default device testbed (its ingest map reads the recordings).
pub const DEVICE_TESTBED: &str = "testbeds/wearable_walker.yaml";
/// The default simulated testbed.
pub const SIM_TESTBED: &str = "testbeds/wearable_walker_sim.yaml";
/// The folder of the PI definitions.
pub const DEFINITIONS: &str = "pi_definitions";

/// A configuration file's text and where it came from.
#[derive(Debug, Clone)]
pub struct Config {
    /// The path read, or `builtin:NAME`.
    pub origin: PathBuf,
    /// Its text.
    pub text: Cow<'static, str>,
}

/// The built-in file `name` (`testbeds/wearable_walker.yaml`), if any.
pub fn builtin(name: &str) -> Option<&'static str> {
    FILES.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// The built-in files below `folder` (`pi_definitions`): (file name, text).
pub fn builtin_folder(folder: &str) -> impl Iterator<Item = (&'static str, &'static str)> + '_ {
    FILES.iter().filter_map(move |(n, t)| {
        n.strip_prefix(folder)
            .and_then(|r| r.strip_prefix('/'))
            .map(|r| (r, *t))
    })
}

fn builtin_name(path: &Path) -> Option<&str> {
    path.to_str().and_then(|s| s.strip_prefix(BUILTIN))
}

/// Whether `path` names a built-in file, as the resolution order says,
/// rather than a file on disk: the built-in name if so.
pub fn resolves_to_builtin(path: &Path) -> Option<&'static str> {
    if let Some(name) = builtin_name(path) {
        return FILES.iter().find(|(n, _)| *n == name).map(|(n, _)| *n);
    }
    if path.exists() || path.is_absolute() {
        return None;
    }
    let name = path.to_str()?.trim_start_matches("./");
    FILES.iter().find(|(n, _)| *n == name).map(|(n, _)| *n)
}

/// How `path` is named in provenance: `builtin:NAME` where it resolves to a
/// built-in file, else the path as given.
pub fn origin(path: &Path) -> String {
    match resolves_to_builtin(path) {
        Some(name) => format!("{BUILTIN}{name}"),
        None => path.display().to_string(),
    }
}

/// Reads the configuration file at `path` (see the module docs for the order).
pub fn read(path: &Path) -> Result<Config> {
    if let Some(name) = resolves_to_builtin(path) {
        return Ok(Config {
            origin: PathBuf::from(format!("{BUILTIN}{name}")),
            text: Cow::Borrowed(builtin(name).expect("a listed name")),
        });
    }
    if let Some(name) = builtin_name(path) {
        return Err(Error::in_field(
            path,
            "",
            format!(
                "no built-in file `{name}` (built in: {})",
                FILES.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
            ),
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let text = String::from_utf8(bytes)
        .map_err(|e| Error::in_field(path, "", format!("not UTF-8 text: {e}")))?;
    Ok(Config {
        origin: path.to_owned(),
        text: Cow::Owned(text),
    })
}

/// The folder of `origin` joined with `rel`: a file named beside another
/// (a simulated testbed's device testbed) resolves as its neighbour did.
pub fn beside(origin: &Path, rel: &Path) -> PathBuf {
    origin.parent().unwrap_or(Path::new(".")).join(rel)
}

/// Writes every built-in file below `dir` (`dir/testbeds/…`), each under a
/// temporary name and renamed; the files written. A file already there is
/// an error, before anything is written: edits are never overwritten.
pub fn write_all(dir: &Path) -> Result<Vec<PathBuf>> {
    if let Some(p) = FILES.iter().map(|(n, _)| dir.join(n)).find(|p| p.exists()) {
        return Err(Error::in_field(
            &p,
            "",
            "already there: not overwritten (write the defaults to an empty folder)",
        ));
    }
    FILES
        .iter()
        .map(|(name, text)| {
            let p = dir.join(name);
            crate::format::atomic::write_atomic(&p, text.as_bytes())?;
            Ok(p)
        })
        .collect()
}

/// SHA-256 of a configuration file's text, resolved as
/// [`read`] resolves it: a built-in default and the
/// checkout's copy of it give the same digest.
pub fn sha256_config(path: &Path) -> Result<String> {
    Ok(crate::digest::sha256(read(path)?.text.as_bytes()))
}
