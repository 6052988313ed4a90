//! `exobench live`: a lab's own session watched and scored live.

use std::path::PathBuf;

use anyhow::Context;

use super::Outcome;

/// Watch a lab's own ROS 2 session and score it live: subscribe to the
/// testbed's topics, record them as they come, score with the live
/// indicators, write PI files at the end. Publishes on no ROS topic; the
/// ROS tools see it as a node (`ros2 node list`).
#[derive(clap::Args)]
pub struct LiveArgs {
    /// Join the lab's ROS 2 graph (DDS): the only source there is today,
    /// named so that the command says what it joins.
    #[arg(long, required = true)]
    pub ros2: bool,
    /// The ROS 2 domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..=232))]
    pub domain: Option<u16>,
    /// The network interface DDS keeps to (default: as
    /// ROS_AUTOMATIC_DISCOVERY_RANGE says, else every interface).
    #[arg(long)]
    pub ros2_interface: Option<String>,
    /// The node the ROS tools see (`exobench`, `/lab/exobench`).
    #[arg(long, default_value = exobench::transport::ros2::node::DEFAULT_NODE)]
    pub node_name: String,
    /// The lab's testbed: its `ingest.mcap` entries name the topics, their
    /// `type`s and what each field is.
    #[arg(long)]
    pub testbed: PathBuf,
    /// The recording of every message as it came (MCAP).
    #[arg(long)]
    pub record: PathBuf,
    /// A model file: φ̂ from exobench's estimator, recorded on the topic
    /// the map reads φ̂ from (default: the lab's own φ̂, where mapped).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Seconds to watch from the first message (default: until Ctrl-C).
    #[arg(long)]
    pub duration: Option<f64>,
    /// End after this many seconds without any message, once one has
    /// come (default: never).
    #[arg(long)]
    pub idle_timeout: Option<f64>,
    /// The scores' files, the panel and the live view.
    #[command(flatten)]
    pub view: super::ViewArgs,
}

/// `exobench live`.
pub fn live(args: LiveArgs) -> anyhow::Result<Outcome> {
    let opts = exobench::session::observe::ObserveOptions {
        testbed: args.testbed,
        domain: args.domain,
        interface: args.ros2_interface,
        node: Some(args.node_name),
        record: args.record,
        duration: args.duration,
        scores: args.view.scores.clone(),
        panel: args.view.panel(),
        foxglove: args.view.foxglove,
        foxglove_access: args.view.access()?,
        idle_timeout: args.idle_timeout,
        model: args.model,
    };
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing the Ctrl-C handler")?;
    }
    let r = exobench::session::observe::observe(&opts, &stop, &|d| {
        eprintln!("live: watching ROS 2 domain {d}");
    })?;
    eprintln!(
        "live: {} grid points scored, {} skipped (a gap on some channel)",
        r.topics.points, r.topics.skipped
    );
    if let Some((p50, p99, max)) = r.topics.point_delay_s {
        eprintln!(
            "live: a grid point scored after p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms (from its time on the publishers' clock)",
            p50 * 1e3,
            p99 * 1e3,
            max * 1e3
        );
    }
    let mut bad = false;
    for t in &r.topics.topics {
        eprintln!(
            "live: topic {} ({}): {} messages at {:.1} Hz, {} bad, {} stalls, latency median {:.3} ms, max {:.3} ms",
            t.topic,
            t.msg_type,
            t.messages,
            t.rate_hz,
            t.bad,
            t.stalls,
            t.latency_s.0 * 1e3,
            t.latency_s.1 * 1e3
        );
        if !t.other_types.is_empty() {
            eprintln!(
                "live:   also published as {}: not the testbed's type, nothing of it taken",
                t.other_types.join(", ")
            );
            bad = true;
        }
        if !t.other_hashes.is_empty() {
            eprintln!(
                "live:   published with type hash {}, where the definition here hashes to {}: the lab's {} is another definition",
                t.other_hashes.join(", "),
                t.type_hash.as_deref().unwrap_or("?"),
                t.msg_type
            );
        }
        if t.silent_at_end_s > 0.0 {
            eprintln!(
                "live:   silent for the last {:.1} s before the others ended (its publisher gone)",
                t.silent_at_end_s
            );
        }
        if let Some(e) = &t.first_error {
            eprintln!("live:   first bad message: {e}");
        }
        bad |= t.bad > 0;
    }
    for (c, s) in &r.topics.channels {
        if s.out_of_order + s.duplicates + s.overflow > 0 {
            eprintln!(
                "live: channel {c}: {} out of order, {} duplicated, {} pushed out (dropped)",
                s.out_of_order, s.duplicates, s.overflow
            );
        }
    }
    for (c, topic, why) in &r.topics.left_out {
        eprintln!("live: channel {c} ({topic}) left out of the grid: {why}");
    }
    for (pi, why) in &r.unscored_pis {
        eprintln!("live: {pi} not scored: {why}");
    }
    let h = &r.headline;
    let pct = |x: Option<f64>| x.map_or("–".to_owned(), |v| format!("{v:.2} %"));
    eprintln!(
        "live: phase accuracy {}, unscored {}",
        pct(h.cumulative_accuracy),
        h.unscored
    );
    println!("{}", r.recording.display());
    println!("{}", r.scores_dir.display());
    // Bad messages, or nothing scored, are a partial failure; a topic that
    // never came costs its indicators only, and says so above.
    Ok(if bad || r.topics.points == 0 || r.scores.is_empty() {
        Outcome::PartlyFailed
    } else {
        Outcome::Ok
    })
}
