//! The integration tests, in one binary so the suite links once.

mod suite;
