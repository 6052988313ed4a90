//! What this binary is: its version, the commit it was built from and the
//! compiler, fixed at build time (`build.rs`), never read from the folder
//! it runs in.

/// The package version.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The commit the binary was built from (`unknown` without git).
pub const COMMIT: &str = env!("EXOBENCH_COMMIT");

/// Whether the sources differed from [`COMMIT`]: `true`, `false` or `unknown`.
pub const DIRTY: &str = env!("EXOBENCH_DIRTY");

/// The compiler (`rustc --version`).
pub const RUSTC: &str = env!("EXOBENCH_RUSTC");

/// The build in one line, for `--version` and provenance:
/// `0.1.0 (commit 1a2b…[-dirty], rustc 1.95.0 (…))`.
pub const BUILD: &str = env!("EXOBENCH_BUILD");
