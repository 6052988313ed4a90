//! Guides: how exobench is used, what it finds and how it is measured,
//! beyond the README. Each page is a markdown file beside this one, shown
//! by `cargo doc --open` (then `exobench::guide`).
//!
//! | page | what it covers |
//! |---|---|
//! | [`reproduction`] | `exobench reproduce`: what it runs, and what it finds against the paper |
//! | [`live`] | `drive`, `device-sim`, the device link, live scoring and the live view |
//! | [`ros2`] | a lab's ROS 2 exoskeleton: `live --ros2` watches and scores it, `drive --device ros2` drives it |
//! | [`ethercat`] | CiA 402 drives on an EtherCAT bus: the scan, the testbed section, real time, what only hardware shows |
//! | [`simulator`] | the virtual Wearable Walker, and why its sensor parameters are what they are |
//! | [`ingestion`] | `ingest`: MCAP, device CSV exports, OpenSim, C3D and other labs' files |
//! | [`estimators`] | `cv`, `train`, the estimators and online training |
//! | [`scoring`] | `score` and `pi`: every PI, its definition and its outputs |
//! | [`batch`] | a facility's submissions: `batch`, `merge`, `check`, containers |
//! | [`security`] | what exobench promises a facility and a wearer, and what they must still do |
//! | [`formats`] | the standardized trial files and the EUROBENCH PI files |
//! | [`python`] | the library from Python: `pip install ./src/python`, read, score and cross-validate in a notebook |
//! | [`performance`] | build and run times, benchmarks and how to run them |

#[doc = include_str!("reproduction.md")]
pub mod reproduction {}

#[doc = include_str!("live.md")]
pub mod live {}

#[doc = include_str!("ethercat.md")]
pub mod ethercat {}

#[doc = include_str!("ros2.md")]
pub mod ros2 {}

#[doc = include_str!("simulator.md")]
pub mod simulator {}

#[doc = include_str!("ingestion.md")]
pub mod ingestion {}

#[doc = include_str!("estimators.md")]
pub mod estimators {}

#[doc = include_str!("scoring.md")]
pub mod scoring {}

#[doc = include_str!("batch.md")]
pub mod batch {}

#[doc = include_str!("security.md")]
pub mod security {}

#[doc = include_str!("formats.md")]
pub mod formats {}

#[doc = include_str!("python.md")]
pub mod python {}

#[doc = include_str!("performance.md")]
pub mod performance {}
