//! Model files: a trained estimator with what it was trained on, as JSON,
//! loadable by the driver. Floats are written so they read back bit for
//! bit, so a model trained on one machine predicts the same on another.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Place, Result};
use crate::estimate::net::Net;
use crate::estimate::{AnyModel, AnyParams, INPUTS};
use crate::format::atomic::write_atomic;

/// The `format` key of every model file.
pub const FORMAT: &str = "exobench-phase-model";
/// The layout version this build writes and reads.
pub const VERSION: u32 = 1;

/// A model file's content.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// Layout version ([`VERSION`]).
    pub version: u32,
    /// The exobench version that trained it.
    pub exobench: String,
    /// The input columns, in input order, as they were read.
    pub inputs: Vec<String>,
    /// The files trained on.
    pub trained_on: Vec<String>,
    /// The parameters used.
    pub params: AnyParams,
    /// The model.
    pub model: AnyModel,
}

impl ModelFile {
    /// A file for `model`, trained with `params` on `trained_on`.
    pub fn new(
        params: AnyParams,
        model: AnyModel,
        inputs: Vec<String>,
        trained_on: Vec<String>,
    ) -> Self {
        ModelFile {
            format: FORMAT.into(),
            version: VERSION,
            exobench: env!("CARGO_PKG_VERSION").into(),
            inputs,
            trained_on,
            params,
            model,
        }
    }

    /// The file of a training on the pairs of `angles` and `events` (each
    /// file named as given), whose columns `map` named: what `exobench
    /// train` writes.
    pub fn of_training(
        params: AnyParams,
        model: AnyModel,
        map: &crate::estimate::data::ColumnMap,
        angles: &[std::path::PathBuf],
        events: &[std::path::PathBuf],
    ) -> Self {
        let trained_on = angles
            .iter()
            .chain(events)
            .map(|p| p.display().to_string())
            .collect();
        ModelFile::new(params, model, map.0.to_vec(), trained_on)
    }

    /// Writes the file (atomically).
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| Error::in_field(path, "", format!("cannot encode the model: {e}")))?;
        write_atomic(path, text.as_bytes())
    }

    /// Reads and checks a model file.
    pub fn read(path: &Path) -> Result<ModelFile> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let head: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
            Error::content(
                path,
                Place::LineColumn(e.line() as u64, e.column() as u64),
                "",
                e.to_string(),
            )
        })?;
        if head.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
            return Err(Error::in_field(
                path,
                "format",
                format!("not an exobench model file (expected `{FORMAT}`)"),
            ));
        }
        if head.get("version").and_then(|v| v.as_u64()) != Some(u64::from(VERSION)) {
            return Err(Error::in_field(
                path,
                "version",
                format!("this exobench reads model files of version {VERSION}"),
            ));
        }
        let file: ModelFile = serde_json::from_str(&text).map_err(|e| {
            Error::content(
                path,
                Place::LineColumn(e.line() as u64, e.column() as u64),
                "",
                e.to_string(),
            )
        })?;
        file.check()
            .map_err(|(field, msg)| Error::in_field(path, field, msg))?;
        Ok(file)
    }

    /// The network's shape against its weights and scaling, so a file
    /// edited by hand fails here, not in the driver's tick.
    fn check(&self) -> std::result::Result<(), (&'static str, String)> {
        let (sn, outputs) = match &self.model {
            AnyModel::Linear(m) => {
                if m.w.iter().chain([&m.b]).all(|v| v.is_finite()) {
                    return Ok(());
                }
                return Err(("model.w", "weights must be finite".into()));
            }
            AnyModel::Mlp(m) => (&m.0, 1),
            AnyModel::MlpClass(m) => (&m.0, 3),
        };
        let sizes = &sn.net.sizes;
        if sizes.len() < 2 || sizes[0] != INPUTS || sizes[sizes.len() - 1] != outputs {
            return Err((
                "model.net.sizes",
                format!("{sizes:?}: expected {INPUTS} inputs first and {outputs} outputs last"),
            ));
        }
        if sizes.contains(&0) || sizes.len() > 14 {
            return Err((
                "model.net.sizes",
                format!("{sizes:?}: 1 to 12 hidden layers, none empty"),
            ));
        }
        if sn.net.w.len() != Net::count(sizes) {
            return Err((
                "model.net.w",
                format!(
                    "{} weights for sizes {sizes:?}, which have {}",
                    sn.net.w.len(),
                    Net::count(sizes)
                ),
            ));
        }
        if !sn.net.w.iter().all(|v| v.is_finite()) {
            return Err(("model.net.w", "weights must be finite".into()));
        }
        for (field, mm, dim) in [
            ("model.input", &sn.input, INPUTS),
            ("model.target", &sn.target, outputs),
        ] {
            if mm.xmin.len() != dim || mm.xmax.len() != dim {
                return Err((field, format!("expected {dim} ranges")));
            }
        }
        Ok(())
    }
}
