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
//! | device | [`device`] (`src/device/mod.rs`): the [`device::Device`] trait and clocks; then [`device::safety`] (the host-side safety layer every device runs behind), [`device::registry`] and [`device::transport`] (the transports to a real device: [`device::udp`] over [`device::wire`], an authenticated link), [`device::guard`] (what the served device enforces whatever it receives), [`device::onboard`] (the device's own controller on pushed weights), [`device::replay`] (a recording); the simulated device is [`sim::device`], its subject [`sim::walker`] | built |
//! | driver | [`tick`] (`src/tick.rs`: what a tick records, and the traits of its sinks and phase sources), then [`driver`] (`src/driver/mod.rs`), with [`control`] (FSM, sFSM, Blend) and [`model::exo`] (LGF/RGF compensation); a whole live session (`exobench drive`) is [`driver::live`] | built |
//! | raw log | [`record`] (`src/record/mod.rs`): MCAP with ROS 2 messages; the same topics live to Foxglove in [`record::foxglove`] | built |
//! | ingest | [`ingest`] (`src/ingest/mod.rs`): MCAP recordings (then [`ingest::mcap_source`], [`ingest::stream`]) and tables (CSV exports, OpenSim, C3D, other labs' EUROBENCH files) to standardized trials | built |
//! | standardized files | [`format`](mod@format) (`src/format/mod.rs`), then [`format::naming`], [`format::table`], [`format::trial`], [`format::events`]; φ from insoles in [`phase`] | built |
//! | phase estimation | [`estimate`] (`src/estimate/mod.rs`): the shared estimator shape, then [`estimate::net`] (MLP + Levenberg–Marquardt), [`estimate::cv`], [`estimate::data`], [`estimate::file`], [`estimate::online`] | built |
//! | score | [`pi`] (`src/pi/mod.rs`): the [`pi::Indicator`] trait, then [`pi::sample`] (a trial's steps), [`pi::phase`], [`pi::torque`], [`pi::force`], [`pi::gait`]; [`pi::definition`] reads `pi_definitions/` and [`pi::registry`] builds the indicators; [`pi::live`] runs them during a session | built |
//! | outputs | [`pi::file`] (EUROBENCH PI YAML), [`pi::engine`] (scoring runs into PI files and a table), [`pi::aggregate`] (polars tables, with [`stats::MeanSd`]), [`report`] (figures), [`html`] (pages); [`reproduce`] composes every stage, comparing estimators and controllers subject by subject with [`stats::compare`] | built |
//! | facility batch | [`batch`] (`src/batch/mod.rs`): submissions found, validated, ingested and scored per trial, resumable and sharded; then [`batch::leaderboard`] (intervals, tie groups and paired comparisons from [`stats::compare`]) | built (with `src/batch/deploy/`: the Dockerfiles, whose `./run_<pi>` entry points are links to the binary, Slurm and Kubernetes manifests) |
//! | results site | [`site`] (`src/site/mod.rs`): a batch's results as static HTML, then `src/site/pages.rs` (the pages, from [`html`]'s templates) and `src/site/figures.rs` | built |
//! | checking a submission | [`check`] | built |
//!
//! ## Layers
//!
//! Every file imports only from its own layer or the layers below; no files
//! import each other in a circle (`tests/suite/layers.rs` reads every
//! `crate::` and `super::` path of every file against this table). The
//! binary (`src/main.rs`, `src/cli/`) sits above them all.
//!
//! | layer | modules |
//! |---|---|
//! | 5 stages | `ingest`, `check`, `sim::session`, `sim::cohort`, `driver::live`, `driver::panel`, `batch`, `batch::*`, `site`, `site::*`, `reproduce`, `reproduce::*`, `guide` |
//! | 4 parts | `device::*`, `driver`, `control`, `model`, `model::*`, `estimate`, `estimate::*`, `pi`, `pi::*`, `sim`, `sim::*`, `record::foxglove`, `record::foxglove::*`, `report`, `html` |
//! | 3 codec | `record`, `record::cdr`, `ingest::cdr`, `ingest::ros2msg`, `ingest::mcap_source`, `ingest::mcap_source::*`, `ingest::align`, `ingest::stream`, `ingest::table_source`, `ingest::c3d_source` |
//! | 2 config | `testbed`, `ingest::map`, `protocol`, `protocol::*`, `pi::definition` |
//! | 1 tick | `device`, `tick` |
//! | 0 base | `error`, `budget`, `names`, `digest`, `version`, `defaults`, `format`, `format::*`, `stats`, `stats::*`, `work`, `phase` |
//!
//! - **tick**: what crosses every layer: the device's frame and command and
//!   its [`device::Device`] trait, and in [`tick`] the [`tick::TickRecord`],
//!   the [`tick::Recorder`] trait every sink implements, the
//!   [`tick::PhaseSource`] trait every estimator implements and a
//!   network's plain [`tick::Weights`].
//! - **config**: testbeds, ingest maps, protocols (with their controllers'
//!   and online training's parameters) and PI definitions, as data.
//! - **codec**: the files a session becomes: MCAP with ROS 2 messages
//!   written ([`record`]) and read ([`ingest::mcap_source`]), and the other
//!   labs' tables and C3D files.
//! - **parts**: the device link and the simulator, the driver's tick,
//!   controllers, estimators, indicators and the live sinks.
//! - **stages**: what a command runs: ingest, check, simulate, drive, score
//!   in batch, reproduce.
//!
//! Data as files: [`testbed`] (`testbeds/*.yaml`), [`protocol`]
//! (`protocols/*.yaml`). The cohort simulation that ties device, driver and
//! raw log together is [`sim::cohort`] (`exobench simulate`).
//!
//! Cross-cutting: [`error`] (the one error type; every variant names file,
//! line or record, and field), [`budget`] (what a reader may spend on one
//! hostile input, counted), [`names`] (every EUROBENCH column, event
//! key, file type and PI name, spelled once), [`digest`] (the one digest
//! behind every id: content, never a path), [`defaults`] (the protocol,
//! testbeds and PI definitions built into the binary, so it runs from any
//! folder) and [`version`] (the build's commit and compiler).

pub mod batch;
pub mod budget;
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
pub mod html;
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
pub mod site;
pub mod stats;
pub mod testbed;
pub mod tick;
pub mod version;
pub mod work;

pub use error::{Error, Result};
