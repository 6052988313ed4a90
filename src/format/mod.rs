//! The standardized trial format: file names, tolerant readers, strict
//! writers and validation.
//!
//! Read first: [`naming`] (what a file is), then [`table`] (CSV in and out),
//! [`trial`] (the typed CSV files of a run), [`events`] (gait events) and
//! [`info`] (subject and condition metadata).

pub mod atomic;
pub mod escape;
pub mod events;
pub mod folder;
pub mod info;
pub mod naming;
pub mod number;
pub mod table;
pub mod trial;
pub mod validate;
pub mod yaml;

pub use events::{EventKind, EventsEncoding, GaitEvent, GaitEvents, Side};
pub use info::{Condition, SubjectInfo};
pub use naming::TrialName;
pub use table::{read_csv, write_csv, CsvFile, Table, TimeColumn};
pub use trial::{
    read_joint_angles, read_standard, write_standard, AngleSource, AngleUnit, FileKind,
    StandardFile,
};
pub use validate::{Sampling, Tolerance};
