//! Listing a folder: the one place that reads a folder's entries, with
//! its rule for links and hidden names stated by the caller ([`Rule`]), so
//! every walk of exobench keeps one of four rules and none restates its
//! own.
//!
//! - Entries come sorted by name, so a walk is the same on every machine.
//! - An entry's kind is its own (`lstat`): a link is a link until the rule
//!   says to follow it.
//! - A FIFO, a socket or a device is [`Kind::Other`]: never a file to read.
//! - A name that begins with `.` is hidden: left out unless the rule keeps
//!   hidden names (exobench's own temporaries are hidden).
//! - An entry that cannot be read is an error naming it.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// What a link in the folder is taken as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Links {
    /// Its target's kind (a folder an operator names: definitions,
    /// protocols, a folder of inputs; a mounted configuration's links).
    Follow,
    /// Left out (a walk that must stay below its folder).
    Skip,
    /// An error naming it (a lab's submission: send the file itself).
    Refuse,
}

/// A listing's rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rule {
    /// Links.
    pub links: Links,
    /// Whether names beginning with `.` are kept.
    pub hidden: bool,
}

impl Rule {
    /// A folder the operator names: links followed, hidden names left out.
    pub const GIVEN: Rule = Rule {
        links: Links::Follow,
        hidden: false,
    };
    /// A walk below a root that others filled (the submissions root, a
    /// folder to check): links left out, hidden names left out.
    pub const BELOW: Rule = Rule {
        links: Links::Skip,
        hidden: false,
    };
    /// A lab's submission folder: a link is an error, hidden names kept
    /// (a hidden recording is named in an error, not passed over).
    pub const SUBMISSION: Rule = Rule {
        links: Links::Refuse,
        hidden: true,
    };
    /// exobench's own output: links left out, hidden names kept (its
    /// temporaries).
    pub const OUTPUT: Rule = Rule {
        links: Links::Skip,
        hidden: true,
    };
}

/// An entry's kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A regular file.
    File,
    /// A folder.
    Dir,
    /// A FIFO, a socket, a device, or a link that leads nowhere.
    Other,
}

/// One entry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entry {
    /// Its path (the folder joined with its name).
    pub path: PathBuf,
    /// Its name (lossy where it is not UTF-8).
    pub name: String,
    /// Its kind, under the rule.
    pub kind: Kind,
}

impl Entry {
    /// Whether it is a regular file whose name ends with `.ext`.
    pub fn is_file_with(&self, ext: &str) -> bool {
        self.kind == Kind::File && self.path.extension().is_some_and(|e| e == ext)
    }
}

/// The entries of `dir` under `rule`, sorted by name.
pub fn list(dir: &Path, rule: Rule) -> Result<Vec<Entry>> {
    list_at_most(dir, rule, usize::MAX)
}

/// [`list`], or an error naming the folder once it has more than `max`
/// entries (read no further: a folder of millions costs no memory).
pub fn list_at_most(dir: &Path, rule: Rule, max: usize) -> Result<Vec<Entry>> {
    let mut out = Vec::new();
    for (i, e) in std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .enumerate()
    {
        if i >= max {
            return Err(Error::in_field(
                dir,
                "",
                format!("more than {max} entries: not read"),
            ));
        }
        let e = e.map_err(|e| Error::io(dir, e))?;
        let path = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        if !rule.hidden && name.starts_with('.') {
            continue;
        }
        let t = e.file_type().map_err(|err| Error::io(&path, err))?;
        let t = if t.is_symlink() {
            match rule.links {
                Links::Skip => continue,
                Links::Refuse => {
                    return Err(Error::in_field(
                        &path,
                        "",
                        "a symbolic link: not read (send the file itself)",
                    ))
                }
                Links::Follow => match std::fs::metadata(&path) {
                    Ok(m) => m.file_type(),
                    Err(_) => {
                        out.push(Entry {
                            path,
                            name,
                            kind: Kind::Other,
                        });
                        continue;
                    }
                },
            }
        } else {
            t
        };
        let kind = if t.is_file() {
            Kind::File
        } else if t.is_dir() {
            Kind::Dir
        } else {
            Kind::Other
        };
        out.push(Entry { path, name, kind });
    }
    out.sort_by(|a, b| a.path.cmp(&b.path));
    Ok(out)
}
