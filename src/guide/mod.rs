//! Guides: how exobench is used and measured, beyond the README. Each page
//! is a markdown file beside this one, shown by `cargo doc --open`.

#[doc = include_str!("performance.md")]
pub mod performance {}
