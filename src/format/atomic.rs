//! Atomic output: write to a temporary name beside the target, then rename,
//! so a crash or a full disk never leaves a half-written file behind.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Writes `bytes` to `path` atomically, creating parent folders.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let tmp = temp_name(path);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        sync_dir(path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// Makes a rename durable: the folder holding `path` is synced (Unix; a
/// no-op elsewhere), so a crash after it returns keeps the new name.
fn sync_dir(path: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::File::open(dir)?.sync_all()?;
    }
    Ok(())
}

/// Whether `name` is one of [`write_atomic`]'s temporary names.
fn is_temp(name: &str) -> bool {
    name.starts_with('.')
        && name
            .rsplit_once(".tmp-")
            .is_some_and(|(_, pid)| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
}

/// Removes the temporary files a killed writer left below `dir` (links
/// are not followed); the files removed. Call it only where no other
/// writer is at work (a trial's own folder, a batch's finishing).
pub fn remove_stale_temps(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut removed = Vec::new();
    use crate::format::folder::{list, Kind, Rule};
    if !dir.is_dir() {
        return Ok(removed);
    }
    for e in list(dir, Rule::OUTPUT)? {
        match e.kind {
            Kind::Dir => removed.extend(remove_stale_temps(&e.path)?),
            Kind::File if is_temp(&e.name) => {
                std::fs::remove_file(&e.path).map_err(|err| Error::io(&e.path, err))?;
                removed.push(e.path);
            }
            _ => {}
        }
    }
    Ok(removed)
}

fn temp_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}
