//! The one way a test says it cannot run here. Each skip names what the
//! test needs and the command that installs it; `cargo test` ends with the
//! list of them, after its own summary, so a green run says what it did not
//! test. With `CI=true` (or `EXOBENCH_REQUIRE_ALL=1`) a skip fails its test
//! instead: CI proves the whole suite ran, or fails naming what was missing.

use std::sync::{Mutex, Once};

/// The command that installs everything the suite needs (as root, on
/// Debian): the README's and `.ci/run`'s.
pub const INSTALL: &str = "sudo bash .ci/install";

/// One skipped test.
struct Skipped {
    test: String,
    needs: String,
    install: String,
}

static SKIPPED: Mutex<Vec<Skipped>> = Mutex::new(Vec::new());
static AT_EXIT: Once = Once::new();

/// Whether every test must run (CI, or a developer who asks for it).
pub fn required() -> bool {
    let set = |v: &str| std::env::var(v).is_ok_and(|x| !x.is_empty() && x != "0" && x != "false");
    set("CI") || set("EXOBENCH_REQUIRE_ALL")
}

/// The running test cannot run here: it lacks `needs`, which `install`
/// brings. With [`required`] this panics (the test fails, naming both);
/// otherwise the test is listed at the end of the run, and the caller
/// returns.
pub fn skip(needs: &str, install: &str) {
    let test = std::thread::current()
        .name()
        .unwrap_or("a test outside the harness")
        .to_owned();
    if required() {
        panic!(
            "{test} cannot run here: it needs {needs} (install: {install}); \
             CI=true or EXOBENCH_REQUIRE_ALL=1 counts a skip as a failure"
        );
    }
    eprintln!("skipped: {test} needs {needs} (install: {install})");
    SKIPPED
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(Skipped {
            test,
            needs: needs.to_owned(),
            install: install.to_owned(),
        });
    // SAFETY: `print_skipped` is an `extern "C"` function that does not
    // unwind (it catches its own panics).
    AT_EXIT.call_once(|| unsafe {
        libc::atexit(print_skipped);
    });
}

/// Runs one step of setting up a test's peer (`ip netns add …`, an `nft`
/// rule): true when it succeeded; otherwise the running test is skipped
/// (see [`skip`]) as needing `needs`, naming the command and what it said.
pub fn setup(program: &str, args: &[&str], needs: &str, install: &str) -> bool {
    let said = match std::process::Command::new(program).args(args).output() {
        Ok(o) if o.status.success() => return true,
        Ok(o) => String::from_utf8_lossy(&o.stderr).trim().to_owned(),
        Err(e) => e.to_string(),
    };
    skip(
        &format!("{needs} (`{program} {}` failed: {said})", args.join(" ")),
        install,
    );
    false
}

/// The list, as the last lines of the run (the harness has printed its
/// summary and is exiting). Written straight to standard error: Rust's
/// own handles may be gone by now.
extern "C" fn print_skipped() {
    let _ = std::panic::catch_unwind(|| {
        let list = SKIPPED.lock().unwrap_or_else(|e| e.into_inner());
        let (n, they) = match list.len() {
            1 => ("1 test".to_owned(), "it"),
            n => (format!("{n} tests"), "they"),
        };
        let mut text = format!("\n{n} skipped ({they} passed without testing anything here):\n");
        let mut sorted: Vec<&Skipped> = list.iter().collect();
        sorted.sort_by(|a, b| a.test.cmp(&b.test));
        for s in sorted {
            text.push_str(&format!(
                "  {}: needs {} (install: {})\n",
                s.test, s.needs, s.install
            ));
        }
        text.push_str(
            "With CI=true or EXOBENCH_REQUIRE_ALL=1 a skip fails its test; \
             `sudo bash .ci/install` installs all of it (the README's test section).\n",
        );
        let b = text.as_bytes();
        let mut at = 0;
        while at < b.len() {
            // SAFETY: writing an owned, live buffer to standard error.
            let n = unsafe { libc::write(2, b[at..].as_ptr().cast(), b.len() - at) };
            if n <= 0 {
                break;
            }
            at += n as usize;
        }
    });
}

/// The helper itself, on this test binary run again for one probe test:
/// without CI the probe passes and the run's last lines list it with what
/// it needs and its install command; with `CI=true`, or with
/// `EXOBENCH_REQUIRE_ALL=1`, the same probe fails, naming both.
#[test]
fn a_skip_is_listed_at_the_end_and_fails_where_every_test_must_run() {
    const PROBE: &str = "EXOBENCH_SKIP_PROBE";
    if std::env::var_os(PROBE).is_some() {
        skip("the probe's own peer", "apt-get install probe-peer");
        return;
    }
    let exe = std::env::current_exe().unwrap();
    let name = "suite::skip::a_skip_is_listed_at_the_end_and_fails_where_every_test_must_run";
    let run = |env: &[(&str, &str)]| {
        let mut c = std::process::Command::new(&exe);
        c.args(["--exact", name, "--test-threads", "1"])
            .env(PROBE, "1")
            .env_remove("CI")
            .env_remove("EXOBENCH_REQUIRE_ALL");
        for (k, v) in env {
            c.env(k, v);
        }
        c.output().unwrap()
    };
    let quiet = run(&[]);
    let out = String::from_utf8_lossy(&quiet.stdout);
    let err = String::from_utf8_lossy(&quiet.stderr);
    assert!(quiet.status.success(), "{out}{err}");
    assert!(out.contains("1 passed"), "{out}");
    let tail = err.trim_end().lines().rev().take(3).collect::<Vec<_>>();
    assert_eq!(tail.len(), 3, "{err}");
    assert!(tail[2].contains("1 test skipped"), "{err}");
    assert!(
        tail[1].contains(name)
            && tail[1].contains("needs the probe's own peer")
            && tail[1].contains("install: apt-get install probe-peer"),
        "{err}"
    );
    assert!(tail[0].contains("sudo bash .ci/install"), "{err}");
    for env in [("CI", "true"), ("EXOBENCH_REQUIRE_ALL", "1")] {
        let strict = run(&[env]);
        let out = String::from_utf8_lossy(&strict.stdout);
        let err = String::from_utf8_lossy(&strict.stderr);
        assert_eq!(strict.status.code(), Some(101), "{env:?}: {out}{err}");
        assert!(out.contains("1 failed"), "{env:?}: {out}");
        // The panic's words are in the failed test's captured output.
        assert!(
            out.contains("cannot run here: it needs the probe's own peer")
                && out.contains("install: apt-get install probe-peer")
                && !err.contains("test skipped"),
            "{env:?}: {out}{err}"
        );
    }
}
