//! Loading what ingestion needs of a testbed: a device testbed's `ingest:`
//! map, or a lab testbed that is only a map.

use std::path::{Path, PathBuf};

use crate::config::ingest_map::IngestMap;
use crate::config::testbed::Testbed;
use crate::digest::sha256;
use crate::error::{Error, Result};
use crate::format::yaml::Yaml;

/// What ingestion needs of a testbed.
#[derive(Debug, Clone)]
pub struct Source {
    /// The testbed file.
    pub path: PathBuf,
    /// Its SHA-256.
    pub sha256: String,
    /// Testbed name.
    pub name: String,
    /// The map.
    pub map: IngestMap,
    /// Output rate, Hz.
    pub rate_hz: f64,
    /// Insole contact thresholds (on, off), N.
    pub contact: (f64, f64),
}

impl Source {
    /// Loads a testbed with an `ingest:` section: a device testbed
    /// (`testbeds/wearable_walker.yaml`) or a lab's (no device, just `name`,
    /// `description`, `contact_n` and the map with its `rate_hz`).
    pub fn load(path: &Path) -> Result<Self> {
        let c = crate::defaults::read(path)?;
        let path = c.origin.as_path();
        let doc = Yaml::parse(&c.text, path)?;
        let sha256 = sha256(c.text.as_bytes());
        if doc.get("links").is_none() {
            let lab: LabTestbed = crate::format::yaml::parse_typed(&c.text, path)?;
            lab.ingest.validate(path)?;
            let rate = lab.ingest.rate_hz.ok_or_else(|| {
                Error::in_field(
                    path,
                    "ingest.rate_hz",
                    "a lab testbed must give the output rate",
                )
            })?;
            let contact = lab.contact_n.unwrap_or([20.0, 20.0]);
            return Ok(Source {
                path: path.to_path_buf(),
                sha256,
                name: lab.name,
                rate_hz: rate,
                contact: (contact[0], contact[1]),
                map: lab.ingest,
            });
        }
        let t = Testbed::load(path)?;
        let map = t
            .ingest
            .clone()
            .ok_or_else(|| Error::in_field(path, "ingest", "this testbed has no `ingest:` map"))?;
        Ok(Source {
            path: path.to_path_buf(),
            sha256,
            name: t.name.clone(),
            rate_hz: map.rate_hz.unwrap_or(f64::from(t.rates.log_hz)),
            contact: (t.insoles.contact_on_n, t.insoles.contact_off_n),
            map,
        })
    }
}

/// A lab testbed: no device, only how its files map.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabTestbed {
    /// Identifier.
    pub name: String,
    /// One line about it.
    pub description: String,
    /// Insole contact thresholds [on, off], N, if the lab has insoles.
    #[serde(default)]
    pub contact_n: Option<[f64; 2]>,
    /// The map.
    pub ingest: IngestMap,
}
