//! The UDP link's start over a lossy network: the handshake retries every
//! few periods whatever it lost, the watchdog counts only from the first
//! good frame, and a device that never answers ends the session with an
//! error naming the link.

use super::impaired_link::{session_with, sessions, Impairment, Started, LOSSY, MILD};

/// Nothing but one 0.3 s silence.
const SILENCE: Impairment = Impairment {
    loss: 0,
    duplicate: 0,
    reorder: 0,
    flip: 0,
    silence_s: 0.3,
};

/// Every session of `runs` armed within 0.5 s of its start; the runs, one
/// a line, for the messages.
fn all_armed_in_half_a_second(runs: &[Started]) -> String {
    let what: Vec<String> = runs.iter().map(|r| format!("{r:?}")).collect();
    let what = what.join("\n");
    for r in runs {
        let at = r.armed_at.unwrap_or(f64::INFINITY);
        assert!(at <= 0.5, "seed {}: armed at {at} s\n{what}", r.seed);
        assert!(r.done.dropped > 0, "{r:?}");
    }
    what
}

/// Over 20 proxy seeds of the impairments that broke the start (5 % lost,
/// 3 % duplicated, 3 % reordered, 2 % with a bit flipped, both ways, the
/// handshake's datagrams too, and a 0.3 s silence somewhere in the first
/// second), every `--arm` session arms within 0.5 s of its start.
#[test]
fn every_session_arms_within_half_a_second_over_a_lossy_link() {
    let runs = sessions(LOSSY, 1..=20, 2.0, 20);
    let what = all_armed_in_half_a_second(&runs);
    // An unimpaired start takes 20–30 ms (hello, challenge, answer, frame,
    // on 10 ms ticks): some of these lost a datagram of it and retried.
    assert!(runs.iter().any(|r| r.armed_at.unwrap() > 0.04), "{what}");
}

/// Over 20 seeds of milder impairments of the same kinds (3 % lost, 3 %
/// duplicated, 2 % reordered, 1 % flipped, and a 0.3 s silence in the
/// first half), every 8 s session arms within 0.5 s and has a fresh frame
/// on at least 85 % of its ticks: the link keeps its rate, and binds
/// again promptly after the silence.
#[test]
fn every_session_keeps_its_frames_over_a_lossy_link() {
    let runs = sessions(MILD, 101..=120, 8.0, 20);
    let what = all_armed_in_half_a_second(&runs);
    for r in &runs {
        assert!(
            r.fresh_share() >= 0.85,
            "seed {}: fresh on {:.3} of its ticks\n{what}",
            r.seed,
            r.fresh_share()
        );
        assert!(r.done.flipped > 0, "{r:?}");
        assert!(r.link.stale > 0, "duplicates and reorders: {r:?}");
    }
}

/// A link silent for its first 0.3 s (a device still booting, a switch
/// still learning): no watchdog stop latches before the first frame; the
/// session arms at it and runs on with no stop.
#[test]
fn no_watchdog_stop_before_the_first_frame() {
    let r = session_with(SILENCE, 3, 2.0, 0.0);
    let at = r.armed_at.expect("armed");
    assert!((0.3..=0.5).contains(&at), "armed at {at}: {r:?}");
    assert_eq!(r.watchdog_trips, 0, "{r:?}");
    // Hellos every few periods through the silence (not every read): 3
    // reads apart at 100 Hz.
    assert!((8..=14).contains(&r.link.controls), "{r:?}");
    assert!(r.fresh_share() > 0.97, "{r:?}");
}

/// The watchdog still fires for a real silence: 0.3 s mid-session, past
/// the testbed's 50 ms, is one stop, and the link binds again after it
/// (frames flow once more; the stop holds until the operator resets).
#[test]
fn a_real_silence_still_stops_the_session() {
    let r = session_with(SILENCE, 4, 3.0, 1.0);
    assert!(r.armed_at.is_some_and(|t| t < 0.1), "{r:?}");
    assert_eq!(r.watchdog_trips, 1, "{r:?}");
    // Ticks recorded through the silence have no fresh frame; after it
    // frames come again.
    assert!(r.fresh_share() > 0.8 && r.fresh_share() < 0.95, "{r:?}");
}

/// A device that never answers: the session waits for the link (5 s for
/// UDP, `device.udp.start_timeout_ms`), then exits 1 with an error naming
/// the link, and its recording is kept.
#[test]
fn a_device_that_never_answers_ends_the_session_naming_the_link() {
    let dir = super::common::tmp();
    let keyfile = super::common::keygen(dir.path());
    // A port bound and never read: nothing answers there.
    let mute = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = mute.local_addr().unwrap();
    let session = dir.path().join("mute.mcap");
    let started = std::time::Instant::now();
    let out = super::common::drive_udp(&keyfile, addr, "20", &session);
    let waited = started.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains(&format!("udp:{addr}")), "{err}");
    assert!(err.contains("no good sensor frame in 5.0 s"), "{err}");
    assert!((5.0..15.0).contains(&waited), "{waited} s: {err}");
    assert!(session.exists(), "the recording is kept: {err}");
}
