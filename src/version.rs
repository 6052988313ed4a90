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

/// What a result computed by this binary depends on: the build line, and
/// where the sources differed from the commit (or it is unknown) the
/// SHA-256 of the binary itself, so changed code never reuses old results.
pub fn build_digest() -> String {
    static D: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    D.get_or_init(|| {
        let exe = (DIRTY != "false")
            .then(|| std::env::current_exe().ok())
            .flatten()
            .and_then(|p| crate::digest::sha256_file(&p).ok())
            .unwrap_or_default();
        format!("{BUILD} {exe}")
    })
    .clone()
}
