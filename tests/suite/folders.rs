//! The one folder listing (`format::folder`) and its four rules: links
//! followed, left out or refused; hidden names left out or kept; FIFOs
//! never files; entries sorted.

use exobench::format::folder::{list, Kind, Links, Rule};

fn names(v: &[exobench::format::folder::Entry]) -> Vec<(&str, Kind)> {
    v.iter().map(|e| (e.name.as_str(), e.kind)).collect()
}

#[test]
fn each_rule_treats_links_hidden_names_and_fifos_as_it_says() {
    let dir = super::common::tmp();
    let d = dir.path();
    std::fs::write(d.join("b.yaml"), "x").unwrap();
    std::fs::write(d.join("a.yaml"), "x").unwrap();
    std::fs::write(d.join(".hidden.yaml"), "x").unwrap();
    std::fs::create_dir(d.join("sub")).unwrap();
    std::os::unix::fs::symlink(d.join("a.yaml"), d.join("link.yaml")).unwrap();
    std::os::unix::fs::symlink(d.join("sub"), d.join("linkdir")).unwrap();
    std::os::unix::fs::symlink(d.join("nowhere"), d.join("dangling")).unwrap();
    let fifo = std::process::Command::new("mkfifo")
        .arg(d.join("pipe.mcap"))
        .status()
        .is_ok_and(|s| s.success());

    let given = list(d, Rule::GIVEN).unwrap();
    let mut want = vec![
        ("a.yaml", Kind::File),
        ("b.yaml", Kind::File),
        ("dangling", Kind::Other),
        ("link.yaml", Kind::File),
        ("linkdir", Kind::Dir),
    ];
    if fifo {
        want.push(("pipe.mcap", Kind::Other));
    }
    want.push(("sub", Kind::Dir));
    assert_eq!(names(&given), want, "followed, sorted, hidden left out");

    let below = list(d, Rule::BELOW).unwrap();
    assert!(below
        .iter()
        .all(|e| !e.name.contains("link") && e.name != "dangling"));
    assert!(below.iter().all(|e| !e.name.starts_with('.')));

    let out = list(d, Rule::OUTPUT).unwrap();
    assert!(out.iter().any(|e| e.name == ".hidden.yaml"), "hidden kept");
    assert!(out.iter().all(|e| !e.name.contains("link")));

    // The first link in name order is named.
    let e = list(d, Rule::SUBMISSION).unwrap_err().to_string();
    assert!(
        e.contains("symbolic link") && e.contains("link.yaml"),
        "{e}"
    );
    std::fs::remove_file(d.join("link.yaml")).unwrap();
    std::fs::remove_file(d.join("linkdir")).unwrap();
    std::fs::remove_file(d.join("dangling")).unwrap();
    let sub = list(d, Rule::SUBMISSION).unwrap();
    assert!(
        sub.iter().any(|e| e.name == ".hidden.yaml"),
        "a lab's hidden file is seen"
    );
    assert_eq!(Rule::SUBMISSION.links, Links::Refuse);

    assert!(given[0].is_file_with("yaml"));
    if fifo {
        let p = given.iter().find(|e| e.name == "pipe.mcap").unwrap();
        assert!(!p.is_file_with("mcap"), "a FIFO is never a file to read");
    } else {
        super::skip::skip("mkfifo, for the FIFO case", "apt-get install coreutils");
    }
}

/// A submission with a FIFO named as a trial is refused with its name,
/// at once, rather than opened and waited on until the trial's deadline.
#[test]
fn a_fifo_named_as_a_trial_is_refused_by_name() {
    use exobench::batch::{discover, trials_of};
    // No facility folders: the built-in testbeds and protocols.
    let dir = super::common::tmp();
    let sub = dir.path().join("subs/lab/x");
    std::fs::create_dir_all(&sub).unwrap();
    std::fs::write(
        sub.join("submission.yaml"),
        "lab: L\ntestbed: wearable_walker\nprotocol: exosmooth\ncontroller: blend\nestimator: fsr\n",
    )
    .unwrap();
    let ok = std::process::Command::new("mkfifo")
        .arg(sub.join("subject_01_cond_02_run_01_session.mcap"))
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        super::skip::skip("mkfifo", "apt-get install coreutils");
        return;
    }
    let subs = discover(&dir.path().join("subs"), &Default::default()).unwrap();
    let e = trials_of(&subs[0], 0).unwrap_err().to_string();
    assert!(
        e.contains("subject_01_cond_02_run_01_session.mcap") && e.contains("not a regular file"),
        "{e}"
    );
}
