//! Build facts compiled into the binary: the commit it was built from (and
//! whether the sources differed from it), the compiler, and the table of the
//! default protocol, testbeds and PI definitions that `src/defaults.rs`
//! embeds, so a binary run from any folder has them.

use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

/// Folders whose YAML files are built in.
const DEFAULT_DIRS: [&str; 3] = ["protocols", "testbeds", "pi_definitions"];

/// What the binary is built from: a change here changes the binary; the
/// dirty flag looks only at these.
const SOURCES: [&str; 7] = [
    "src",
    "protocols",
    "testbeds",
    "pi_definitions",
    "Cargo.toml",
    "Cargo.lock",
    "build.rs",
];

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_owned())
}

fn main() {
    let dir = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    for s in SOURCES {
        println!("cargo:rerun-if-changed={s}");
    }
    // A container build has no .git: it passes the commit in.
    println!("cargo:rerun-if-env-changed=EXOBENCH_COMMIT");
    let (commit, dirty) = match std::env::var("EXOBENCH_COMMIT") {
        Ok(c) if !c.is_empty() => (c, String::from("false")),
        _ => match git(&["rev-parse", "HEAD"]) {
            Some(c) => {
                // A new commit or branch reruns this script (only files that
                // exist: a missing one would rerun it, and rebuild, every time).
                if let Some(g) = git(&["rev-parse", "--git-dir"]) {
                    let g = Path::new(&dir).join(g);
                    let mut watch = vec![g.join("HEAD"), g.join("packed-refs")];
                    if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"]) {
                        watch.push(g.join(r));
                    }
                    for w in watch.iter().filter(|w| w.exists()) {
                        println!("cargo:rerun-if-changed={}", w.display());
                    }
                }
                let mut args = vec!["status", "--porcelain", "--untracked-files=no", "--"];
                args.extend(SOURCES);
                let dirty =
                    git(&args).map_or("unknown".to_owned(), |s| (!s.is_empty()).to_string());
                (c, dirty)
            }
            None => ("unknown".to_owned(), "unknown".to_owned()),
        },
    };
    println!("cargo:rustc-env=EXOBENCH_COMMIT={commit}");
    println!("cargo:rustc-env=EXOBENCH_DIRTY={dirty}");
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".to_owned());
    let version = Command::new(&rustc)
        .arg("--version")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
        .unwrap_or_else(|| "rustc (unknown version)".to_owned());
    println!("cargo:rustc-env=EXOBENCH_RUSTC={version}");
    let mark = if dirty == "true" { "-dirty" } else { "" };
    println!(
        "cargo:rustc-env=EXOBENCH_BUILD={} (commit {commit}{mark}, {version})",
        std::env::var("CARGO_PKG_VERSION").unwrap_or_default()
    );

    let mut table = String::from("/// The built-in files: (name, text).\n");
    table.push_str("pub const FILES: &[(&str, &str)] = &[\n");
    for d in DEFAULT_DIRS {
        let mut names: Vec<String> = std::fs::read_dir(Path::new(&dir).join(d))
            .unwrap_or_else(|e| panic!("{d}/: {e}"))
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".yaml"))
            .collect();
        names.sort();
        for n in names {
            let _ = writeln!(
                table,
                "    (\"{d}/{n}\", include_str!(concat!(env!(\"CARGO_MANIFEST_DIR\"), \"/{d}/{n}\"))),"
            );
        }
    }
    table.push_str("];\n");
    let out = Path::new(&std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("defaults.rs");
    std::fs::write(&out, table).unwrap_or_else(|e| panic!("{}: {e}", out.display()));
}
