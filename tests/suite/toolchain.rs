//! The stated toolchain is the real one: `rust-version` in Cargo.toml is at
//! least what every package of this platform's resolved build declares.

use std::collections::BTreeSet;

fn version(s: &str) -> (u64, u64, u64) {
    let mut it = s.split('.').map(|p| p.parse::<u64>().unwrap_or(0));
    (
        it.next().unwrap_or(0),
        it.next().unwrap_or(0),
        it.next().unwrap_or(0),
    )
}

#[test]
fn declared_rust_version_covers_every_resolved_package() {
    let host = String::from_utf8(
        std::process::Command::new(env!("CARGO"))
            .args(["-vV"])
            .output()
            .expect("cargo -vV")
            .stdout,
    )
    .unwrap();
    let host = host
        .lines()
        .find_map(|l| l.strip_prefix("host: "))
        .expect("cargo names its host");
    let out = std::process::Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--locked",
            "--filter-platform",
            host,
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // The resolved graph for this platform, not every entry of Cargo.lock.
    let resolved: BTreeSet<&str> = m["resolve"]["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["id"].as_str().unwrap())
        .collect();
    let packages = m["packages"].as_array().unwrap();
    let ours = packages
        .iter()
        .find(|p| p["name"] == "exobench")
        .expect("the exobench package");
    let declared = ours["rust_version"]
        .as_str()
        .expect("Cargo.toml declares rust-version");
    let mut above = Vec::new();
    let mut n = 0;
    for p in packages {
        if !resolved.contains(p["id"].as_str().unwrap()) {
            continue;
        }
        n += 1;
        if let Some(rv) = p["rust_version"].as_str() {
            if version(rv) > version(declared) {
                above.push(format!("{} {} needs {rv}", p["name"], p["version"]));
            }
        }
    }
    assert!(n > 50, "only {n} resolved packages: the graph was not read");
    assert!(
        above.is_empty(),
        "Cargo.toml says rust-version = {declared}, but: {}",
        above.join("; ")
    );
}

#[test]
fn version_names_the_commit_and_the_compiler() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
        .arg("--version")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.starts_with(&format!("exobench {}", env!("CARGO_PKG_VERSION"))),
        "{text}"
    );
    assert!(text.contains("commit "), "{text}");
    assert!(text.contains("rustc "), "{text}");
    assert_eq!(
        exobench::version::BUILD,
        text.trim().trim_start_matches("exobench ")
    );
    // In a checkout, the commit is the checkout's HEAD.
    let head = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output();
    if let Some(h) = head.ok().filter(|h| h.status.success()) {
        let head = String::from_utf8(h.stdout).unwrap();
        assert_eq!(exobench::version::COMMIT, head.trim());
    }
}

/// Every package as `cargo tree` resolves it with these edge kinds:
/// "name version" → its features.
fn resolved_features(edges: &str) -> std::collections::BTreeMap<String, String> {
    let out = std::process::Command::new(env!("CARGO"))
        .args([
            "tree", "--locked", "-e", edges, "--prefix", "none", "-f", "{p}|{f}",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .filter_map(|l| {
            let (p, f) = l.split_once('|')?;
            // "name v1.2.3 (path)" or "name v1.2.3 (*)": name and version.
            let mut w = p.split_whitespace();
            let id = format!("{} {}", w.next()?, w.next()?);
            Some((id, f.trim_end_matches(" (*)").to_owned()))
        })
        .filter(|(id, _)| !id.starts_with("exobench "))
        .collect()
}

/// The test command reuses every dependency the main command compiled:
/// no dev-dependency turns on a feature of a package the binary uses
/// (one did: `tempfile` turned on `bitflags/std`, and `cargo test`
/// compiled polars a second time).
#[test]
fn dev_dependencies_change_no_feature_of_the_binary_s_packages() {
    let normal = resolved_features("normal");
    let with_dev = resolved_features("normal,dev");
    assert!(normal.len() > 100, "{} packages", normal.len());
    let changed: Vec<String> = normal
        .iter()
        .filter(|(id, f)| with_dev.get(*id).is_some_and(|g| g != *f))
        .map(|(id, f)| format!("{id}: [{f}] becomes [{}]", with_dev[id]))
        .collect();
    assert!(changed.is_empty(), "{}", changed.join("; "));
}

/// polars without its lazy and streaming engines: none of the HTTP and
/// cloud-storage stack they brought is in the build.
#[test]
fn no_cloud_or_http_stack_is_built() {
    let normal = resolved_features("normal,build,dev");
    let names: Vec<&str> = normal
        .keys()
        .filter_map(|id| id.split_whitespace().next())
        .collect();
    assert!(names.contains(&"polars-core"), "{names:?}");
    for absent in [
        "object_store",
        "reqwest",
        "hyper",
        "hyper-rustls",
        "rustls",
        "ring",
        "h2",
        "polars-lazy",
        "polars-stream",
    ] {
        assert!(!names.contains(&absent), "{absent} is built");
    }
}
