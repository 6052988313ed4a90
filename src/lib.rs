//! # exobench
//!
//! A EUROBENCH-style benchmarking pipeline for gait-phase identification and
//! transparent control of lower-limb exoskeletons.
//!
//! ## Data flow
//!
//! ```text
//! device ──► driver ──► raw log (MCAP) ──► ingest ──► standardized files ──► score ──► outputs
//!  (UDP / sim / replay)                               subject_XX_cond_YY_run_ZZ_*.csv/yaml     PI YAML, tables, plots
//! ```
//!
//! Data flows one way. Each stage reads only what the stage before it wrote.
//!
//! | stage | read first | status |
//! |---|---|---|
//! | device | [`device`] (`src/device/mod.rs`): the [`device::Device`] trait and clocks; then [`device::udp`] and [`device::wire`] (the real device, an authenticated link), [`device::guard`] (what the device enforces whatever it receives), [`device::replay`] (a recording); the simulated device is [`sim::device`], its subject [`sim::walker`] | built; device-side estimator for pushed weights: issue 7 |
//! | driver | [`driver`] (`src/driver/mod.rs`), with [`control`] (FSM, sFSM, Blend) and [`model::exo`] (LGF/RGF compensation); a whole live session (`exobench drive`) is [`driver::live`] | built |
//! | raw log | [`record`] (`src/record/mod.rs`): MCAP with ROS 2 messages; the same topics live to Foxglove in [`record::foxglove`] | built |
//! | ingest | [`ingest`] (`src/ingest/mod.rs`): MCAP recordings (then [`ingest::mcap_source`], [`ingest::stream`]) and tables (CSV exports, OpenSim, C3D, other labs' EUROBENCH files) to standardized trials | built |
//! | standardized files | [`format`](mod@format) (`src/format/mod.rs`), then [`format::naming`], [`format::table`], [`format::trial`], [`format::events`]; φ from insoles in [`phase`] | built |
//! | phase estimation | [`estimate`] (`src/estimate/mod.rs`): the shared estimator shape, then [`estimate::net`] (MLP + Levenberg–Marquardt), [`estimate::cv`], [`estimate::data`], [`estimate::file`], [`estimate::online`] | built |
//! | score | [`pi`] (`src/pi/mod.rs`): the [`pi::Indicator`] trait, then [`pi::sample`] (a trial's steps), [`pi::phase`], [`pi::torque`], [`pi::force`], [`pi::gait`]; [`pi::definition`] builds them from `pi_definitions/`; [`pi::live`] runs them during a session | built |
//! | outputs | [`pi::file`] (EUROBENCH PI YAML), [`pi::engine`] (scoring runs into PI files and a table), [`pi::aggregate`] (polars tables), [`report`] (figures); [`reproduce`] composes every stage | built |
//! | facility batch | [`batch`] (`src/batch/mod.rs`): submissions found, validated, ingested and scored per trial, resumable and sharded; then [`batch::leaderboard`] | built (with `src/batch/deploy/`: Dockerfile, EUROBENCH `run_pi`, Slurm and Kubernetes manifests) |
//! | checking a submission | [`check`] | built |
//!
//! Data as files: [`testbed`] (`testbeds/*.yaml`), [`protocol`]
//! (`protocols/*.yaml`). The cohort simulation that ties device, driver and
//! raw log together is [`sim::cohort`] (`exobench simulate`).
//!
//! Cross-cutting: [`error`] (the one error type; every variant names file,
//! line or record, and field), [`names`] (every EUROBENCH column, event
//! key, file type and PI name, spelled once), [`digest`] (the one digest
//! behind every id: content, never a path), [`defaults`] (the protocol,
//! testbeds and PI definitions built into the binary, so it runs from any
//! folder) and [`version`] (the build's commit and compiler).

pub mod batch;
pub mod check;
pub mod control;
pub mod defaults;
pub mod device;
pub mod digest;
pub mod driver;
pub mod error;
pub mod estimate;
pub mod format;
pub mod guide;
pub mod ingest;
pub mod model;
pub mod names;
pub mod phase;
pub mod pi;
pub mod protocol;
pub mod record;
pub mod report;
pub mod reproduce;
pub mod sim;
pub mod testbed;
pub mod version;

pub use error::{Error, Result};
