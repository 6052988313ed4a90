//! The binary run from an empty folder, away from the checkout: every
//! command finds its defaults built in, provenance names them `builtin:`,
//! and ids are the same as in the checkout.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use super::common::tmp;

fn checkout() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn run_in(dir: &Path, args: &[&str]) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_exobench"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "exobench {} in {}: {}\n{}",
        args.join(" "),
        dir.display(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn stdout_path(o: &Output) -> PathBuf {
    PathBuf::from(
        String::from_utf8_lossy(&o.stdout)
            .trim()
            .lines()
            .last()
            .unwrap(),
    )
}

fn files_with(dir: &Path, suffix: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(suffix))
        .collect();
    v.sort();
    v
}

#[test]
fn every_command_runs_from_an_empty_folder_with_the_checkout_s_ids() {
    let w = tmp();
    let here = w.path();
    assert_eq!(std::fs::read_dir(here).unwrap().count(), 0);

    run_in(here, &["simulate", "--subjects", "1", "--out", "sim"]);
    let recordings = files_with(&here.join("sim"), ".mcap");
    assert!(!recordings.is_empty(), "simulate wrote no recording");

    run_in(here, &["ingest", "sim", "--out", "std"]);
    let manifests = files_with(&here.join("std"), "_manifest.yaml");
    assert_eq!(manifests.len(), recordings.len());
    let manifest = std::fs::read_to_string(&manifests[0]).unwrap();
    assert!(
        manifest.contains("testbed: builtin:testbeds/wearable_walker.yaml")
            || manifest.contains("testbed: 'builtin:testbeds/wearable_walker.yaml'"),
        "{manifest}"
    );

    let scored = stdout_path(&run_in(here, &["score", "std", "--out", "sc"]));
    let id = scored.file_name().unwrap().to_owned();
    let meta = std::fs::read_to_string(here.join(&scored).join("metadata.json")).unwrap();
    assert!(meta.contains("builtin:protocols/exosmooth.yaml"), "{meta}");

    // The same inputs scored from the checkout (its own protocol and
    // definitions files) and with the definitions named by path.
    let std_dir = here.join("std");
    let out2 = tmp();
    let in_checkout = stdout_path(&run_in(
        &checkout(),
        &[
            "score",
            std_dir.to_str().unwrap(),
            "--out",
            out2.path().to_str().unwrap(),
        ],
    ));
    assert_eq!(in_checkout.file_name().unwrap(), id, "checkout vs built-in");
    let defs = checkout().join("pi_definitions");
    let by_path = stdout_path(&run_in(
        here,
        &[
            "score",
            "std",
            "--out",
            "sc2",
            "--definitions",
            defs.to_str().unwrap(),
        ],
    ));
    assert_eq!(
        by_path.file_name().unwrap(),
        id,
        "--definitions vs built-in"
    );

    run_in(
        here,
        &[
            "drive",
            "--sim",
            "--fast",
            "--duration",
            "2",
            "--record",
            "x.mcap",
            "--no-panel",
        ],
    );
    assert!(here.join("x.mcap").is_file());

    let o = run_in(here, &["check", "std"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains(" 0 with errors"));

    let phase = files_with(&std_dir, "_phase.csv");
    run_in(
        here,
        &[
            "pi",
            "pi_phase_accuracy",
            phase[0].to_str().unwrap(),
            "pi_out",
        ],
    );
    assert!(here.join("pi_out/pi_phase_accuracy.yaml").is_file());

    run_in(here, &["reproduce", "--subjects", "1", "--out", "rep"]);
    let report = std::fs::read_to_string(here.join("rep/report.md")).unwrap();
    assert!(report.contains("builtin:testbeds/wearable_walker_sim.yaml"));

    // The built-in files written out are the checkout's, byte for byte;
    // a second time they are not overwritten.
    let o = run_in(here, &["defaults", "--out", "d"]);
    let again = Command::new(env!("CARGO_BIN_EXE_exobench"))
        .args(["defaults", "--out", "d"])
        .current_dir(here)
        .output()
        .unwrap();
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("not overwritten"));
    let written: Vec<&str> = std::str::from_utf8(&o.stdout).unwrap().lines().collect();
    assert!(written.len() >= 17, "{written:?}");
    for sub in ["protocols", "testbeds", "pi_definitions"] {
        for e in std::fs::read_dir(checkout().join(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "yaml") {
                let name = p.file_name().unwrap();
                assert_eq!(
                    std::fs::read(here.join("d").join(sub).join(name)).unwrap(),
                    std::fs::read(&p).unwrap(),
                    "{}",
                    p.display()
                );
            }
        }
    }
}

#[test]
fn a_missing_config_is_a_clear_error_and_builtin_names_are_listed() {
    let w = tmp();
    let o = Command::new(env!("CARGO_BIN_EXE_exobench"))
        .args(["simulate", "--testbed", "nowhere/t.yaml", "--out", "s"])
        .current_dir(w.path())
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("nowhere/t.yaml"), "{e}");
    let o = Command::new(env!("CARGO_BIN_EXE_exobench"))
        .args([
            "simulate",
            "--testbed",
            "builtin:testbeds/x.yaml",
            "--out",
            "s",
        ])
        .current_dir(w.path())
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("testbeds/wearable_walker_sim.yaml"), "{e}");
    assert!(!w.path().join("s").exists());
}
