//! # exobench
//!
//! A EUROBENCH-style benchmarking pipeline for gait-phase identification and
//! transparent control of lower-limb exoskeletons.
//!
//! ## Data flow
//!
//! ```text
//! device ──► driver ──► raw log (MCAP) ──► ingest ──► standardized files ──► score ──► outputs
//!  (transport / sim / replay)                          subject_XX_cond_YY_run_ZZ_*.csv/yaml     PI YAML, tables, plots
//! ```
//!
//! Data flows one way. Each stage reads only what the stage before it wrote.
//!
//! | stage | read first | then |
//! |---|---|---|
//! | device | [`device`] (`src/device.rs`): the [`device::Device`] trait, its frame and command, the clocks | the transports to a real device in [`transport`] (`src/transport/mod.rs`: what a transport is; [`transport::registry`] lists them; [`transport::udp`] over [`transport::wire`], an authenticated link (`src/transport/udp/`: `link.rs` the session both sides keep, `host.rs` the host's device and its handshake, `server.rs` the served device), with [`transport::guard`], what the served device enforces; [`transport::ethercat`], the MainDevice of a bus of CiA 402 drives (`commission.rs` its bring-up, stage by stage; `pdo.rs` and `limits.rs` each drive's maps and limits; `image.rs` the bus as a session's process image); [`transport::ros2`], a lab's ROS 2 topics over DDS, with [`transport::ros2::topics`] the subscriptions `live --ros2` shares, [`transport::ros2::command`] the command types, [`transport::ros2::node`] the node the ROS tools see); the simulated device [`sim::device`] (its subject [`sim::walker`], its own controller on pushed weights [`sim::onboard`]); a recording's [`replay`] (`src/replay/mod.rs`) |
//! | driver | [`tick`] (`src/tick.rs`: what a tick records, the traits of its sinks and phase sources, the hand-off to threads that may fall behind) | [`driver`] (`src/driver/mod.rs`: the loop) and [`driver::safety`] (the host-side safety layer every device runs behind), with [`control`] (FSM, sFSM, Blend) and [`model::exo`] (LGF/RGF compensation); a whole live session (`exobench drive`) is [`session`], a simulated one [`simulate::session`], a lab's own ROS 2 session watched (`exobench live --ros2`) [`session::observe`] |
//! | raw log | [`record`] (`src/record/mod.rs`): MCAP with ROS 2 messages; [`record::raw`] a lab's messages as they came | the same topics live to Foxglove in [`foxglove`] ([`foxglove::server`] serving, [`foxglove::access`] who may watch) |
//! | ingest | [`ingest`] (`src/ingest/mod.rs`): a recording to standardized trials | its parts (`source.rs` the testbed, `write.rs` the standardized files, `manifest.rs`, `tables.rs` a trial of tables); the readers in [`read`]: [`read::mcap_source`] (on `read/mcap.rs`, the one MCAP reader replay shares; with [`read::cdr`], [`read::ros2msg`], [`read::stream`], [`read::align`]; the same decoding and grid on live topics in [`read::live`], by the types of [`read::ros2types`], whose RIHS01 hashes [`read::type_hash`] computes), [`read::table_source`], [`read::c3d_source`] |
//! | standardized files | [`format`](mod@format) (`src/format/mod.rs`) | [`format::naming`], [`format::table`], [`format::trial`], [`format::events`]; φ from insoles in [`phase`] |
//! | phase estimation | [`estimate`] (`src/estimate/mod.rs`): the shared estimator shape | the three estimators, one file each (`linear.rs`, `mlp.rs` with the scaled network both MLPs predict with, `classifier.rs`); [`estimate::net`] (the network; `lanes.rs` its arithmetic, on one value or four in a vector), [`estimate::lm`] (its Levenberg–Marquardt training; [`estimate::train`] what it shares with [`estimate::scg`]), [`estimate::cv`], [`estimate::data`], [`estimate::file`], [`estimate::online`] |
//! | score | [`pi`] (`src/pi/mod.rs`): the [`pi::Indicator`] trait | [`pi::sample`] (a trial's steps), [`pi::phase`], [`pi::torque`], [`pi::force`], [`pi::gait`]; [`pi::registry`] builds the indicators from [`config::pi_definition`]; [`pi::live`] runs them during a session |
//! | outputs | [`pi::file`] (EUROBENCH PI YAML) | [`pi::engine`] (scoring runs into PI files and a table), [`pi::aggregate`] (polars tables, with [`stats::MeanSd`]), [`figure`] (`src/figure/mod.rs`: every figure, from one description of what it shows), [`html`] (pages); [`reproduce`] composes every stage (its one queue of jobs in `src/reproduce/queue.rs`, the runs' scoring in `src/reproduce/scoring.rs`; the findings' words in `src/reproduce/findings.yaml`, their robustness over seeds in `src/reproduce/seeds.rs`), comparing estimators and controllers subject by subject with [`stats::compare`] |
//! | facility batch | [`batch`] (`src/batch/mod.rs`): submissions found, validated, ingested and scored per trial, resumable and sharded | its parts (`discover.rs` the submissions and their trials, `result.rs` a trial's key and provenance, `run.rs` the running, `merge.rs` the finishing); [`batch::leaderboard`] (intervals, tie groups and paired comparisons from [`stats::compare`]); `src/batch/deploy/`: the Dockerfiles, whose `./run_<pi>` entry points are links to the binary, Slurm and Kubernetes manifests |
//! | results site | [`site`] (`src/site/mod.rs`): a batch's results as static HTML | `src/site/pages.rs` (the pages, from [`html`]'s templates) and `src/site/figures.rs` |
//! | checking a submission | [`check`] | |
//!
//! ## Layers
//!
//! Each folder (and each file at the top of `src/`) is in one layer, and
//! every file imports only from its own layer or the layers below; no files
//! import each other in a circle (`tests/suite/layers.rs` reads every
//! `crate::` and `super::` path of every file, and every folder's, against
//! this table). The binary (`src/main.rs`, `src/cli/`) sits above them all.
//!
//! | layer | folders and files |
//! |---|---|
//! | 5 stages | `ingest/`, `check.rs`, `simulate/`, `session/`, `batch/`, `site/`, `reproduce/`, `guide/` |
//! | 4 parts | `transport/`, `driver/`, `replay/`, `sim/`, `control/`, `model/`, `estimate/`, `pi/`, `foxglove/`, `figure/`, `html.rs` |
//! | 3 codec | `record/`, `read/` |
//! | 2 config | `config/` |
//! | 1 tick | `device.rs`, `tick.rs` |
//! | 0 base | `error.rs`, `budget.rs`, `names.rs`, `digest.rs`, `version.rs`, `defaults.rs`, `format/`, `stats/`, `work.rs`, `phase.rs` |
//!
//! - **tick**: what crosses every layer: the device's frame and command and
//!   its [`device::Device`] trait, and in [`tick`] the [`tick::TickRecord`],
//!   the [`tick::Recorder`] trait every sink implements, the
//!   [`tick::PhaseSource`] trait every estimator implements, a network's
//!   plain [`tick::Weights`], and the queue a tick hands records to.
//! - **config**: [`config`]: testbeds, ingest maps, protocols (with their
//!   controllers' and online training's parameters), PI definitions and
//!   reading budgets, as data.
//! - **codec**: the files a session becomes: MCAP with ROS 2 messages
//!   written ([`record`]) and read ([`read`]), and the other labs' tables
//!   and C3D files.
//! - **parts**: the transports and the simulator, the driver's tick and its
//!   safety layer, controllers, estimators, indicators and the live sinks.
//! - **stages**: what a command runs: ingest, check, simulate, drive, score
//!   in batch, reproduce.
//!
//! Data as files: [`config::testbed`] (`testbeds/*.yaml`),
//! [`config::protocol`] (`protocols/*.yaml`), [`config::pi_definition`]
//! (`pi_definitions/*.yaml`). The cohort simulation that ties device,
//! driver and raw log together is [`simulate::cohort`] (`exobench
//! simulate`).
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
pub mod config;
pub mod control;
pub mod defaults;
pub mod device;
pub mod digest;
pub mod driver;
pub mod error;
pub mod estimate;
pub mod figure;
pub mod format;
pub mod foxglove;
pub mod guide;
pub mod html;
pub mod ingest;
pub mod model;
pub mod names;
pub mod phase;
pub mod pi;
pub mod read;
pub mod record;
pub mod replay;
pub mod reproduce;
pub mod session;
pub mod sim;
pub mod simulate;
pub mod site;
pub mod stats;
pub mod tick;
pub mod transport;
pub mod version;
pub mod work;

pub use error::{Error, Result};
