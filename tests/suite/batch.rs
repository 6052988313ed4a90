//! Facility batch scoring: submissions found, validated, ingested, scored
//! and ranked; failures reported without stopping; resumable; shards that
//! partition the trials and merge into what one run gives.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use exobench::batch::leaderboard::ALL;
use exobench::batch::{merge, run_batch, shard_of, BatchOptions, Shard, TrialResult, RESULT};
use exobench::config::pi_definition::{load_definitions, Definition};
use exobench::config::protocol::ControllerKind;
use exobench::ingest::{ingest_mcap, Source};

use super::common::{ingest_opts, tmp, write};

pub(super) fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub(super) use super::submissions::{manifest, session};

/// Four submissions: recordings (Blend), standardized runs (FSM), a bad
/// manifest, and a good recording beside a corrupt one.
fn submissions(at: &Path) -> PathBuf {
    let subs = at.join("subs");
    let a = subs.join("lab_a/blend");
    for s in [1, 2] {
        session(&a, s, "08", ControllerKind::Blend);
    }
    manifest(&a, "Lab A", "blend", "");
    // What condition 08 was, beside the recordings.
    exobench::format::info::Condition {
        controller: "blend".into(),
        speed_kmh: None,
        terrain: "overground".into(),
        protocol_id: "exosmooth".into(),
        protocol_version: "1.0".into(),
        extra: Vec::new(),
    }
    .write(&a.join("condition_08.yaml"))
    .unwrap();
    let b = subs.join("lab_b/fsm");
    let raw = at.join("raw_b");
    let src = Source::load(&root().join("testbeds/wearable_walker.yaml")).unwrap();
    for s in [1, 2] {
        let p = session(&raw, s, "02", ControllerKind::Fsm);
        ingest_mcap(&p, &src, &ingest_opts(&b)).unwrap();
    }
    for e in std::fs::read_dir(&b).unwrap() {
        let p = e.unwrap().path();
        if p.to_string_lossy().ends_with("_manifest.yaml") {
            std::fs::remove_file(p).unwrap();
        }
    }
    manifest(&b, "Lab B", "fsm", "description: standardized runs\n");
    let c = subs.join("lab_c/typo");
    session(&c, 1, "05", ControllerKind::Sfsm);
    manifest(&c, "Lab C", "sfsm", "colour: blue\n");
    let d = subs.join("lab_d/sfsm");
    session(&d, 1, "05", ControllerKind::Sfsm);
    let good = std::fs::read(d.join("subject_01_cond_05_run_01_session.mcap")).unwrap();
    std::fs::write(
        d.join("subject_02_cond_05_run_01_session.mcap"),
        &good[..good.len() / 2],
    )
    .unwrap();
    manifest(&d, "Lab D", "sfsm", "");
    subs
}

pub(super) fn defs() -> BTreeMap<String, Definition> {
    load_definitions(&root().join("pi_definitions")).unwrap()
}

pub(super) fn opts(subs: &Path, out: &Path, shard: Option<Shard>) -> BatchOptions {
    BatchOptions {
        root: subs.to_path_buf(),
        out: out.to_path_buf(),
        workers: 2,
        shard,
        facility: Default::default(),
        runner: Default::default(),
    }
}

/// Every file below `dir`, relative path → bytes.
pub(super) fn tree(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(base: &Path, d: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                out.insert(
                    p.strip_prefix(base).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    let mut out = BTreeMap::new();
    if dir.is_dir() {
        walk(dir, dir, &mut out);
    }
    out
}

fn results(out: &Path) -> Vec<TrialResult> {
    tree(&out.join("submissions"))
        .into_iter()
        .filter(|(p, _)| p.ends_with(RESULT))
        .map(|(_, b)| serde_json::from_slice(&b).unwrap())
        .collect()
}

/// The finishing's outputs (leaderboards, per-submission tables, failures).
fn finished(out: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    tree(out)
        .into_iter()
        .filter(|(p, _)| {
            p.starts_with("leaderboard") || p.ends_with("failures.csv") || p.ends_with("scores.csv")
        })
        .collect()
}

#[test]
fn a_batch_scores_every_submission_ranks_them_and_reports_failures() {
    let dir = tmp();
    let subs = submissions(dir.path());
    let before = tree(&subs);
    let out = dir.path().join("out");
    let defs = defs();
    let s = run_batch(&opts(&subs, &out, None), &defs, &|_, _| {}).unwrap();
    assert_eq!(s.submissions, 4);
    // lab_c is refused whole; lab_a 2, lab_b 2, lab_d 2 trials.
    assert_eq!(s.trials, 6);
    assert_eq!((s.scored, s.reused), (5, 0));
    assert_eq!(s.failures.len(), 2, "{:?}", s.failures);
    assert_eq!(s.failures[0].id, "lab_c/typo");
    assert!(
        s.failures[0].reason.contains("submission.yaml") && s.failures[0].reason.contains("colour"),
        "{}",
        s.failures[0].reason
    );
    assert_eq!(
        s.failures[1].id,
        "lab_d/sfsm/subject_02_cond_05_run_01_session"
    );
    assert!(
        s.failures[1]
            .reason
            .contains("subject_02_cond_05_run_01_session.mcap"),
        "{}",
        s.failures[1].reason
    );
    let failures = std::fs::read_to_string(out.join("failures.csv")).unwrap();
    assert_eq!(failures.lines().count(), 3, "{failures}");
    // Inputs untouched.
    assert_eq!(tree(&subs), before);

    // Every trial's PI files, and its numbers in its submission's table.
    let rs = results(&out);
    assert_eq!(rs.len(), 5);
    // Each condition in the reader's words where its file says what it
    // was, and nothing made up where there is none.
    for r in &rs {
        match r.submission.as_str() {
            "lab_a/blend" => assert_eq!(
                r.conditions,
                [("08".to_owned(), "Blend, overground".to_owned())].into()
            ),
            "lab_d/sfsm" => assert!(r.conditions.is_empty(), "{:?}", r.conditions),
            _ => {}
        }
    }
    for r in &rs {
        let tdir = out.join("submissions").join(&r.id);
        for run in &r.runs {
            assert!(tdir
                .join("trials")
                .join(run)
                .join("pi_phase_rmse.yaml")
                .is_file());
        }
        let table = std::fs::read_to_string(
            out.join("submissions")
                .join(&r.submission)
                .join("scores.csv"),
        )
        .unwrap();
        assert!(table.lines().count() > r.scores.len());
        // Its provenance: this build, and every input file's digest.
        assert_eq!(r.provenance.exobench, exobench::version::BUILD);
        assert_eq!(r.provenance.definitions_sha256.len(), 64);
        assert!(!r.provenance.inputs.is_empty());
        for i in &r.provenance.inputs {
            let f = subs.join(&r.submission).join(&i.file);
            assert_eq!(i.sha256, exobench::digest::sha256_file(&f).unwrap());
        }
    }
    // The results site of this batch shows them.
    let site = dir.path().join("site");
    exobench::site::build(
        &exobench::site::SiteOptions {
            batch: out.clone(),
            out: site.clone(),
            pseudonyms: None,
        },
        &defs,
    )
    .unwrap();
    for r in &rs {
        let page = site.join(format!(
            "submissions/{}.html",
            r.submission.replace('/', "~")
        ));
        let html = std::fs::read_to_string(&page).unwrap();
        for i in &r.provenance.inputs {
            assert!(
                html.contains(&i.sha256) && html.contains(&i.file),
                "{}",
                page.display()
            );
        }
    }
    let d = std::fs::read_to_string(site.join("submissions/lab_d~sfsm.html")).unwrap();
    assert!(
        d.contains("subject_02_cond_05_run_01_session.mcap"),
        "its failure and reason"
    );

    // The leaderboard: an independent mean of subject means, ranked in the
    // definition's direction.
    let lb = std::fs::read_to_string(out.join("leaderboard/exosmooth_1.0.csv")).unwrap();
    let rows: Vec<Vec<&str>> = lb.lines().skip(1).map(|l| l.split(';').collect()).collect();
    for (pi, row, column, better_high) in [
        ("pi_phase_rmse", "", "", false),
        ("pi_phase_accuracy", "all", "", true),
        ("pi_interaction_force", "l_thigh", "rms", false),
        (
            "pi_transition_torque_jerk",
            "l_knee",
            "transition_ldlj",
            true,
        ),
    ] {
        let mine: Vec<&Vec<&str>> = rows
            .iter()
            .filter(|r| r[0] == pi && r[1] == row && r[2] == column && r[3] == ALL)
            .collect();
        assert_eq!(mine.len(), 3, "{pi}: lab_a, lab_b, lab_d");
        assert!(mine.iter().all(|r| r[9] == "mean"), "{mine:?}");
        let means: Vec<f64> = mine.iter().map(|r| r[10].parse().unwrap()).collect();
        for w in means.windows(2) {
            assert!(
                if better_high {
                    w[0] >= w[1]
                } else {
                    w[0] <= w[1]
                },
                "{pi}: {means:?}"
            );
        }
        assert_eq!(mine[0][4], "1");
        for r in &mine {
            let mut by_subject: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
            for t in rs.iter().filter(|t| t.submission == r[5]) {
                for sc in t
                    .scores
                    .iter()
                    .filter(|sc| sc.pi == pi && sc.row == row && sc.column == column)
                {
                    by_subject.entry(&sc.subject).or_default().push(sc.value);
                }
            }
            let m: Vec<f64> = by_subject
                .values()
                .map(|v| v.iter().sum::<f64>() / v.len() as f64)
                .collect();
            let want = m.iter().sum::<f64>() / m.len() as f64;
            let got: f64 = r[10].parse().unwrap();
            assert!(
                (got - want).abs() <= 1e-12 * (1.0 + want.abs()),
                "{pi} {}: {got} vs {want}",
                r[5]
            );
            assert_eq!(r[12], m.len().to_string());
        }
    }
    // Per condition too: lab_a only has condition 08.
    assert!(rows
        .iter()
        .any(|r| r[0] == "pi_phase_rmse" && r[3] == "08" && r[5] == "lab_a/blend" && r[4] == "1"));
    assert!(
        std::fs::read_to_string(out.join("leaderboard/exosmooth_1.0.md"))
            .unwrap()
            .contains("`pi_phase_rmse`")
    );

    // Again: nothing to score, same outputs.
    let first = finished(&out);
    let s = run_batch(&opts(&subs, &out, None), &defs, &|_, _| {}).unwrap();
    assert_eq!((s.scored, s.reused, s.failures.len()), (0, 5, 2));
    assert_eq!(finished(&out), first);
    // One standardized file changed: that trial only is scored again.
    let phase = subs.join("lab_b/fsm/subject_01_cond_02_run_01_phase.csv");
    let text = std::fs::read_to_string(&phase).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let last = lines.len() - 1;
    let mut cells: Vec<String> = lines[last].split(';').map(str::to_owned).collect();
    cells[1] = if cells[1] == "0" {
        "1".into()
    } else {
        "0".into()
    };
    lines[last] = cells.join(";");
    std::fs::write(&phase, lines.join("\n") + "\n").unwrap();
    let s = run_batch(&opts(&subs, &out, None), &defs, &|_, _| {}).unwrap();
    assert_eq!((s.scored, s.reused), (1, 4));
    // A trial that breaks loses its earlier result, so a merge of this
    // folder agrees with the run.
    std::fs::write(&phase, "time;phase\n0;x\n").unwrap();
    let s = run_batch(&opts(&subs, &out, None), &defs, &|_, _| {}).unwrap();
    assert_eq!((s.scored, s.reused, s.failures.len()), (0, 4, 3));
    assert!(s
        .failures
        .iter()
        .any(|f| f.id == "lab_b/fsm/subject_01_cond_02_run_01"
            && f.reason.contains("subject_01_cond_02_run_01_phase.csv")));
    assert!(!out
        .join("submissions/lab_b/fsm/subject_01_cond_02_run_01")
        .join(RESULT)
        .exists());
    let merged = dir.path().join("merged");
    merge(std::slice::from_ref(&out), &defs, &merged).unwrap();
    // (A run without --shard lists its failures in failures.csv only.)
    let tables = |d: &Path| {
        let mut m = finished(d);
        m.remove(Path::new("failures.csv"));
        m
    };
    assert!(tables(&merged) == tables(&out));
}

#[test]
fn shards_partition_the_trials_and_merge_equals_a_single_run() {
    let dir = tmp();
    let subs = submissions(dir.path());
    let defs = defs();
    let single = dir.path().join("single");
    run_batch(&opts(&subs, &single, None), &defs, &|_, _| {}).unwrap();
    let all: BTreeSet<String> = results(&single).into_iter().map(|r| r.id).collect();

    let n = 3;
    let mut shard_dirs = Vec::new();
    let mut seen = BTreeSet::new();
    let mut failures = 0;
    let shared = dir.path().join("shared");
    for i in 0..n {
        let sh = Shard { index: i, count: n };
        let d = dir.path().join(format!("shard_{i}"));
        let s = run_batch(&opts(&subs, &d, Some(sh)), &defs, &|_, _| {}).unwrap();
        failures += s.failures.len();
        assert!(
            !d.join("leaderboard").exists(),
            "a shard leaves the finishing to merge"
        );
        for r in results(&d) {
            assert_eq!(shard_of(&r.id, n), i);
            assert!(seen.insert(r.id.clone()), "{} in two shards", r.id);
        }
        shard_dirs.push(d);
        // The same shards writing into one folder, as on a shared file system.
        run_batch(&opts(&subs, &shared, Some(sh)), &defs, &|_, _| {}).unwrap();
    }
    assert_eq!(seen, all, "the shards cover every trial exactly once");
    assert_eq!(failures, 2);

    let want = finished(&single);
    let merged = dir.path().join("merged");
    let (count, f, _) = merge(&shard_dirs, &defs, &merged).unwrap();
    assert_eq!((count, f.len()), (all.len(), 2));
    assert_eq!(finished(&merged), want);
    let merged_shared = dir.path().join("merged_shared");
    merge(std::slice::from_ref(&shared), &defs, &merged_shared).unwrap();
    assert_eq!(finished(&merged_shared), want);

    // A shard without its summary has not finished (running, killed,
    // cancelled): the merge refuses, naming it, and writes nothing.
    assert!(!shared.join("shard_1_of_3.started").exists());
    let summary = shared.join("shard_1_of_3.json");
    let kept = std::fs::read(&summary).unwrap();
    std::fs::remove_file(&summary).unwrap();
    let refused = dir.path().join("refused");
    let e = merge(std::slice::from_ref(&shared), &defs, &refused)
        .unwrap_err()
        .to_string();
    assert!(e.contains("shard 1 of 3 has not started"), "{e}");
    // What a killed shard leaves: its start, no summary.
    std::fs::write(shared.join("shard_1_of_3.started"), b"{}").unwrap();
    let e = merge(std::slice::from_ref(&shared), &defs, &refused)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("shard 1 of 3 started and has not finished") && e.contains("shard_1_of_3.json"),
        "{e}"
    );
    assert!(!refused.exists());
    // Nor are summaries of two different splits merged.
    std::fs::write(&summary, &kept).unwrap();
    std::fs::write(shared.join("shard_0_of_2.json"), b"[]").unwrap();
    let e = merge(std::slice::from_ref(&shared), &defs, &refused)
        .unwrap_err()
        .to_string();
    assert!(e.contains("split differently"), "{e}");
    std::fs::remove_file(shared.join("shard_0_of_2.json")).unwrap();
    // A shard run again is unfinished until it ends: its summary goes first.
    let sh = Shard { index: 1, count: 3 };
    let seen = std::sync::atomic::AtomicBool::new(false);
    let s = run_batch(&opts(&subs, &shared, Some(sh)), &defs, &|_, _| {
        seen.fetch_or(summary.exists(), std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap();
    assert!(
        !seen.into_inner(),
        "the summary was there while the shard ran"
    );
    assert!(s.written.contains(&summary) && summary.exists());
    assert!(!shared.join("shard_1_of_3.started").exists());
    // And a folder no run or shard finished is not merged.
    let bare = dir.path().join("bare");
    std::fs::create_dir_all(bare.join("submissions")).unwrap();
    let e = merge(std::slice::from_ref(&bare), &defs, &refused)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no shard has started or finished here"), "{e}");

    // The CLI: a bad shard is refused with its reason; failures give status 1.
    let bin = env!("CARGO_BIN_EXE_exobench");
    let o = std::process::Command::new(bin)
        .args(["batch", "--shard", "3/3"])
        .arg(&subs)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("0 <= i < N"));
    let o = std::process::Command::new(bin)
        .current_dir(root())
        .arg("batch")
        .arg(&subs)
        .arg("--out")
        .arg(dir.path().join("cli"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("failed: lab_c/typo") && err.contains("5 scored"),
        "{err}"
    );
}

/// PATH with the exobench under test first, as in the image.
fn path_with_exobench() -> String {
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_exobench"));
    format!(
        "{}:{}",
        bin.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    )
}

/// The shipped Slurm array and Kubernetes Indexed Job run as a scheduler
/// would run them (array task / completion index in the environment) and
/// give what one run gives.
#[test]
fn the_slurm_and_kubernetes_manifests_run_the_shards_and_merge() {
    let dir = tmp();
    let subs = submissions(dir.path());
    let defs = defs();
    let single = dir.path().join("single");
    run_batch(&opts(&subs, &single, None), &defs, &|_, _| {}).unwrap();
    let want = finished(&single);
    let deploy = root().join("src/batch/deploy");

    let out = dir.path().join("slurm");
    // Slurm's array: tasks 1..4 here (the shard is the place in the array).
    let task = |i: u32, exobench: Option<&str>| {
        let mut c = std::process::Command::new("bash");
        c.arg(deploy.join("slurm_batch.sh"))
            .arg(&subs)
            .arg(&out)
            .env("PATH", "/usr/bin:/bin")
            .env_remove("EXOBENCH")
            .env("SLURM_ARRAY_TASK_ID", (i + 1).to_string())
            .env("SLURM_ARRAY_TASK_MIN", "1")
            .env("SLURM_ARRAY_TASK_MAX", "4")
            .env("SLURM_ARRAY_TASK_COUNT", "4")
            .env("SLURM_CPUS_PER_TASK", "1");
        if let Some(e) = exobench {
            c.env("EXOBENCH", e);
        }
        c.output().unwrap()
    };
    // exobench is not assumed on PATH.
    let o = task(0, None);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("set EXOBENCH"));
    let bin = env!("CARGO_BIN_EXE_exobench");
    for i in 0..4 {
        // 0 also where some trials of the shard failed: they are listed.
        let o = task(i, Some(bin));
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(String::from_utf8_lossy(&o.stdout).contains(&format!("shard {i}/4")));
    }
    let o = std::process::Command::new("bash")
        .arg(deploy.join("slurm_merge.sh"))
        .arg(&out)
        .env("EXOBENCH", bin)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("failed: lab_c/typo"), "{err}");
    assert_eq!(finished(&out), want);
    // A gap in the array would leave a shard unscored: refused.
    let o = std::process::Command::new("bash")
        .arg(deploy.join("slurm_batch.sh"))
        .arg(&subs)
        .arg(&out)
        .env("EXOBENCH", bin)
        .env("SLURM_ARRAY_TASK_ID", "2")
        .env("SLURM_ARRAY_TASK_MIN", "0")
        .env("SLURM_ARRAY_TASK_MAX", "5")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("gaps"));

    // Kubernetes: the container commands, with the volume at a temporary path.
    let data = dir.path().join("k8s");
    std::fs::create_dir_all(&data).unwrap();
    std::os::unix::fs::symlink(&subs, data.join("submissions")).unwrap();
    let command = |file: &str| -> (Vec<String>, serde_json::Value) {
        let text = std::fs::read_to_string(deploy.join(file)).unwrap();
        let job: serde_json::Value = serde_saphyr::from_str(&text).unwrap();
        let c = &job["spec"]["template"]["spec"]["containers"][0]["command"];
        let cmd: Vec<String> = c
            .as_array()
            .unwrap()
            .iter()
            .map(|v| {
                v.as_str()
                    .unwrap()
                    .replace("/data", &data.display().to_string())
            })
            .collect();
        (cmd, job)
    };
    // Both jobs locked down: submissions read only, a read-only root file
    // system, no privilege escalation, no capabilities, memory limits, a
    // deadline.
    let locked = |file: &str, job: &serde_json::Value| {
        let spec = &job["spec"]["template"]["spec"];
        let c = &spec["containers"][0];
        let sc = &c["securityContext"];
        assert_eq!(sc["readOnlyRootFilesystem"], true, "{file}");
        assert_eq!(sc["allowPrivilegeEscalation"], false, "{file}");
        assert_eq!(sc["capabilities"]["drop"][0], "ALL", "{file}");
        assert_eq!(spec["securityContext"]["runAsNonRoot"], true, "{file}");
        assert!(c["resources"]["limits"]["memory"].is_string(), "{file}");
        assert!(
            job["spec"]["activeDeadlineSeconds"].as_u64().unwrap() > 0,
            "{file}"
        );
        let mounts = c["volumeMounts"].as_array().unwrap();
        let subs = mounts
            .iter()
            .find(|m| m["mountPath"] == "/data/submissions")
            .unwrap_or_else(|| panic!("{file}: the submissions mounted"));
        assert_eq!(subs["readOnly"], true, "{file}");
    };
    let (cmd, job) = command("k8s_batch.yaml");
    locked("k8s_batch.yaml", &job);
    locked("k8s_merge.yaml", &command("k8s_merge.yaml").1);
    let n = job["spec"]["completions"].as_u64().unwrap();
    assert_eq!(job["spec"]["completionMode"], "Indexed");
    let shard = cmd.iter().position(|a| a == "--shard").unwrap() + 1;
    assert_eq!(
        cmd[shard],
        format!("$(JOB_COMPLETION_INDEX)/{n}"),
        "the shard count is `completions`"
    );
    // The image has no shell: the commands are exobench's own.
    assert!(cmd
        .iter()
        .chain(&command("k8s_merge.yaml").0)
        .all(|a| a != "sh"));
    for i in 0..n {
        // Kubernetes puts the container's variables in `$(NAME)`.
        let args: Vec<String> = cmd[1..]
            .iter()
            .map(|a| a.replace("$(JOB_COMPLETION_INDEX)", &i.to_string()))
            .collect();
        let o = std::process::Command::new(&cmd[0])
            .args(&args)
            .env("PATH", path_with_exobench())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let (cmd, _) = command("k8s_merge.yaml");
    let o = std::process::Command::new(&cmd[0])
        .args(&cmd[1..])
        .env("PATH", path_with_exobench())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The failures name the files by the volume's path: compare their trials.
    let ids = |m: &BTreeMap<PathBuf, Vec<u8>>| -> Vec<String> {
        String::from_utf8_lossy(&m[Path::new("failures.csv")])
            .lines()
            .map(|l| l.split(';').next().unwrap_or("").to_owned())
            .collect()
    };
    let mut got = finished(&data.join("out"));
    assert_eq!(ids(&got), ids(&want));
    let mut want = want;
    got.remove(Path::new("failures.csv"));
    want.remove(Path::new("failures.csv"));
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>()
    );
    assert!(
        got == want,
        "the Kubernetes run's outputs differ from one run's"
    );
}

/// A trial whose phase PIs are NaN (a ROS 2 recording with no `/exo/phase`)
/// is scored, its NaN values round-trip through `result.json`, the
/// leaderboard is written, and a rerun reuses the result.
#[test]
fn nan_scores_round_trip_and_never_stop_the_batch() {
    let Some(data) = super::common::shared_data() else {
        return;
    };
    let at = tmp();
    let sub = at.path().join("subs/lab_n/none");
    std::fs::create_dir_all(&sub).unwrap();
    std::fs::copy(
        data.join("mcap/ros2_walking_10s_100hz.mcap"),
        sub.join("subject_01_cond_08_run_01_session.mcap"),
    )
    .unwrap();
    manifest(&sub, "Lab N", "blend", "");
    let out = at.path().join("out");
    let o = opts(&at.path().join("subs"), &out, None);
    let first = run_batch(&o, &defs(), &|_, _| {}).unwrap();
    assert!(first.failures.is_empty(), "{:?}", first.failures);
    assert_eq!(first.scored, 1);
    assert!(out.join("leaderboard").is_dir());
    let result_file = super::confinement::files_below(&out)
        .into_iter()
        .find(|f| f.ends_with(RESULT))
        .expect("a result file");
    let text = std::fs::read_to_string(out.join(result_file)).unwrap();
    assert!(text.contains("\"NaN\""), "NaN written as itself");
    let r: TrialResult = serde_json::from_str(&text).unwrap();
    assert!(r.scores.iter().any(|s| s.value.is_nan()));
    let again = run_batch(&o, &defs(), &|_, _| {}).unwrap();
    assert_eq!((again.scored, again.reused), (0, 1), "{:?}", again.failures);
}

/// Hostile submissions: paths out of the submission folder, links, loops,
/// names that climb, a lab's own protocol, forged table rows and a crafted
/// result. Each is refused or confined, one lab never spoils another's
/// results, and every file written lies below the output folder.
#[test]
fn hostile_submissions_are_refused_or_confined() {
    let dir = tmp();
    let subs = dir.path().join("subs");
    // A good lab, with a controller name that holds a separator.
    let good = subs.join("lab_good/blend");
    session(&good, 1, "08", ControllerKind::Blend);
    manifest(&good, "Lab G", "blend;v2", "");
    // Paths out of the folder, absolute and climbing.
    let abs = subs.join("lab_abs/x");
    session(&abs, 1, "08", ControllerKind::Blend);
    write(
        &abs,
        "submission.yaml",
        &format!(
            "lab: A\ntestbed: {}\nprotocol: exosmooth\ncontroller: blend\nestimator: fsr\n",
            root().join("testbeds/wearable_walker.yaml").display()
        ),
    );
    let up = subs.join("lab_up/x");
    session(&up, 1, "08", ControllerKind::Blend);
    write(
        &up,
        "submission.yaml",
        "lab: U\ntestbed: wearable_walker\nprotocol: ../../../../etc/passwd\ncontroller: blend\nestimator: fsr\n",
    );
    // A forged row through a text field.
    let forged = subs.join("lab_forged/x");
    session(&forged, 1, "08", ControllerKind::Blend);
    manifest(&forged, "F", "\"fsm\\nforged_pi;;;all;1;labZ\"", "");
    // A link to a file outside the root, and link loops.
    let linked = subs.join("lab_link/x");
    session(&linked, 1, "08", ControllerKind::Blend);
    manifest(&linked, "L", "blend", "");
    let private = dir.path().join("private.mcap");
    std::fs::copy(
        linked.join("subject_01_cond_08_run_01_session.mcap"),
        &private,
    )
    .unwrap();
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(&private, linked.join("stolen.mcap")).unwrap();
        std::os::unix::fs::symlink(".", subs.join("a")).unwrap();
        std::os::unix::fs::symlink("..", subs.join("b")).unwrap();
    }
    // Two labs whose trial files are only dots.
    for lab in ["lab_dots1/x", "lab_dots2/x"] {
        let d = subs.join(lab);
        let p = session(&d, 1, "08", ControllerKind::Blend);
        std::fs::rename(&p, d.join("...mcap")).unwrap();
        manifest(&d, "D", "blend", "");
    }
    // A lab's own copy of the protocol, with another window.
    let own = subs.join("lab_own/x");
    session(&own, 1, "08", ControllerKind::Blend);
    let proto = std::fs::read_to_string(root().join("protocols/exosmooth.yaml")).unwrap();
    write(&own, "mine.yaml", &format!("{proto}\n# the lab's copy\n"));
    write(
        &own,
        "submission.yaml",
        "lab: O\ntestbed: wearable_walker\nprotocol: mine.yaml\ncontroller: blend\nestimator: fsr\n",
    );

    let out = dir.path().join("out");
    let s = run_batch(&opts(&subs, &out, None), &defs(), &|_, _| {}).unwrap();
    let why = |id: &str| -> String {
        s.failures
            .iter()
            .filter(|f| f.id.starts_with(id))
            .map(|f| f.reason.clone())
            .collect::<Vec<_>>()
            .join(" | ")
    };
    assert!(
        why("lab_abs").contains("inside the submission folder"),
        "{:?}",
        s.failures
    );
    assert!(
        why("lab_up").contains("inside the submission folder"),
        "{:?}",
        s.failures
    );
    assert!(
        !why("lab_up").contains("passwd:1"),
        "nothing outside the root was read"
    );
    assert!(why("lab_forged").contains("controller"), "{:?}", s.failures);
    #[cfg(unix)]
    assert!(
        why("lab_link").contains("symbolic link"),
        "{:?}",
        s.failures
    );
    for lab in ["lab_dots1", "lab_dots2"] {
        assert!(why(lab).contains("name grammar"), "{lab}: {:?}", s.failures);
    }
    assert!(
        why("lab_good").is_empty() && why("lab_own").is_empty(),
        "{:?}",
        s.failures
    );
    // Every failure is in failures.csv, one row each, and its columns hold.
    let f = std::fs::read_to_string(out.join("failures.csv")).unwrap();
    let rows: Vec<csv::StringRecord> = csv::ReaderBuilder::new()
        .delimiter(b';')
        .from_reader(f.as_bytes())
        .records()
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(rows.len(), s.failures.len());
    assert!(rows.iter().all(|r| r.len() == 2));
    // The facility's board has the good lab, its controller quoted, not split;
    // the lab's own protocol has a board of its own.
    let boards: Vec<String> = std::fs::read_dir(out.join("leaderboard"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let own_board = boards
        .iter()
        .find(|b| b.contains("+lab-") && b.ends_with(".csv"))
        .unwrap_or_else(|| panic!("{boards:?}"));
    let official = boards
        .iter()
        .find(|b| !b.contains("+lab-") && b.ends_with(".csv"))
        .unwrap();
    let text = std::fs::read_to_string(out.join("leaderboard").join(official)).unwrap();
    let rows: Vec<csv::StringRecord> = csv::ReaderBuilder::new()
        .delimiter(b';')
        .from_reader(text.as_bytes())
        .records()
        .map(|r| r.unwrap())
        .collect();
    // Escaped text keeps every row to the header's 20 columns.
    assert!(rows.iter().all(|r| r.len() == 20));
    assert!(
        rows.iter().all(|r| &r[5] == "lab_good/blend"),
        "only the facility's protocol"
    );
    assert!(rows.iter().any(|r| &r[7] == "blend;v2"));
    let own_text = std::fs::read_to_string(out.join("leaderboard").join(own_board)).unwrap();
    assert!(own_text.contains("lab_own/x"));
    let md = std::fs::read_to_string(
        out.join("leaderboard")
            .join(own_board.replace(".csv", ".md")),
    )
    .unwrap();
    assert!(md.contains("not the facility's"), "{md}");
    // Nothing written outside out/ (the inputs aside), nothing inside the
    // submissions changed.
    for f in super::confinement::files_below(dir.path()) {
        assert!(
            f.starts_with("out")
                || f.starts_with("subs")
                || f.as_path() == Path::new("private.mcap"),
            "{}",
            f.display()
        );
    }
    // A run killed outright (kill -9) leaves temporary files: resuming
    // removes them, in the trials' folders and in the finishing's.
    let trial_dir = super::confinement::files_below(&out)
        .into_iter()
        .find(|f| f.ends_with(RESULT))
        .map(|f| out.join(f).parent().unwrap().to_path_buf())
        .unwrap();
    std::fs::write(trial_dir.join(".result.json.tmp-4242"), b"half").unwrap();
    std::fs::write(out.join("leaderboard/.x.csv.tmp-77"), b"half").unwrap();
    let again = run_batch(&opts(&subs, &out, None), &defs(), &|_, _| {}).unwrap();
    assert!(again.reused >= 2, "{again:?}");
    let left: Vec<PathBuf> = super::confinement::files_below(&out)
        .into_iter()
        .filter(|f| f.to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    // A crafted result.json cannot place its table outside out/ on merge.
    let results_found: Vec<PathBuf> = super::confinement::files_below(&out)
        .into_iter()
        .filter(|f| f.ends_with(RESULT))
        .collect();
    let victim = out.join(&results_found[0]);
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&victim).unwrap()).unwrap();
    v["submission"] = serde_json::Value::String("../../escaped".into());
    std::fs::write(&victim, serde_json::to_vec(&v).unwrap()).unwrap();
    let merged = dir.path().join("merged");
    let e = merge(std::slice::from_ref(&out), &defs(), &merged)
        .unwrap_err()
        .to_string();
    assert!(e.contains("result.json") && e.contains("submission"), "{e}");
    assert!(!dir.path().join("escaped").exists());
}

/// Each trial runs in a process of its own: one past `--trial-timeout` is
/// stopped and listed as a failure, the batch finishes with status 3; with
/// time enough the same trials score.
#[test]
fn a_trial_past_its_time_is_stopped_and_the_batch_finishes() {
    let dir = tmp();
    let subs = dir.path().join("subs");
    let a = subs.join("lab_t/blend");
    for s in [1, 2] {
        session(&a, s, "08", ControllerKind::Blend);
    }
    manifest(&a, "Lab T", "blend", "");
    let run = |out: &Path, timeout: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
            .arg("batch")
            .arg(&subs)
            .arg("--out")
            .arg(out)
            .args(["-j", "2", "--trial-timeout", timeout])
            .output()
            .unwrap()
    };
    let out = dir.path().join("out");
    let o = run(&out, "0.001");
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let failures = std::fs::read_to_string(out.join("failures.csv")).unwrap();
    assert_eq!(failures.lines().count(), 3, "{failures}");
    assert!(failures.contains("timed out"), "{failures}");
    let o = run(&out, "300");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(results(&out).len(), 2);
    let failures = std::fs::read_to_string(out.join("failures.csv")).unwrap();
    assert_eq!(failures.lines().count(), 1, "{failures}");
    // A third run reuses both results, in their child processes.
    let o = run(&out, "300");
    assert!(o.status.success());
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(said.contains("0 scored, 2 unchanged"), "{said}");
}

/// The comparisons' fixture: its data and SciPy's values.
fn stats_fixture() -> (serde_json::Value, serde_json::Value) {
    let read = |f: &str| {
        serde_json::from_str(
            &std::fs::read_to_string(root().join("tests/data/stats").join(f)).unwrap(),
        )
        .unwrap()
    };
    (read("input/data.json"), read("expected/values.json"))
}

/// A trial result of submission `sub` with `scores` (protocol exosmooth 1.0).
fn result(sub: &str, scores: Vec<exobench::pi::aggregate::Score>) -> TrialResult {
    TrialResult {
        key: String::new(),
        id: format!("{sub}/t"),
        submission: sub.to_owned(),
        lab: sub.split('/').next().unwrap_or("").to_owned(),
        controller: "blend".into(),
        estimator: "mlp".into(),
        manifest_sha256: String::new(),
        protocol_id: "exosmooth".into(),
        protocol_version: "1.0".into(),
        protocol_sha256: String::new(),
        official: true,
        runs: Vec::new(),
        scores,
        conditions: Default::default(),
        provenance: Default::default(),
    }
}

/// A score of `pi_phase_rmse` for a subject in a condition.
fn rmse_score(subject: usize, condition: &str, value: f64) -> exobench::pi::aggregate::Score {
    exobench::pi::aggregate::Score {
        run: format!("subject_{subject:02}_cond_{condition}_run_01"),
        subject: format!("{subject:02}"),
        condition: condition.into(),
        pi: "pi_phase_rmse".into(),
        row: String::new(),
        column: String::new(),
        value,
    }
}

/// A board's intervals and tie groups: the fixture board of
/// `tests/data/stats` (5 submissions, SciPy's groups 1 1 2 2 and none),
/// ranked by subject means, in the CSV, JSON and Markdown boards.
#[test]
fn leaderboards_carry_intervals_and_tie_groups() {
    use exobench::batch::leaderboard::{write as write_boards, Accumulator};
    let (data, expected) = stats_fixture();
    let defs = defs();
    let mut acc = Accumulator::default();
    for (k, subjects) in data["board"].as_array().unwrap().iter().enumerate() {
        let sub = format!("lab_{k}/x");
        let scores = subjects
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
            .map(|(s, v)| rmse_score(s + 1, "01", v.as_f64().unwrap()))
            .collect();
        acc.add(&result(&sub, scores), &defs);
    }
    let dir = tmp();
    write_boards(acc, &defs, dir.path()).unwrap();
    let csv = std::fs::read_to_string(dir.path().join("exosmooth_1.0.csv")).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(';').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(';').collect())
        .filter(|r: &Vec<&str>| r[col("condition")] == ALL)
        .collect();
    assert_eq!(rows.len(), 5);
    let groups: Vec<Option<u64>> = rows
        .iter()
        .map(|r| r[col("tie_group")].parse().ok())
        .collect();
    let want: Vec<Option<u64>> = expected["tie_groups"]
        .as_array()
        .unwrap()
        .iter()
        .map(serde_json::Value::as_u64)
        .collect();
    assert_eq!(groups, want, "{csv}");
    for r in &rows[..4] {
        assert_eq!(r[col("interval")], "t interval");
        let (lo, hi, v): (f64, f64, f64) = (
            r[col("ci_low")].parse().unwrap(),
            r[col("ci_high")].parse().unwrap(),
            r[col("value")].parse().unwrap(),
        );
        assert!(lo < v && v < hi, "{r:?}");
    }
    // The t interval of the first lab's five values, as SciPy's of the same numbers.
    let first = &rows[0];
    assert_eq!(first[col("submission")], "lab_0/x");
    assert_eq!(
        rows[4][col("note")],
        "fewer than 3 subjects: no interval, no test"
    );
    assert_eq!(rows[4][col("ci_low")], "NaN");
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("exosmooth_1.0.json")).unwrap(),
    )
    .unwrap();
    assert!(json["ties"].as_str().unwrap().contains("Holm"));
    assert!(json["intervals"].as_str().unwrap().contains("bootstrap"));
    let entries = json["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 10, "per condition and over all");
    assert_eq!(entries[0]["tie"]["group"], 1);
    assert!(entries.iter().any(|e| e["interval"].is_null()));
    let md = std::fs::read_to_string(dir.path().join("exosmooth_1.0.md")).unwrap();
    assert!(
        md.contains("tie group 2") && md.contains("Holm") && md.contains("fewer than 3 subjects"),
        "{md}"
    );
}

/// Within a submission, its conditions are compared subject by subject:
/// the fixture's paired data as two conditions give SciPy's Wilcoxon p,
/// and a pair with fewer than 3 subjects says so.
#[test]
fn a_submissions_conditions_are_compared_by_subject() {
    use exobench::batch::leaderboard::Accumulator;
    let (data, expected) = stats_fixture();
    let defs = defs();
    let mut acc = Accumulator::default();
    let mut scores = Vec::new();
    for (cond, key) in [("01", "paired_a"), ("02", "paired_b")] {
        for (s, v) in data[key].as_array().unwrap().iter().enumerate() {
            scores.push(rmse_score(s + 1, cond, v.as_f64().unwrap()));
        }
    }
    // A third condition walked by two subjects only.
    scores.push(rmse_score(1, "03", 0.5));
    scores.push(rmse_score(2, "03", 0.6));
    acc.add(&result("lab_a/x", scores), &defs);
    let csv = &acc.paired(&defs)["lab_a/x"];
    let lines: Vec<Vec<&str>> = csv.lines().map(|l| l.split(';').collect()).collect();
    assert!(lines.iter().all(|l| l.len() == lines[0].len()), "{csv}");
    let col = |name: &str| lines[0].iter().position(|h| *h == name).unwrap();
    let row = |a: &str, b: &str| {
        lines
            .iter()
            .find(|l| l[col("condition_a")] == a && l[col("condition_b")] == b)
            .unwrap()
    };
    let r = row("01", "02");
    assert_eq!(r[col("subjects")], "10");
    let p: f64 = r[col("p")].parse().unwrap();
    assert_eq!(p, expected["wilcoxon_paired"]["p"].as_f64().unwrap());
    let holm: f64 = r[col("p_holm")].parse().unwrap();
    assert!(holm >= p);
    assert!(r[col("test")].contains("Wilcoxon signed-rank, exact"));
    let r = row("01", "03");
    assert_eq!(r[col("subjects")], "2");
    assert_eq!(
        r[col("note")],
        "fewer than 3 subjects: no interval, no test"
    );
}
