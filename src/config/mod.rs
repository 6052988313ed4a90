//! Configuration as data, one home: testbeds ([`testbed`],
//! `testbeds/*.yaml`) with their ingest maps ([`ingest_map`]), protocols
//! ([`protocol`], `protocols/*.yaml`), PI definitions ([`pi_definition`],
//! `pi_definitions/*.yaml`) and what a reader may spend on one input
//! ([`limits`]).

pub mod ingest_map;
pub mod limits;
pub mod pi_definition;
pub mod protocol;
pub mod testbed;
