//! The EUROBENCH container: `tests/test_plan.xml` executed without Docker
//! (the image's entry points installed by the image's own script, the same
//! commands, the same folders), and the Dockerfile checked where it can be
//! without a Docker engine.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use exobench::pi::definition::load_definitions;
use exobench::pi::{PiFile, PiValue};

use super::common::tmp;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The `<test .../>` elements of a EUROBENCH test plan, as attribute maps.
fn plan(path: &Path) -> Vec<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut out = Vec::new();
    let mut rest = text.as_str();
    while let Some(i) = rest.find("<test ") {
        let body = &rest[i + 6..];
        let end = body.find("/>").expect("a <test> element ends with />");
        let mut attrs = BTreeMap::new();
        let mut s = &body[..end];
        while let Some(eq) = s.find("=\"") {
            let key = s[..eq].trim().to_owned();
            let v = &s[eq + 2..];
            let close = v.find('"').unwrap();
            attrs.insert(key, v[..close].to_owned());
            s = &v[close + 1..];
        }
        out.push(attrs);
        rest = &body[end..];
    }
    out
}

fn numbers(v: &PiValue) -> Vec<f64> {
    match v {
        PiValue::Scalar(x) => vec![*x],
        PiValue::Vector(v) => v.value.clone(),
        PiValue::Matrix(m) => m.value.concat(),
        PiValue::VectorOfVector { value, .. } => {
            value.iter().flat_map(|v| v.value.clone()).collect()
        }
        PiValue::VectorOfMatrix { value, .. } => {
            value.iter().flat_map(|m| m.value.concat()).collect()
        }
        PiValue::String(_) => Vec::new(),
    }
}

#[test]
fn the_test_plan_runs_without_docker_and_matches_the_expected_outputs() {
    let dir = tmp();
    let image = dir.path().join("image");
    // The image's entry points, by the command the Dockerfile runs.
    let o = std::process::Command::new("sh")
        .current_dir(root())
        .arg("src/batch/deploy/install_run_pi.sh")
        .arg(&image)
        .arg("pi_definitions")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_exobench"));
    let path = format!(
        "{}:{}",
        bin.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let tests = plan(&root().join("tests/test_plan.xml"));
    let defs = load_definitions(&root().join("pi_definitions")).unwrap();
    let mut planned: Vec<String> = Vec::new();
    for (k, t) in tests.iter().enumerate() {
        let pi = t["pi_name"].trim_start_matches("./run_").to_owned();
        let input = root().join(&t["input_folder"]);
        let expected = root().join(&t["output_folder"]);
        let out = dir.path().join(format!("out_{k}"));
        std::fs::create_dir_all(&out).unwrap();
        let args: Vec<PathBuf> = t["parameters"]
            .split_whitespace()
            .map(|a| match a.strip_prefix("/in/") {
                Some(f) => input.join(f),
                None if a == "/out" => out.clone(),
                None => PathBuf::from(a),
            })
            .collect();
        let o = std::process::Command::new(image.join(t["pi_name"].trim_start_matches("./")))
            .current_dir(&image)
            .args(&args)
            .env("PATH", &path)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{pi}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let produced: Vec<PathBuf> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        assert_eq!(produced.len(), 1, "{pi}: {produced:?}");
        let name = produced[0].file_name().unwrap().to_owned();
        assert_eq!(name.to_string_lossy(), format!("{pi}.yaml"));
        let got = numbers(&PiFile::read(&produced[0]).unwrap().value);
        let want = numbers(&PiFile::read(&expected.join(&name)).unwrap().value);
        assert_eq!(got.len(), want.len(), "{pi}");
        for (a, b) in got.iter().zip(&want) {
            let same = (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-9 * (1.0 + b.abs());
            assert!(same, "{pi}: {a} vs {b}");
        }
        planned.push(pi);
    }
    // Every PI of the definitions is in the plan and has its entry point.
    planned.sort();
    let ids: Vec<String> = defs.keys().cloned().collect();
    assert_eq!(planned, ids);
    for id in &ids {
        assert!(image.join(format!("run_{id}")).exists(), "run_{id}");
    }
}

#[test]
fn the_dockerfile_builds_as_ci_does_and_runs_unprivileged() {
    let deploy = root().join("src/batch/deploy");
    let text = std::fs::read_to_string(deploy.join("Dockerfile")).unwrap();
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .collect();
    let froms: Vec<usize> = (0..lines.len())
        .filter(|&i| lines[i].starts_with("FROM "))
        .collect();
    assert!(froms.len() >= 2, "a multi-stage build");
    // The image's binary is built with the profile of the README's test
    // command (which CI runs), so CI has compiled what the image ships
    // without a second build: `--release` in both, nothing that changes
    // the build beyond `--locked`.
    let builds: Vec<&str> = lines
        .iter()
        .filter_map(|l| l.strip_prefix("RUN "))
        .filter(|c| c.starts_with("cargo "))
        .collect();
    assert_eq!(builds, ["cargo build --release --locked --bin exobench"]);
    let ci = std::fs::read_to_string(root().join(".ci/run")).unwrap();
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    assert!(
        ci.lines().any(|l| l.trim() == "cargo test --release"),
        ".ci/run"
    );
    assert!(readme.contains("cargo test --release"), "README");
    // What build.rs reads (no .git in the image) is passed in.
    assert!(lines.iter().any(|l| l.starts_with("ARG EXOBENCH_COMMIT")));
    // A non-root user runs the image.
    let user = lines
        .iter()
        .rev()
        .find_map(|l| l.strip_prefix("USER "))
        .expect("a USER");
    assert!(user != "root" && user != "0", "{user}");
    // What it copies exists; the runtime stage fetches nothing when it runs.
    for l in &lines {
        if let Some(c) = l.strip_prefix("COPY ") {
            if c.starts_with("--from") {
                continue;
            }
            let parts: Vec<&str> = c.split_whitespace().collect();
            for src in &parts[..parts.len() - 1] {
                assert!(
                    root().join(src).exists(),
                    "COPY {src}: not in the repository"
                );
            }
        }
    }
    let runtime = &lines[*froms.last().unwrap()..];
    let cmd = runtime
        .iter()
        .find_map(|l| {
            l.strip_prefix("CMD ")
                .or_else(|| l.strip_prefix("ENTRYPOINT "))
        })
        .expect("a CMD");
    for word in ["curl", "wget", "git ", "pip", "cargo"] {
        assert!(!cmd.contains(word), "{cmd}");
    }
    assert!(cmd.contains("exobench"));
    // The build context leaves out what is built or written here.
    let ignore = std::fs::read_to_string(deploy.join("Dockerfile.dockerignore")).unwrap();
    assert!(ignore.lines().any(|l| l.trim() == "target"));
}
