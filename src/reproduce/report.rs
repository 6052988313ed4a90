//! The reproduction's report: the reference's tables with the published
//! numbers beside ours.

use std::collections::BTreeMap;

use super::{ReproduceOptions, Summary};
use crate::config::protocol::calibration::PublishedCell;
use crate::config::protocol::Published;
use crate::estimate::Kind;
use crate::format::escape::md_cell;
use crate::stats::compare::fmt_p;
use crate::stats::MeanSd;

fn pm(m: &MeanSd, digits: usize) -> String {
    format!("{:.*} ± {:.*}", digits, m.mean, digits, m.sd)
}

/// The report's markdown.
pub(super) fn report(
    s: &Summary,
    opts: &ReproduceOptions,
    published: Option<&Published>,
) -> String {
    let mut r = String::new();
    r.push_str(
        "# exobench reproduction: gait phases from joint angles on the virtual Wearable Walker\n\n",
    );
    r.push_str(&format!(
        "{} virtual subjects (seed {}), protocol `{}`, testbed `{}`, {}-fold contiguous cross-validation. \
         Mean ± standard deviation over subjects. Scores: `{}`.\n\n",
        s.subjects,
        s.seed,
        crate::defaults::origin(&opts.protocol),
        crate::defaults::origin(&opts.testbed),
        opts.folds,
        s.scores_dir.display()
    ));
    r.push_str("## Cross-validated phase estimation (calibration trial)\n\n");
    r.push_str("| estimator | RMSE | published | accuracy (%) | published | monotonicity | published | training per fold (s) |\n");
    r.push_str("|---|---|---|---|---|---|---|---|\n");
    for e in &s.estimators {
        let cv = published.and_then(|p| p.cross_validation.as_ref());
        let fig = |m: Option<&BTreeMap<Kind, f64>>| {
            m.and_then(|m| m.get(&e.estimator))
                .map_or("—".to_owned(), |v| v.to_string())
        };
        let prmse = fig(cv.map(|c| &c.rmse));
        let pacc = fig(cv.map(|c| &c.accuracy));
        let pmono = fig(published
            .and_then(|p| p.monotonicity.as_ref())
            .map(|m| &m.value));
        r.push_str(&format!(
            "| {} | {} | {prmse} | {} | {pacc} | {} | {pmono} | {:.3} |\n",
            e.estimator.name(),
            pm(&e.rmse, 3),
            pm(&e.accuracy, 2),
            pm(&e.monotonicity, 4),
            e.train_seconds
        ));
    }
    let cites: Vec<&str> = [
        published
            .and_then(|p| p.cross_validation.as_ref())
            .map(|c| c.cite.as_str()),
        published
            .and_then(|p| p.monotonicity.as_ref())
            .map(|m| m.cite.as_str()),
    ]
    .into_iter()
    .flatten()
    .collect();
    if !cites.is_empty() {
        r.push_str(&format!("\nPublished: {}.\n", cites.join("; ")));
    }
    closed_loop_section(&mut r, s, published);
    r.push_str("## The reference's findings\n\n");
    r.push_str(&seeds_line(s));
    for c in &s.checks {
        r.push_str(&format!("- {}\n", c.line()));
        if !c.note.is_empty() {
            r.push_str(&format!("  ({})\n", c.note));
        }
    }
    r.push_str(
        "\nA ✗ is a difference of the virtual testbed from the real experiment; the remedy is in the \
         simulator (testbeds/wearable_walker_sim.yaml), never in the indicator.\n\n",
    );
    paired_section(&mut r, s);
    online_section(&mut r, s);
    r.push_str("## Figures\n\n");
    match &s.figures {
        Ok(drawn) => {
            for d in drawn {
                let Some(f) = d
                    .files
                    .iter()
                    .find(|f| f.extension().is_some_and(|e| e == "png"))
                else {
                    continue;
                };
                let name = f
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                // The title as the image's alt text, and what it shows in
                // words beneath (opening with the title): the figure read
                // without the picture.
                r.push_str(&format!(
                    "![{}](figures/{name})\n\n{}\n\n",
                    md_cell(&d.title),
                    md_cell(&d.desc)
                ));
            }
            r.push_str("Each also as SVG beside it, with the same title and description.\n");
        }
        Err(why) => r.push_str(&format!("No figures: {why}.\n")),
    }
    r
}

/// What the findings' seed tallies are from, or why there are none.
fn seeds_line(s: &Summary) -> String {
    let Some(shipped) = super::shipped().filter(|sh| !sh.seeds.is_empty()) else {
        return String::new();
    };
    if s.checks.iter().any(|c| c.seeds.is_some()) {
        format!(
            "Beside each finding, on how many of the {} seeds of the summary shipped with this build it holds \
             (`exobench reproduce --seeds {}`, run by exobench {}; the reproduction guide has the table): \
             one that holds here and not on all of them is marked seed-dependent.\n\n",
            shipped.seeds.len(),
            shipped.seeds.len(),
            shipped.build
        )
    } else {
        format!(
            "The summary over seeds shipped with this build is of {} subjects, {} folds, protocol `{}` and testbed `{}` \
             as they were then; this run is not, so its findings are not marked with it.\n\n",
            shipped.subjects, shipped.folds, shipped.protocol, shipped.testbed
        )
    }
}

/// An interval's level when it is not 95 % to the tenth of a point.
fn level(l: f64) -> String {
    if (l - 0.95).abs() < 5e-4 {
        String::new()
    } else {
        format!(" at {:.1} %", 100.0 * l)
    }
}

/// The paired comparisons, a table per comparison table.
fn paired_section(r: &mut String, s: &Summary) {
    if s.paired.is_empty() {
        return;
    }
    r.push_str(
        "## Paired comparisons over subjects\n\n\
         Every subject is calibrated with every estimator and walks every trial, so each pair is \
         compared subject by subject: the median of the differences a − b, the Hodges–Lehmann \
         estimate with its 95 % interval (its level named where the exact distribution of few \
         subjects allows no 95 %), and Wilcoxon's signed-rank test (exact for up to 25 \
         differences without ties, else the normal approximation), its p Holm-adjusted over the \
         table (`exobench::stats::compare`).\n",
    );
    let mut table = "";
    for p in &s.paired {
        if p.table != table {
            table = &p.table;
            r.push_str(&format!(
                "\n### {table}\n\n| a − b | measure | subjects | median difference | Hodges–Lehmann [95 %] | W | p | p (Holm) |\n|---|---|---|---|---|---|---|---|\n"
            ));
        }
        match &p.result {
            Some(x) => r.push_str(&format!(
                "| {} − {} | {} | {} | {:.4} | {:.4} [{:.4}, {:.4}]{} | {} | {} | {} |\n",
                p.a,
                p.b,
                p.measure,
                x.n,
                x.median_difference,
                x.hodges_lehmann,
                x.ci.low,
                x.ci.high,
                level(x.ci_level),
                x.test.statistic,
                fmt_p(x.test.p),
                fmt_p(p.p_holm)
            )),
            None => r.push_str(&format!(
                "| {} − {} | {} | {} | | | | | |\n",
                p.a,
                p.b,
                p.measure,
                crate::stats::compare::TOO_FEW
            )),
        }
    }
    r.push('\n');
}

/// A difference ours − theirs, or a dash without theirs.
fn diff(ours: f64, theirs: Option<f64>, digits: usize) -> (String, String) {
    match theirs {
        Some(t) => (format!("{t:.digits$}"), format!("{:+.digits$}", ours - t)),
        None => ("—".into(), "—".into()),
    }
}

/// The closed-loop table as the reference published it (its estimator in
/// the loop, its training row first), every cell beside ours; then the
/// indicators of each estimator in the loop.
fn closed_loop_section(r: &mut String, s: &Summary, published: Option<&Published>) {
    let table = published
        .and_then(|p| p.closed_loop.as_ref())
        .filter(|c| c.estimator == s.in_the_loop);
    r.push_str(&format!(
        "\n## Closed loop: the {} in the loop of every controller\n\n\
         Trained on each subject's whole calibration trial (no cross-validation) and scored on it \
         (the training row), then run as the phase source of every closed-loop trial. Ours is the \
         mean ± sd over subjects; the difference is ours − published.\n\n\
         | | RMSE | published | difference | accuracy (%) | published | difference |\n\
         |---|---|---|---|---|---|---|\n",
        s.in_the_loop.name()
    ));
    let cell = |label: &str, rmse: &MeanSd, acc: &MeanSd, theirs: Option<PublishedCell>| {
        let (pr, dr) = diff(rmse.mean, theirs.map(|c| c.rmse), 2);
        let (pa, da) = diff(acc.mean, theirs.map(|c| c.accuracy), 2);
        format!(
            "| {label} | {} | {pr} | {dr} | {} | {pa} | {da} |\n",
            pm(rmse, 3),
            pm(acc, 2)
        )
    };
    if let Some(t) = s.training.first() {
        r.push_str(&cell(
            "training (whole calibration trial)",
            &t.rmse,
            &t.accuracy,
            table.map(|c| c.training),
        ));
    }
    for t in s.trials.iter().filter(|t| t.estimator == s.in_the_loop) {
        r.push_str(&cell(
            &t.trial,
            &t.rmse,
            &t.accuracy,
            table.and_then(|c| c.trials.get(&t.trial).copied()),
        ));
    }
    match table {
        Some(c) => r.push_str(&format!("\nPublished: {}.\n\n", c.cite)),
        None => r.push_str(
            "\nThe protocol publishes no closed-loop table for this estimator, so none is \
             printed beside ours.\n\n",
        ),
    }
    let mut estimators: Vec<Kind> = s.trials.iter().map(|t| t.estimator).collect();
    estimators.dedup();
    for (k, e) in estimators.iter().enumerate() {
        if k == 0 {
            r.push_str(&format!(
                "### Smoothness and interaction forces, {} in the loop\n\n",
                e.name()
            ));
        } else {
            r.push_str(&format!(
                "### Beyond the paper: the {} in the loop\n\n\
                 The same trials with each subject's {} (trained on the whole calibration trial) \
                 as the phase source instead; the reference ran only the linear regression in the \
                 loop.\n\n",
                e.name(),
                e.name()
            ));
            if let Some(t) = s.training.iter().find(|t| t.estimator == *e) {
                r.push_str(&format!(
                    "Its training row: RMSE {}, accuracy {} %.\n\n",
                    pm(&t.rmse, 3),
                    pm(&t.accuracy, 2)
                ));
            }
        }
        r.push_str("| trial | accuracy (%) | RMSE | peak torque rate (N.m/s) | RMS torque rate (N.m/s) | LDLJ | cuff force RMS (N) | around transitions (N) |\n");
        r.push_str("|---|---|---|---|---|---|---|---|\n");
        for t in s.trials.iter().filter(|t| t.estimator == *e) {
            r.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
                t.trial,
                pm(&t.accuracy, 2),
                pm(&t.rmse, 3),
                pm(&t.peak_rate, 0),
                pm(&t.rms_rate, 0),
                pm(&t.ldlj, 2),
                pm(&t.force_rms, 1),
                pm(&t.force_transition, 1)
            ));
        }
        r.push('\n');
    }
    r.push_str(
        "Torque rates, LDLJ and forces are means over the four actuated joints and the four cuffs.\n\n",
    );
}

/// Every online session: the network's running scores, and the assisted
/// part's indicators of the φ̂ the controller ran on.
fn online_section(r: &mut String, s: &Summary) {
    if s.online.is_empty() {
        return;
    }
    r.push_str("## Online training\n\n");
    for o in &s.online {
        r.push_str(&format!(
            "### `{}`{}\n\n{}. {:.0} s unassisted, then {:.0} s with {} at {} km/h; the network \
             starts from {} and {}; {:.1} training cycles per subject.\n\n\
             | the online network | accuracy (%) | RMSE |\n|---|---|---|\n\
             | windowed, averaged from {} s on | {} | {} |\n\
             | windowed, averaged over the assisted part | {} | {} |\n\
             | last 5 s before assistance | {} | |\n\
             | last 5 s of the session | {} | |\n\
             | cumulative, whole session | {} | {} |\n\n\
             | assisted part, the controller's φ̂ | value |\n|---|---|\n\
             | accuracy (%) | {} |\n| RMSE | {} |\n\
             | peak transition torque rate (N.m/s) | {} |\n\
             | cuff force RMS around transitions (N) | {} |\n\
             | cuff force RMS (N) | {} |\n\n",
            o.id,
            if o.beyond_the_paper {
                " (beyond the paper)"
            } else {
                ""
            },
            o.about,
            o.unassisted_s,
            o.assisted_s,
            o.controller,
            o.speed_kmh,
            match o.start {
                crate::config::protocol::OnlineStart::Random => "small random weights",
                crate::config::protocol::OnlineStart::Calibration =>
                    "the subject's calibration MLP",
            },
            if o.drives {
                "feeds the controller"
            } else {
                "only observes (the controller runs on the estimator of the closed-loop trials)"
            },
            o.cycles,
            o.after_s,
            pm(&o.settled_accuracy, 2),
            pm(&o.settled_rmse, 3),
            pm(&o.network_assisted_accuracy, 2),
            pm(&o.network_assisted_rmse, 3),
            pm(&o.unassisted_windowed_accuracy, 2),
            pm(&o.assisted_windowed_accuracy, 2),
            pm(&o.cumulative_accuracy, 2),
            pm(&o.cumulative_rmse, 3),
            pm(&o.assisted_accuracy, 2),
            pm(&o.assisted_rmse, 3),
            pm(&o.peak_rate, 0),
            pm(&o.force_transition, 1),
            pm(&o.force_rms, 1),
        ));
    }
}
