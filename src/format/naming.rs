//! EUROBENCH file names: `subject_XX_cond_YY_run_ZZ_<type>.<ext>`.
//!
//! Every part but the type may be absent (`cond_YY_run_ZZ_<type>.csv`,
//! `<type>.csv`), identifiers are kept as written (`00` stays `00`), and the
//! two metadata names `subject_XX_info.yaml` and `condition_YY.yaml`
//! (also `subject_XX_condition_YY.yaml`) are recognised.

use std::fmt;

use crate::error::{Error, Result};
use crate::names;

/// The parts of a EUROBENCH file name.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TrialName {
    /// Subject identifier (`XX`), if the name has one.
    pub subject: Option<String>,
    /// Condition identifier (`YY`).
    pub condition: Option<String>,
    /// Run identifier (`ZZ`).
    pub run: Option<String>,
    /// File type, e.g. `jointAngles`, `wrench_l_thigh`, `gaitEvents`, `info`, `condition`.
    pub kind: String,
    /// Extension without the dot, e.g. `csv`, `yaml`.
    pub ext: String,
}

impl TrialName {
    /// A name for a file of a run.
    pub fn new(subject: &str, condition: &str, run: &str, kind: &str, ext: &str) -> Self {
        TrialName {
            subject: Some(subject.to_owned()),
            condition: Some(condition.to_owned()),
            run: Some(run.to_owned()),
            kind: kind.to_owned(),
            ext: ext.to_owned(),
        }
    }

    /// The same run, another type and extension.
    pub fn with_kind(&self, kind: &str, ext: &str) -> Self {
        TrialName {
            kind: kind.to_owned(),
            ext: ext.to_owned(),
            ..self.clone()
        }
    }

    /// Parses a file name (no folder).
    pub fn parse(file_name: &str) -> Result<Self> {
        let err = |m: &str| Error::FileName {
            name: file_name.to_owned(),
            message: m.to_owned(),
        };
        let (stem, ext) = match file_name.rsplit_once('.') {
            Some((s, e)) if !s.is_empty() && !e.is_empty() && !e.contains('_') => (s, e),
            _ => return Err(err("no extension (expected e.g. `.csv` or `.yaml`)")),
        };
        let parts: Vec<&str> = stem.split('_').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(err("empty part between underscores"));
        }
        let mut i = 0;
        let take = |key: &str, i: &mut usize| -> Option<String> {
            if parts.get(*i) == Some(&key) && parts.len() > *i + 1 {
                let id = parts[*i + 1].to_owned();
                *i += 2;
                Some(id)
            } else {
                None
            }
        };
        let subject = take("subject", &mut i);
        let mut condition = take("cond", &mut i);
        let run = take("run", &mut i);
        let rest = &parts[i..];
        let kind = match rest {
            [] => return Err(err("no file type after the identifiers")),
            [c, id] if *c == names::TYPE_CONDITION && condition.is_none() => {
                condition = Some((*id).to_owned());
                names::TYPE_CONDITION.to_owned()
            }
            _ => rest.join("_"),
        };
        let n = TrialName {
            subject,
            condition,
            run,
            kind,
            ext: ext.to_owned(),
        };
        n.check().map_err(|m| err(&m))?;
        Ok(n)
    }

    /// A run's name from identifiers that came from elsewhere (a
    /// recording's metadata, a file's stem): each must follow the name
    /// grammar ([`names::grammar`]); the error says which does not.
    pub fn checked(
        subject: Option<&str>,
        condition: &str,
        run: &str,
        kind: &str,
        ext: &str,
    ) -> std::result::Result<Self, String> {
        let n = TrialName {
            subject: subject.map(str::to_owned),
            condition: Some(condition.to_owned()),
            run: Some(run.to_owned()),
            kind: kind.to_owned(),
            ext: ext.to_owned(),
        };
        n.check()?;
        Ok(n)
    }

    /// Whether every part follows the name grammar: identifiers of letters,
    /// digits and `-`, a type of letters, digits and `_`, an extension of
    /// letters and digits. (So no name climbs out of a folder, or is `..`.)
    pub fn check(&self) -> std::result::Result<(), String> {
        use crate::names::grammar;
        for (what, v) in [
            ("subject", &self.subject),
            ("condition", &self.condition),
            ("run", &self.run),
        ] {
            if let Some(v) = v {
                grammar::id(v).map_err(|m| format!("{what}: {m}"))?;
            }
        }
        grammar::kind(&self.kind).map_err(|m| format!("type: {m}"))?;
        if self.ext.is_empty() || !self.ext.chars().all(|c| c.is_ascii_alphanumeric()) {
            return Err(format!(
                "extension `{}`: letters and digits only",
                self.ext.escape_debug()
            ));
        }
        Ok(())
    }

    /// The part before the type: `subject_XX_cond_YY_run_ZZ` (what is present).
    pub fn run_prefix(&self) -> String {
        let mut parts = Vec::new();
        if let Some(s) = &self.subject {
            parts.push(format!("subject_{s}"));
        }
        if let Some(c) = &self.condition {
            parts.push(format!("cond_{c}"));
        }
        if let Some(r) = &self.run {
            parts.push(format!("run_{r}"));
        }
        parts.join("_")
    }
}

impl fmt::Display for TrialName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.kind == names::TYPE_CONDITION && self.run.is_none() {
            if let Some(s) = &self.subject {
                write!(f, "subject_{s}_")?;
            }
            let c = self.condition.as_deref().unwrap_or("");
            return write!(f, "{}_{c}.{}", names::TYPE_CONDITION, self.ext);
        }
        let prefix = self.run_prefix();
        if prefix.is_empty() {
            write!(f, "{}.{}", self.kind, self.ext)
        } else {
            write!(f, "{prefix}_{}.{}", self.kind, self.ext)
        }
    }
}
