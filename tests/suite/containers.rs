//! The EUROBENCH container. `tests/test_plan.xml` runs twice: without
//! Docker (the entry points made by `exobench entry-points`, as the image's
//! build makes them; the same commands, the same folders), and in the image
//! itself with `docker run`, locked down, as the image's user and as any
//! UID. Then a bad input in the image, a batch in the image on a read-only
//! root, the image's labels and content, and the Dockerfiles.
//!
//! The image is built from `src/batch/deploy/Dockerfile.prebuilt` around
//! the binary this test run has compiled, on the base named by
//! `EXOBENCH_BASE` (default `exobench-base:bookworm`, which
//! `src/batch/deploy/local_base.sh` makes and `.ci/run` runs). Without a
//! Docker engine or that base, the Docker tests print why and skip.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use exobench::config::pi_definition::{load_definitions, Definition};
use exobench::pi::PiFile;

use super::common::{tmp, TempDir};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_exobench"))
}

fn defs() -> BTreeMap<String, Definition> {
    load_definitions(&root().join("pi_definitions")).unwrap()
}

/// One `<test .../>` of a EUROBENCH test plan.
struct PlanTest {
    /// The entry point, as the plan names it (`./run_pi_cadence`).
    entry: String,
    /// The PI id.
    pi: String,
    /// The command's arguments, with `/in/...` and `/out` as in the image.
    params: Vec<String>,
    input: PathBuf,
    expected: PathBuf,
}

/// The tests of a EUROBENCH test plan (attributes in double quotes, each
/// element closed by `/>`: the plan is the project's own file).
fn plan(path: &Path) -> Vec<PlanTest> {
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
        let entry = attrs["pi_name"].clone();
        out.push(PlanTest {
            pi: entry.trim_start_matches("./run_").to_owned(),
            entry,
            params: attrs["parameters"]
                .split_whitespace()
                .map(str::to_owned)
                .collect(),
            input: root().join(&attrs["input_folder"]),
            expected: root().join(&attrs["output_folder"]),
        });
        rest = &body[end..];
    }
    out
}

/// Checks what a test wrote in `out`: one file, `<pi>.yaml`, whose values
/// are the expected file's within the PI's tolerance (its definition's, or
/// the documented default).
fn check_output(t: &PlanTest, out: &Path, defs: &BTreeMap<String, Definition>, how: &str) {
    let produced: Vec<PathBuf> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(produced.len(), 1, "{how} {}: {produced:?}", t.pi);
    let name = produced[0].file_name().unwrap().to_owned();
    assert_eq!(name.to_string_lossy(), format!("{}.yaml", t.pi), "{how}");
    let got = PiFile::read(&produced[0]).unwrap().value;
    let want = PiFile::read(&t.expected.join(&name)).unwrap().value;
    let tol = defs[&t.pi].tolerance();
    if let Some(why) = got.mismatch(&want, &tol) {
        panic!("{how} {}: {why}", t.pi);
    }
}

#[test]
fn the_test_plan_runs_without_docker_and_matches_the_expected_outputs() {
    let dir = tmp();
    let image = dir.path().join("image");
    // The image's entry points, by the command the Dockerfiles run.
    let o = Command::new(bin())
        .current_dir(root())
        .args(["entry-points".as_ref(), image.as_os_str()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let tests = plan(&root().join("tests/test_plan.xml"));
    let defs = defs();
    let mut planned: Vec<String> = Vec::new();
    for (k, t) in tests.iter().enumerate() {
        let out = dir.path().join(format!("out_{k}"));
        std::fs::create_dir_all(&out).unwrap();
        let args: Vec<PathBuf> = t
            .params
            .iter()
            .map(|a| match a.strip_prefix("/in/") {
                Some(f) => t.input.join(f),
                None if a == "/out" => out.clone(),
                None => PathBuf::from(a),
            })
            .collect();
        let o = Command::new(image.join(t.entry.trim_start_matches("./")))
            .current_dir(root())
            .args(&args)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{}: {}",
            t.pi,
            String::from_utf8_lossy(&o.stderr)
        );
        check_output(t, &out, &defs, "without Docker");
        planned.push(t.pi.clone());
    }
    // Every PI of the definitions is in the plan and has its entry point.
    planned.sort();
    let ids: Vec<String> = defs.keys().cloned().collect();
    assert_eq!(planned, ids);
    for id in ids
        .iter()
        .map(|id| format!("run_{id}"))
        .chain(["run_pi".into()])
    {
        let link = image.join(&id);
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink(),
            "{id}"
        );
    }
    // `run_pi <pi> ...` is `exobench pi <pi> ...` too.
    let t = tests.iter().find(|t| t.pi == "pi_cadence").unwrap();
    let out = dir.path().join("out_run_pi");
    std::fs::create_dir_all(&out).unwrap();
    let o = Command::new(image.join("run_pi"))
        .arg(&t.pi)
        .arg(t.input.join(t.params[0].trim_start_matches("/in/")))
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    check_output(t, &out, &defs, "run_pi");
}

/// The image the Docker tests run: built once per test run.
struct Image {
    /// Its id (`sha256:...`).
    id: String,
}

/// The tag the tests build.
const TAG: &str = "exobench:test";

/// The image, or `None` after printing why the Docker tests skip.
fn image() -> Option<&'static Image> {
    static IMAGE: OnceLock<Result<Image, String>> = OnceLock::new();
    match IMAGE.get_or_init(build_image) {
        Ok(i) => Some(i),
        Err(why) => {
            super::skip::skip(
                &format!("a Docker engine and the base image ({why})"),
                super::skip::INSTALL,
            );
            None
        }
    }
}

fn docker() -> Command {
    let mut c = Command::new("docker");
    // The daemon's own builder: no buildx plugin needed.
    c.env("DOCKER_BUILDKIT", "0");
    c
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).trim().to_owned()
}

/// Builds [`TAG`] from `Dockerfile.prebuilt`, the staged tree holding the
/// binary of this test run.
fn build_image() -> Result<Image, String> {
    match docker()
        .args(["version", "--format", "{{.Server.Version}}"])
        .output()
    {
        Ok(o) if o.status.success() => {}
        Ok(o) => return Err(format!("no Docker engine answers ({})", text(&o.stderr))),
        Err(e) => return Err(format!("no docker command ({e})")),
    }
    let base = std::env::var("EXOBENCH_BASE").unwrap_or_else(|_| "exobench-base:bookworm".into());
    let o = docker().args(["image", "inspect", &base]).output().unwrap();
    if !o.status.success() {
        return Err(format!(
            "no base image {base} (make it with `sh src/batch/deploy/local_base.sh {base}`, \
             as .ci/run does, or set EXOBENCH_BASE)"
        ));
    }
    let Ok(font) = exobench::figure::font() else {
        return Err("no TrueType font to put in the image (install fonts-dejavu-core)".into());
    };
    // The staged tree: the image's root, as Dockerfile.prebuilt describes it.
    let ctx = tmp();
    let put = |rel: &str, from: &Path| {
        let to = ctx.path().join(rel);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(from, &to).unwrap();
    };
    put("usr/local/bin/exobench", &bin());
    put("usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", font);
    for folder in ["pi_definitions", "protocols", "testbeds"] {
        for e in std::fs::read_dir(root().join(folder)).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() {
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                put(&format!("exobench/{folder}/{name}"), &p);
            }
        }
    }
    let o = docker()
        .arg("build")
        .arg("--quiet")
        .arg("--file")
        .arg(root().join("src/batch/deploy/Dockerfile.prebuilt"))
        .args(["--build-arg", &format!("BASE={base}")])
        .args([
            "--build-arg",
            &format!("EXOBENCH_VERSION={}", exobench::version::VERSION),
        ])
        .args([
            "--build-arg",
            &format!("EXOBENCH_COMMIT={}", exobench::version::COMMIT),
        ])
        .args(["--tag", TAG])
        .arg(ctx.path())
        .output()
        .unwrap();
    if !o.status.success() {
        // An engine that answers but cannot build is a failure, not a skip.
        panic!("docker build: {}\n{}", text(&o.stdout), text(&o.stderr));
    }
    let id = inspect("{{.Id}}");
    Ok(Image { id })
}

/// A field of the built image.
fn inspect(format: &str) -> String {
    let o = docker()
        .args(["image", "inspect", "--format", format, TAG])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    text(&o.stdout)
}

/// `docker run` as a facility runs other people's containers: no network,
/// no capabilities, no privilege gain, a read-only root, bounded memory and
/// processes; `mounts` are (host folder, container folder, read-only).
fn run(
    user: Option<&str>,
    mounts: &[(&Path, &str, bool)],
    env: &[(&str, &str)],
    args: &[&str],
) -> Output {
    let mut c = docker();
    c.args([
        "run",
        "--rm",
        "--read-only",
        "--network",
        "none",
        "--cap-drop",
        "ALL",
    ])
    .args([
        "--security-opt",
        "no-new-privileges",
        "--memory",
        "512m",
        "--pids-limit",
        "64",
    ]);
    if let Some(u) = user {
        c.args(["--user", u]);
    }
    for (host, inside, ro) in mounts {
        let spec = format!(
            "{}:{inside}{}",
            host.display(),
            if *ro { ":ro" } else { "" }
        );
        c.args(["--volume", &spec]);
    }
    for (k, v) in env {
        c.args(["--env", &format!("{k}={v}")]);
    }
    c.arg(TAG).args(args).output().unwrap()
}

/// An output folder any UID can write, as a facility makes for a container.
fn out_dir(dir: &TempDir, name: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.path().join(name);
    std::fs::create_dir_all(&p).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o777)).unwrap();
    p
}

/// The image's user, and an arbitrary one with no entry in its passwd.
const USERS: [(Option<&str>, u32); 2] = [(None, 65532), (Some("4242:4242"), 4242)];

#[test]
fn the_image_runs_the_test_plan_locked_down_as_its_user_and_as_any_uid() {
    use std::os::unix::fs::MetadataExt;
    let Some(_) = image() else { return };
    let defs = defs();
    let dir = tmp();
    for (user, uid) in USERS {
        for (k, t) in plan(&root().join("tests/test_plan.xml")).iter().enumerate() {
            let out = out_dir(&dir, &format!("out_{uid}_{k}"));
            let mut args = vec![t.entry.as_str()];
            args.extend(t.params.iter().map(String::as_str));
            let o = run(
                user,
                &[(&t.input, "/in", true), (&out, "/out", false)],
                &[],
                &args,
            );
            let how = format!("docker run --user {user:?}");
            assert!(o.status.success(), "{how} {}: {}", t.pi, text(&o.stderr));
            check_output(t, &out, &defs, &how);
            let written = out.join(format!("{}.yaml", t.pi));
            assert_eq!(std::fs::metadata(&written).unwrap().uid(), uid, "{how}");
        }
    }
}

#[test]
fn a_bad_input_fails_in_the_image_with_a_clear_error_and_writes_nothing() {
    let Some(_) = image() else { return };
    let dir = tmp();
    let input = dir.path().join("in");
    std::fs::create_dir_all(&input).unwrap();
    let name = "subject_01_cond_02_run_01_phase.csv";
    let good =
        std::fs::read_to_string(root().join("tests/data/trial_pi_small/input").join(name)).unwrap();
    // Line 5 (the fourth record): its estimate is not a number.
    let mut lines: Vec<String> = good.lines().map(str::to_owned).collect();
    let fields: Vec<&str> = lines[4].split(';').collect();
    lines[4] = format!("{};{};0.9x", fields[0], fields[1]);
    std::fs::write(input.join(name), lines.join("\n") + "\n").unwrap();
    let out = out_dir(&dir, "out");
    for (user, _) in USERS {
        let param = format!("/in/{name}");
        let o = run(
            user,
            &[(&input, "/in", true), (&out, "/out", false)],
            &[],
            &["./run_pi_phase_accuracy", &param, "/out"],
        );
        let err = text(&o.stderr);
        assert!(!o.status.success(), "{user:?}: a bad input succeeded");
        assert_eq!(o.status.code(), Some(1), "{user:?}: {err}");
        assert!(
            err.starts_with("error: ")
                && err.contains(&format!("/in/{name}:5"))
                && err.contains("phase_estimate"),
            "{user:?}: {err}"
        );
        assert_eq!(
            std::fs::read_dir(&out).unwrap().count(),
            0,
            "nothing written"
        );
    }
    // A missing input (exit 1) and a PI that is not defined (a usage
    // error, exit 2): the name said.
    for (args, named, code) in [
        (
            &["./run_pi_cadence", "/in/absent.yaml", "/out"][..],
            "absent.yaml",
            1,
        ),
        (
            &["./run_pi", "pi_nothing", "/in/x.csv", "/out"],
            "pi_nothing",
            2,
        ),
    ] {
        let o = run(None, &[(&out, "/out", false)], &[], args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(named), "{args:?}: {err}");
    }
}

#[test]
fn a_batch_runs_in_the_image_on_a_read_only_root_and_records_the_image() {
    let Some(img) = image() else { return };
    let dir = tmp();
    // One lab's standardized runs, as a submission.
    let sub = dir.path().join("subs/lab_x/fsm");
    std::fs::create_dir_all(&sub).unwrap();
    for e in std::fs::read_dir(root().join("tests/data/trial_pi_small/input")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, sub.join(p.file_name().unwrap())).unwrap();
    }
    std::fs::write(
        sub.join("submission.yaml"),
        "lab: Lab X\ntestbed: wearable_walker\nprotocol: exosmooth\ncontroller: fsm\nestimator: fsr\n",
    )
    .unwrap();
    let out = out_dir(&dir, "out");
    let subs = dir.path().join("subs");
    let o = run(
        Some("4242:4242"),
        &[(&subs, "/in", true), (&out, "/out", false)],
        &[("EXOBENCH_IMAGE", &img.id)],
        &["exobench", "batch", "/in", "--out", "/out"],
    );
    assert!(
        o.status.success(),
        "batch: {}\n{}",
        text(&o.stdout),
        text(&o.stderr)
    );
    let result = out.join("submissions/lab_x/fsm/subject_01_cond_02_run_01/result.json");
    let r: serde_json::Value = serde_json::from_slice(
        &std::fs::read(&result).unwrap_or_else(|e| panic!("{}: {e}", result.display())),
    )
    .unwrap();
    assert_eq!(r["provenance"]["image"], img.id.as_str());
    assert!(!r["scores"].as_array().unwrap().is_empty());
    assert!(
        out.join("leaderboard/exosmooth_1.0.csv").is_file(),
        "no leaderboard"
    );
    let failures = std::fs::read_to_string(out.join("failures.csv")).unwrap();
    assert_eq!(failures.lines().count(), 1, "{failures}");
    // Without the variable, a result says it came from an image it cannot name.
    let out2 = out_dir(&dir, "out2");
    let o = run(
        None,
        &[(&subs, "/in", true), (&out2, "/out", false)],
        &[],
        &["exobench", "batch", "/in", "--out", "/out"],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(
        &std::fs::read(out2.join(result.strip_prefix(&out).unwrap())).unwrap(),
    )
    .unwrap();
    assert_eq!(r["provenance"]["image"], "unknown");
}

#[test]
fn the_image_is_lean_labelled_and_unprivileged() {
    let Some(_) = image() else { return };
    let labels: BTreeMap<String, String> =
        serde_json::from_str(&inspect("{{json .Config.Labels}}")).unwrap();
    assert_eq!(
        labels["org.opencontainers.image.version"],
        exobench::version::VERSION
    );
    assert_eq!(
        labels["org.opencontainers.image.revision"],
        exobench::version::COMMIT
    );
    assert_eq!(inspect("{{.Config.User}}"), "65532:65532");
    assert_eq!(inspect("{{.Config.WorkingDir}}"), "/exobench");
    // No shell to exec into.
    let o = run(None, &[], &[], &["/bin/sh", "-c", "true"]);
    assert!(!o.status.success(), "the image has a shell");
    // The binary in it is this build.
    let o = run(None, &[], &[], &["exobench", "--version"]);
    assert!(
        text(&o.stdout).contains(exobench::version::BUILD),
        "{}",
        text(&o.stdout)
    );
    let size: f64 = inspect("{{.Size}}").parse().unwrap();
    let binary = std::fs::metadata(bin()).unwrap().len() as f64;
    eprintln!(
        "image {TAG}: {:.1} MB, of which the binary {:.1} MB",
        size / 1e6,
        binary / 1e6
    );
}

/// The non-comment lines of a Dockerfile.
fn instructions(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .replace("\\\n", " ")
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(str::to_owned)
        .collect()
}

#[test]
fn the_dockerfiles_build_as_ci_does_and_share_one_runtime_stage() {
    let deploy = root().join("src/batch/deploy");
    let lines = instructions(&deploy.join("Dockerfile"));
    let froms: Vec<usize> = (0..lines.len())
        .filter(|&i| lines[i].starts_with("FROM "))
        .collect();
    assert_eq!(froms.len(), 2, "a two-stage build");
    // Both bases are build arguments, defaulting to public images.
    for (arg, base) in [
        ("BUILDER", "rust:"),
        ("BASE", "gcr.io/distroless/cc-debian12"),
    ] {
        let l = lines
            .iter()
            .find(|l| l.starts_with(&format!("ARG {arg}=")))
            .unwrap_or_else(|| panic!("ARG {arg}"));
        assert!(l.contains(base), "{l}");
    }
    assert!(lines[froms[0]].starts_with("FROM ${BUILDER}"));
    assert!(lines[froms[1]].starts_with("FROM ${BASE}"));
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
    // What the build stage copies exists.
    for l in &lines[..froms[1]] {
        if let Some(c) = l.strip_prefix("COPY ") {
            let parts: Vec<&str> = c.split_whitespace().collect();
            for src in &parts[..parts.len() - 1] {
                assert!(
                    root().join(src).exists(),
                    "COPY {src}: not in the repository"
                );
            }
        }
    }
    // The runtime stage is Dockerfile.prebuilt's, which CI builds and runs,
    // line for line but for where its files come from.
    let prebuilt = instructions(&deploy.join("Dockerfile.prebuilt"));
    let runtime = |ls: &[String]| -> Vec<String> {
        let from = ls.iter().rposition(|l| l.starts_with("FROM ")).unwrap();
        ls[from..]
            .iter()
            .filter(|l| !l.starts_with("COPY "))
            .cloned()
            .collect()
    };
    assert_eq!(runtime(&lines), runtime(&prebuilt));
    assert_eq!(runtime_copies(&lines), ["COPY --from=build /stage/ /"]);
    assert_eq!(runtime_copies(&prebuilt), ["COPY . /"]);
    // A non-root user runs it, and its command fetches nothing.
    let user = lines
        .iter()
        .rev()
        .find_map(|l| l.strip_prefix("USER "))
        .expect("a USER");
    assert!(
        !user.starts_with("root") && !user.starts_with("0:") && user != "0",
        "{user}"
    );
    let cmd = lines
        .iter()
        .rev()
        .find_map(|l| l.strip_prefix("CMD "))
        .expect("a CMD");
    for word in ["curl", "wget", "git ", "pip", "cargo"] {
        assert!(!cmd.contains(word), "{cmd}");
    }
    assert!(cmd.contains("exobench"));
    // The build context leaves out what is built or written here.
    let ignore = std::fs::read_to_string(deploy.join("Dockerfile.dockerignore")).unwrap();
    assert!(ignore.lines().any(|l| l.trim() == "target"));
}

/// The COPY lines of a Dockerfile's last stage.
fn runtime_copies(lines: &[String]) -> Vec<String> {
    let from = lines.iter().rposition(|l| l.starts_with("FROM ")).unwrap();
    lines[from..]
        .iter()
        .filter(|l| l.starts_with("COPY "))
        .cloned()
        .collect()
}
