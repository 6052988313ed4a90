//! Hostile submissions, third round: one lab's folder cannot sink the
//! batch, only regular files are read, manifests are bounded and never
//! followed through a link, lab text cannot forge the leaderboards, and
//! two inputs of one trial are refused together. Each fixture is made by
//! the helper beside its test.

use std::path::{Path, PathBuf};

use exobench::batch::{run_batch, BatchSummary, Failure};
use exobench::config::protocol::ControllerKind;

use super::batch::{defs, manifest, opts, session};
use super::common::tmp;

/// A submission of one scored recording at `subs/<name>`.
fn good_lab(subs: &Path, name: &str, lab: &str, controller: &str, estimator: &str) -> PathBuf {
    let dir = subs.join(name);
    session(&dir, 1, "08", ControllerKind::Blend);
    super::common::write(
        &dir,
        "submission.yaml",
        &format!(
            "lab: '{lab}'\ntestbed: wearable_walker\nprotocol: exosmooth\ncontroller: '{controller}'\nestimator: '{estimator}'\n"
        ),
    );
    dir
}

fn batch(subs: &Path, out: &Path) -> BatchSummary {
    run_batch(&opts(subs, out, None), &defs(), &|_, _| {}).unwrap()
}

fn failure<'a>(s: &'a BatchSummary, id: &str) -> &'a Failure {
    s.failures
        .iter()
        .find(|f| f.id == id)
        .unwrap_or_else(|| panic!("no failure {id}: {:?}", s.failures))
}

/// Nested folders `depth` deep below `dir`.
fn nested(dir: &Path, depth: usize) -> PathBuf {
    let mut p = dir.to_path_buf();
    for i in 0..depth {
        p = p.join(format!("d{i}"));
    }
    std::fs::create_dir_all(&p).unwrap();
    p
}

/// A folder nested past the depth limit and a folder of more entries than
/// the limit: each is one failure row, the lab beside them is scored, and
/// `failures.csv` lists them.
#[test]
fn a_folder_too_deep_or_too_wide_is_one_failure_row() {
    use exobench::batch::{MAX_DEPTH, MAX_ENTRIES};
    let dir = tmp();
    let subs = dir.path().join("subs");
    good_lab(&subs, "lab_ok/blend", "Lab OK", "blend", "fsr");
    nested(&subs.join("lab_deep"), MAX_DEPTH + 4);
    let wide = subs.join("lab_wide/x");
    std::fs::create_dir_all(&wide).unwrap();
    for i in 0..=MAX_ENTRIES {
        std::fs::write(wide.join(format!("f{i:05}")), b"").unwrap();
    }
    let out = dir.path().join("out");
    let s = batch(&subs, &out);
    assert_eq!(s.scored, 1, "{:?}", s.failures);
    let deep_id = (0..MAX_DEPTH - 1)
        .map(|i| format!("d{i}"))
        .fold("lab_deep".to_owned(), |a, b| format!("{a}/{b}"));
    let deep = failure(&s, &deep_id);
    assert!(deep.reason.contains("folders below the root"), "{deep:?}");
    let wide = failure(&s, "lab_wide/x");
    assert!(wide.reason.contains("entries"), "{wide:?}");
    let csv = std::fs::read_to_string(out.join("failures.csv")).unwrap();
    assert!(csv.contains("lab_wide") && csv.contains(&deep_id), "{csv}");
}

/// A folder that cannot be read is one failure row and the lab beside it
/// is scored. Root reads every folder, so as root the batch runs as
/// `nobody` (`setpriv`), a copy of the binary in a folder it may enter.
#[test]
fn a_folder_that_cannot_be_searched_is_one_failure_row() {
    use std::os::unix::fs::PermissionsExt;
    let mode = |p: &Path, m: u32| {
        std::fs::set_permissions(p, std::fs::Permissions::from_mode(m)).unwrap();
    };
    let dir = tmp();
    mode(dir.path(), 0o755);
    let subs = dir.path().join("subs");
    good_lab(&subs, "lab_ok/blend", "Lab OK", "blend", "fsr");
    let locked = subs.join("lab_locked");
    std::fs::create_dir_all(locked.join("inside")).unwrap();
    let writable = dir.path().join("w");
    std::fs::create_dir(&writable).unwrap();
    mode(&writable, 0o777);
    let out = writable.join("out");
    let as_root = unsafe { libc::geteuid() } == 0;
    let mut cmd = if as_root {
        let bin = dir.path().join("exobench");
        std::fs::copy(env!("CARGO_BIN_EXE_exobench"), &bin).unwrap();
        mode(&bin, 0o755);
        let mut c = std::process::Command::new("setpriv");
        c.args(["--reuid=65534", "--regid=65534", "--clear-groups"])
            .arg(bin);
        c
    } else {
        std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
    };
    cmd.current_dir(dir.path())
        .arg("batch")
        .arg(&subs)
        .arg("--out")
        .arg(&out);
    mode(&locked, 0o000);
    let run = cmd.output();
    mode(&locked, 0o755);
    let run = match run {
        Ok(r) => r,
        Err(e) => {
            super::skip::skip(&format!("setpriv ({e})"), "apt-get install util-linux");
            return;
        }
    };
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(3), "{err}");
    let csv = std::fs::read_to_string(out.join("failures.csv")).unwrap();
    let row = csv
        .lines()
        .find(|l| l.contains("lab_locked"))
        .unwrap_or_else(|| panic!("no row for lab_locked: {csv}"));
    assert!(row.contains("cannot be searched"), "{row}");
    // The lab beside it was scored.
    assert!(err.contains("1 scored"), "{err}");
    assert!(out
        .join("submissions/lab_ok/blend/submission.json")
        .is_file());
}

/// A FIFO and a character device under a run's file names are refused at
/// discovery, before anything opens them: the submission's failure row
/// names the entry, and no trial waits on it.
#[test]
fn only_regular_files_are_read() {
    let dir = tmp();
    let subs = dir.path().join("subs");
    let lab = good_lab(&subs, "lab_fifo/blend", "Lab F", "blend", "fsr");
    let fifo = lab.join("subject_01_cond_08_run_01_jointAngles.csv");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    if !made {
        super::skip::skip("mkfifo", "apt-get install coreutils");
        return;
    }
    good_lab(&subs, "lab_ok/blend", "Lab OK", "blend", "fsr");
    let s = batch(&subs, &dir.path().join("out"));
    let f = failure(&s, "lab_fifo/blend");
    assert!(
        f.reason.contains("jointAngles.csv") && f.reason.contains("not a regular file"),
        "{f:?}"
    );
    assert_eq!(s.scored, 1);
}

/// A manifest over the size limit, one that is a link to a file outside,
/// one that is a FIFO, and fields that are not one bounded line: each the
/// submission's failure, nothing read through the link.
#[test]
fn manifests_are_bounded_regular_files() {
    use exobench::batch::{DESCRIPTION_CHARS, MANIFEST_BYTES};
    let dir = tmp();
    let subs = dir.path().join("subs");
    let secret = super::common::write(dir.path(), "secret.yaml", "topsecretkey: 1\n");
    let linked = subs.join("lab_link/x");
    std::fs::create_dir_all(&linked).unwrap();
    std::os::unix::fs::symlink(&secret, linked.join("submission.yaml")).unwrap();
    let big = subs.join("lab_big/x");
    std::fs::create_dir_all(&big).unwrap();
    let pad = "#".repeat(MANIFEST_BYTES as usize);
    manifest(&big, "Lab Big", "blend", &format!("{pad}\n"));
    let long = subs.join("lab_long/x");
    std::fs::create_dir_all(&long).unwrap();
    let words = "word ".repeat(DESCRIPTION_CHARS / 5 + 1);
    manifest(
        &long,
        "Lab Long",
        "blend",
        &format!("description: {words}\n"),
    );
    let rlo = subs.join("lab_rlo/x");
    std::fs::create_dir_all(&rlo).unwrap();
    manifest(&rlo, "Lab \u{202E}321", "blend", "");
    let fifo = subs.join("lab_fifo/x");
    std::fs::create_dir_all(&fifo).unwrap();
    let made = std::process::Command::new("mkfifo")
        .arg(fifo.join("submission.yaml"))
        .status()
        .is_ok_and(|s| s.success());
    good_lab(&subs, "lab_ok/blend", "Lab OK", "blend", "fsr");
    let out = dir.path().join("out");
    let s = batch(&subs, &out);
    assert_eq!(s.scored, 1, "{:?}", s.failures);
    assert!(failure(&s, "lab_link/x").reason.contains("symbolic link"));
    assert!(failure(&s, "lab_big/x").reason.contains("bytes"));
    let long = failure(&s, "lab_long/x");
    assert!(
        long.reason.contains("description") && long.reason.contains("longer"),
        "{long:?}"
    );
    let rlo = failure(&s, "lab_rlo/x");
    assert!(rlo.reason.contains("U+202E"), "{rlo:?}");
    if made {
        assert!(failure(&s, "lab_fifo/x")
            .reason
            .contains("not a regular file"));
    } else {
        super::skip::skip(
            "mkfifo, for the FIFO manifest's case",
            "apt-get install coreutils",
        );
    }
    let csv = std::fs::read_to_string(out.join("failures.csv")).unwrap();
    assert!(!csv.contains("topsecretkey"), "{csv}");
}

/// Link, image, autolink and HTML syntax in a lab's text is text in the
/// Markdown leaderboard: a CommonMark parser finds no link and no image
/// made of it, and no bare address is left for an extended autolink.
/// A spreadsheet formula in it is guarded in the CSV.
#[test]
fn lab_text_cannot_forge_the_leaderboards() {
    use pulldown_cmark::{Event, Options, Parser, Tag};
    let dir = tmp();
    let subs = dir.path().join("subs");
    good_lab(
        &subs,
        "lab_x/blend",
        "[click](https://evil.example) www.evil.example",
        "![x](https://evil.example/i.png)",
        "<https://evil.example> <b>bold</b>",
    );
    good_lab(
        &subs,
        "lab_y/blend",
        "=HYPERLINK(\"https://evil.example\")",
        "blend",
        "fsr",
    );
    let out = dir.path().join("out");
    let s = batch(&subs, &out);
    assert_eq!(s.scored, 2, "{:?}", s.failures);
    let mut boards = 0;
    for e in std::fs::read_dir(out.join("leaderboard")).unwrap() {
        let p = e.unwrap().path();
        let text = std::fs::read_to_string(&p).unwrap();
        if p.extension().is_some_and(|x| x == "md") {
            boards += 1;
            for ev in Parser::new_ext(&text, Options::ENABLE_TABLES) {
                match ev {
                    Event::Start(Tag::Link { dest_url, .. })
                    | Event::Start(Tag::Image { dest_url, .. }) => {
                        panic!("{}: a link to {dest_url}", p.display())
                    }
                    // Its own line breaks between ranks are the only HTML.
                    Event::Html(h) | Event::InlineHtml(h) if &*h != "<br>" => {
                        panic!("{}: HTML {h}", p.display())
                    }
                    _ => {}
                }
            }
            assert!(
                !text.contains("https://") && !text.contains("www."),
                "{text}"
            );
        }
        if p.extension().is_some_and(|x| x == "csv") {
            assert!(!text.contains(";=HYPERLINK"), "{text}");
        }
    }
    assert!(boards >= 1);
    let scores = std::fs::read_to_string(out.join("leaderboard/exosmooth_1.0.csv")).unwrap();
    assert!(
        scores.contains("\"'=HYPERLINK(\"\"https://evil.example\"\")\""),
        "{scores}"
    );
}

/// A recording beside the standardized files of the same run make one
/// trial id: refused together, one failure row naming both, and no score
/// counted for it.
#[test]
fn two_inputs_of_one_trial_are_refused_together() {
    use exobench::ingest::{ingest_mcap, Source};
    let dir = tmp();
    let subs = dir.path().join("subs");
    let lab = subs.join("lab_twins/x");
    let rec = session(&lab, 1, "02", ControllerKind::Blend);
    let src = Source::load(&super::batch::root().join("testbeds/wearable_walker.yaml")).unwrap();
    ingest_mcap(&rec, &src, &super::common::ingest_opts(&lab)).unwrap();
    std::fs::rename(&rec, lab.join("subject_01_cond_02_run_01.mcap")).unwrap();
    for e in std::fs::read_dir(&lab).unwrap() {
        let p = e.unwrap().path();
        if p.to_string_lossy().ends_with("_manifest.yaml") {
            std::fs::remove_file(p).unwrap();
        }
    }
    manifest(&lab, "Lab T", "blend", "");
    good_lab(&subs, "lab_ok/blend", "Lab OK", "blend", "fsr");
    let out = dir.path().join("out");
    let s = batch(&subs, &out);
    let f = failure(&s, "lab_twins/x/subject_01_cond_02_run_01");
    assert!(
        f.reason.contains("subject_01_cond_02_run_01.mcap")
            && f.reason
                .contains("the standardized run subject_01_cond_02_run_01_*"),
        "{f:?}"
    );
    assert_eq!((s.trials, s.scored), (2, 1), "{:?}", s.failures);
    assert!(!out.join("submissions/lab_twins/x/scores.csv").exists());
}

/// Bytes of the regular files below `dir`.
fn bytes_below(dir: &Path) -> u64 {
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        let m = e.metadata().unwrap();
        n += if m.is_dir() {
            bytes_below(&e.path())
        } else {
            m.len()
        };
    }
    n
}

/// Results refer to the manifest by its digest, which is written once per
/// submission; a submission's output stays within the stated factor of its
/// input, for a recording and for many small standardized runs with the
/// longest description.
#[test]
fn results_refer_to_the_manifest_and_output_is_bounded_by_input() {
    use exobench::batch::{DESCRIPTION_CHARS, OUTPUT_ALLOWANCE, OUTPUT_FACTOR};
    use exobench::ingest::{ingest_mcap, Source};
    let dir = tmp();
    let subs = dir.path().join("subs");
    let rec = good_lab(&subs, "lab_rec/blend", "Lab R", "blend", "fsr");
    // One ingested run copied under 20 run ids.
    let runs = subs.join("lab_runs/fsm");
    let raw = dir.path().join("raw");
    let p = session(&raw, 1, "02", ControllerKind::Fsm);
    let src = Source::load(&super::batch::root().join("testbeds/wearable_walker.yaml")).unwrap();
    let one = raw.join("std");
    ingest_mcap(&p, &src, &super::common::ingest_opts(&one)).unwrap();
    std::fs::create_dir_all(&runs).unwrap();
    for e in std::fs::read_dir(&one).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().to_string_lossy().into_owned();
        if name.ends_with("_manifest.yaml") {
            continue;
        }
        for k in 1..=20 {
            let to = name.replace("run_01", &format!("run_{k:02}"));
            std::fs::copy(e.path(), runs.join(to)).unwrap();
        }
    }
    let description = "d".repeat(DESCRIPTION_CHARS);
    manifest(
        &runs,
        "Lab S",
        "fsm",
        &format!("description: {description}\n"),
    );
    let out = dir.path().join("out");
    let s = batch(&subs, &out);
    assert_eq!((s.trials, s.scored), (21, 21), "{:?}", s.failures);
    for (name, input) in [("lab_rec/blend", &rec), ("lab_runs/fsm", &runs)] {
        let (i, o) = (
            bytes_below(input),
            bytes_below(&out.join("submissions").join(name)),
        );
        let trials = if name == "lab_rec/blend" { 1 } else { 20 };
        eprintln!(
            "{name}: {i} bytes in, {o} bytes out ({:.2}×)",
            o as f64 / i as f64
        );
        assert!(
            o <= OUTPUT_FACTOR * i + trials * OUTPUT_ALLOWANCE,
            "{name}: {o} bytes out for {i} in"
        );
    }
    // The description is in the submission's record once, in no result.
    let record = out.join("submissions/lab_runs/fsm/submission.json");
    assert!(std::fs::read_to_string(&record)
        .unwrap()
        .contains(&description));
    let mut results = 0;
    for e in std::fs::read_dir(out.join("submissions/lab_runs/fsm")).unwrap() {
        let p = e.unwrap().path().join("result.json");
        if p.exists() {
            results += 1;
            let text = std::fs::read_to_string(&p).unwrap();
            assert!(!text.contains(&description) && text.contains("manifest_sha256"));
        }
    }
    assert_eq!(results, 20);
}

/// The output bound itself: a trial folder past it is an error naming the
/// folder and both sizes; within it, the bytes written.
#[test]
fn a_trial_s_output_past_its_bound_is_refused() {
    use exobench::batch::{check_output, OUTPUT_ALLOWANCE, OUTPUT_FACTOR};
    let dir = tmp();
    let t = dir.path().join("trial");
    std::fs::create_dir_all(t.join("standardized")).unwrap();
    std::fs::write(t.join("standardized/a.csv"), vec![b'1'; 1000]).unwrap();
    assert_eq!(check_output(&t, 0, 24).unwrap(), 1024);
    // A 1 KB input may write 8 KB plus the allowance, not a byte more.
    let at_limit = 1000 * OUTPUT_FACTOR + OUTPUT_ALLOWANCE - 1000;
    assert!(check_output(&t, 1000, at_limit).is_ok());
    let e = check_output(&t, 1000, at_limit + 1)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&t.display().to_string()) && e.contains("for 1000 bytes of input"),
        "{e}"
    );
}

/// Nothing in a submission is passed over without a word: its folders and
/// files that are not trials are listed as ignored (in its record and the
/// batch's summary), and every trial-named entry discovery will not take
/// (in a subfolder, a link, a FIFO, a nested submission, a run's file
/// without its run) is a failure row naming it. None of them is opened.
#[test]
fn what_a_submission_holds_besides_its_trials_is_named() {
    use std::os::unix::fs::symlink;
    let dir = tmp();
    let subs = dir.path().join("subs");
    let lab = good_lab(&subs, "lab_mixed", "Lab M", "blend", "fsr");
    super::common::write(
        &lab,
        "notes.txt",
        "the trials of the second day are in session2\n",
    );
    super::common::write(
        &lab,
        "subject_01_cond_09_run_01_jointAngles.csv",
        "time;x\n",
    );
    let day2 = lab.join("session2");
    std::fs::create_dir(&day2).unwrap();
    // Named as trials, never read: not even valid recordings.
    for n in [
        "subject_01_cond_02_run_01_session.mcap",
        "subject_01_cond_03_run_01_phase.csv",
    ] {
        super::common::write(&day2, n, "not read");
    }
    symlink(
        "/etc/passwd",
        day2.join("subject_01_cond_04_run_01_session.mcap"),
    )
    .unwrap();
    let fifo = day2.join("subject_01_cond_05_run_01_session.mcap");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    let pilot = lab.join("pilot");
    session(&pilot, 1, "08", ControllerKind::Blend);
    super::common::write(&pilot, "submission.yaml", "lab: P\n");
    let out = dir.path().join("out");
    let s = batch(&subs, &out);
    assert_eq!(s.scored, 1, "{:?}", s.failures);
    let (name, ignored) = &s.ignored[0];
    assert_eq!(name, "lab_mixed");
    assert_eq!(
        ignored,
        &["notes.txt", "pilot/ (a folder)", "session2/ (a folder)"]
    );
    let row = |id: &str, says: &str| {
        let f = failure(&s, &format!("lab_mixed/{id}"));
        assert!(f.reason.contains(says), "{f:?}");
    };
    row(
        "session2/subject_01_cond_02_run_01_session.mcap",
        ": in a subfolder: not taken",
    );
    row(
        "session2/subject_01_cond_03_run_01_phase.csv",
        ": in a subfolder: not taken",
    );
    row(
        "session2/subject_01_cond_04_run_01_session.mcap",
        "a symbolic link in a subfolder",
    );
    if made {
        row(
            "session2/subject_01_cond_05_run_01_session.mcap",
            "not a regular file",
        );
    } else {
        super::skip::skip("mkfifo, for the FIFO case", "apt-get install coreutils");
    }
    row("pilot", "a submission inside a submission");
    row(
        "subject_01_cond_09_run_01_jointAngles.csv",
        "without its run's subject_01_cond_09_run_01_phase.csv",
    );
    // The record keeps the list; failures.csv has every row.
    let rec: serde_json::Value = serde_json::from_slice(
        &std::fs::read(out.join("submissions/lab_mixed/submission.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(rec["ignored"][1], "pilot/ (a folder)", "{rec}");
    let csv = std::fs::read_to_string(out.join("failures.csv")).unwrap();
    assert!(
        csv.contains("session2/subject_01_cond_02_run_01_session.mcap"),
        "{csv}"
    );
    // A submission with nothing beside its trials has no list.
    let plain = dir.path().join("plain");
    good_lab(&plain, "lab_plain", "Lab P", "blend", "fsr");
    let p = batch(&plain, &dir.path().join("out_plain"));
    assert!(p.ignored.is_empty() && p.failures.is_empty(), "{p:?}");
    let rec = std::fs::read_to_string(
        dir.path()
            .join("out_plain/submissions/lab_plain/submission.json"),
    )
    .unwrap();
    assert!(!rec.contains("ignored"), "{rec}");
}
