//! The site's pages (templates of [`crate::html`]) and the data files
//! behind their tables.

use std::collections::BTreeMap;

use maud::{html, Markup};

use super::{conditions, slug, BoardId, SubInfo, Values, ALL};
use crate::batch::leaderboard::{Entry, INTERVAL_RULE, TIE_RULE};
use crate::batch::{Failure, Provenance};
use crate::config::pi_definition::{Better, Definition, Direction, Param};
use crate::error::{Error, Result};
use crate::format::escape::csv_field;
use crate::format::number::fmt_f64;
use crate::html::{page, Cell, Table};

/// What every page needs.
pub(super) struct Ctx<'a> {
    /// The batch's digest.
    pub digest: &'a str,
    /// The PI definitions.
    pub defs: &'a BTreeMap<String, Definition>,
    /// Whether figures could be drawn, or why not.
    pub figures: std::result::Result<(), String>,
}

/// One trial's provenance as a submission's page shows it.
pub(super) struct TrialProvenance {
    pub id: String,
    pub runs: Vec<String>,
    pub protocol: String,
    pub protocol_sha256: String,
    pub provenance: Provenance,
}

/// One value of a submission: a subject's mean over its runs.
#[derive(Debug, Clone, serde::Serialize)]
pub(super) struct ValueRow {
    pub pi: String,
    pub row: String,
    pub column: String,
    pub condition: String,
    pub subject: String,
    #[serde(with = "crate::format::number::json_f64")]
    pub value: f64,
    pub runs: usize,
}

fn footer(ctx: &Ctx) -> Markup {
    html! {
        "Batch digest " code { (ctx.digest) } ". Built by exobench " (crate::version::BUILD) "."
    }
}

fn label(row: &str, column: &str) -> String {
    [row, column]
        .iter()
        .filter(|s| !s.is_empty())
        .copied()
        .collect::<Vec<_>>()
        .join(" / ")
}

fn downloads(stem: &str, digest: &str) -> Markup {
    html! {
        p class="downloads" {
            "The data behind these tables: "
            a href={ (stem) ".csv" } { (stem) ".csv" } ", "
            a href={ (stem) ".json" } { (stem) ".json" }
            " (batch " code { (digest.get(..16).unwrap_or(digest)) } ")."
        }
    }
}

/// A figure of a page: its file, what it shows and where its values are.
pub(super) struct Fig {
    /// The PI it shows.
    pub pi: String,
    /// The SVG's file name, beside the page.
    pub file: String,
    /// Its title.
    pub title: String,
    /// What it shows, in words (its alt text, as its SVG's `<desc>`).
    pub desc: String,
    /// The in-page anchor of the table with its values.
    pub table: String,
}

fn figure_list(ctx: &Ctx, figs: &[Fig]) -> Markup {
    html! {
        @match &ctx.figures {
            Err(why) => p class="note" { "No figures: " (why) "." },
            Ok(()) => @for f in figs {
                figure {
                    img src=(f.file) alt=(f.desc);
                    figcaption {
                        (f.title) ". The values: "
                        a href={ "#" (f.table) } { "the " (f.pi) " table" } "."
                    }
                }
            },
        }
    }
}

fn value_label(def: Option<&Definition>, row: &str, column: &str) -> String {
    let l = label(row, column);
    match def.map(|d| d.unit.as_str()) {
        Some(u) if !u.is_empty() && !u.contains(',') && !l.is_empty() => format!("{l} ({u})"),
        Some(u) if !u.is_empty() && !u.contains(',') => format!("({u})"),
        _ => l,
    }
}

/// The index: boards, submissions, PI definitions, failures.
pub(super) fn index(
    ctx: &Ctx,
    boards: &[BoardId],
    subs: &BTreeMap<String, SubInfo>,
    anonymous: &[Failure],
    pseudonymized: bool,
) -> String {
    let board_table = |official: bool| Table {
        class: "boards".into(),
        head: vec![
            "board".into(),
            "protocol".into(),
            "version".into(),
            "submissions".into(),
        ],
        rows: boards
            .iter()
            .filter(|b| b.official() == official)
            .map(|b| {
                let n = subs
                    .values()
                    .filter(|s| s.board.as_ref() == Some(&(b.protocol.clone(), b.version.clone())))
                    .count();
                vec![
                    Cell::link(b.stem(), format!("boards/{}.html", b.stem())),
                    Cell::text(&b.protocol),
                    Cell::text(&b.version),
                    Cell::count(n),
                ]
            })
            .collect(),
    };
    let official = board_table(true);
    let own = board_table(false);
    let subs_table = Table {
        class: "submissions".into(),
        head: [
            "submission",
            "lab",
            "controller",
            "estimator",
            "board",
            "trials",
            "failures",
        ]
        .map(String::from)
        .to_vec(),
        rows: subs
            .values()
            .map(|s| {
                let board = s
                    .board
                    .as_ref()
                    .map(|(p, v)| format!("{p}_{v}"))
                    .unwrap_or_default();
                vec![
                    Cell::link(&s.name, format!("submissions/{}.html", slug(&s.name))),
                    Cell::text(&s.lab),
                    Cell::text(&s.controller),
                    Cell::text(&s.estimator),
                    Cell::link(&board, format!("boards/{board}.html")),
                    Cell::count(s.trials),
                    Cell::count(s.failures),
                ]
            })
            .collect(),
    };
    let pis = Table {
        class: "pis".into(),
        head: ["PI", "what it measures", "unit", "better"]
            .map(String::from)
            .to_vec(),
        rows: ctx
            .defs
            .values()
            .map(|d| {
                vec![
                    Cell::link(&d.id, format!("pis/{}.html", d.id)),
                    Cell::text(&d.description),
                    Cell::text(&d.unit),
                    Cell::text(better_text(d)),
                ]
            })
            .collect(),
    };
    let body = html! {
        p {
            (boards.len()) " boards, " (subs.len()) " submissions, "
            (subs.values().map(|s| s.trials).sum::<usize>()) " trials scored, "
            (subs.values().map(|s| s.failures).sum::<usize>() + anonymous.len()) " failures."
            @if pseudonymized { " Subject ids are shown as keyed pseudonyms." }
        }
        h2 { "Boards of the facility's protocols" }
        @if official.rows.is_empty() { p { "None." } } @else { (official.markup()) }
        h2 { "Boards of labs' own protocols" }
        p { "Trials scored with a protocol of the facility's id but other content (other PI parameters, say) are ranked on boards of their own, named by the protocol's digest." }
        @if own.rows.is_empty() { p { "None." } } @else { (own.markup()) }
        h2 { "Submissions" }
        (downloads("submissions", ctx.digest))
        (subs_table.markup())
        h2 { "Performance indicators" }
        (pis.markup())
        @if !anonymous.is_empty() {
            h2 { "Failures of submissions without results" }
            (failure_table(anonymous).markup())
        }
    };
    page("Results", 0, true, footer(ctx), body)
}

fn better_text(d: &Definition) -> String {
    let dir = |x: &Direction| match x {
        Direction::Higher => "higher",
        Direction::Lower => "lower",
    };
    match &d.better {
        None => "not ranked".into(),
        Some(Better::All(x)) => format!("{} is better", dir(x)),
        Some(Better::ByLabel(m)) => m
            .iter()
            .map(|(k, v)| format!("{k}: {}", dir(v)))
            .collect::<Vec<_>>()
            .join(", "),
    }
}

fn failure_table(failures: &[Failure]) -> Table {
    Table {
        class: "failures".into(),
        head: vec!["trial".into(), "reason".into()],
        rows: failures
            .iter()
            .map(|f| vec![Cell::text(&f.id), Cell::text(&f.reason)])
            .collect(),
    }
}

/// A board's page: per condition (`all` first), a table per PI.
pub(super) fn board(
    ctx: &Ctx,
    id: &BoardId,
    entries: &[Entry],
    figs: &[Fig],
    labels: &BTreeMap<String, String>,
) -> String {
    let stem = id.stem();
    let body = html! {
        p {
            "Protocol " code { (id.protocol) } " version " code { (id.version) } ". "
            @if id.official() {
                "One of the facility's protocols."
            } @else {
                "A lab's own protocol of this id (its content differs from the facility's), ranked apart."
            }
        }
        p { "Each submission's statistic over subjects (of each subject's value over runs), as the PI's definition declares; with the " (INTERVAL_RULE) ", and " (TIE_RULE) "." }
        (downloads(&stem, ctx.digest))
        (figure_list(ctx, figs))
        @for cond in conditions(entries) {
            h2 {
                @if cond == ALL { "All conditions" } @else {
                    "Condition " (cond)
                    @if let Some(l) = labels.get(&cond) { ": " (l) }
                }
            }
            @for (pi, rows) in by_pi(entries, &cond) {
                h3 id={ (cond) "-" (pi) } { a href={ "../pis/" (pi) ".html" } { (pi) } }
                (board_table(ctx, &rows).markup())
            }
        }
    };
    page(&format!("Board {stem}"), 1, true, footer(ctx), body)
}

fn by_pi<'a>(entries: &'a [Entry], cond: &str) -> BTreeMap<&'a str, Vec<&'a Entry>> {
    let mut m: BTreeMap<&str, Vec<&Entry>> = BTreeMap::new();
    for e in entries.iter().filter(|e| e.condition == cond) {
        m.entry(e.pi.as_str()).or_default().push(e);
    }
    m
}

fn board_table(ctx: &Ctx, rows: &[&Entry]) -> Table {
    Table {
        class: "board".into(),
        head: [
            "rank",
            "submission",
            "lab",
            "controller",
            "estimator",
            "value",
            "statistic",
            "mean",
            "sd",
            "subjects",
            "95 % low",
            "95 % high",
            "tie group",
            "p (Holm)",
            "note",
        ]
        .map(String::from)
        .to_vec(),
        rows: rows
            .iter()
            .map(|e| {
                let (lo, hi) = e.interval.map_or((f64::NAN, f64::NAN), |i| (i.low, i.high));
                let (group, p) = e.tie.map_or((Cell::text(""), Cell::number(f64::NAN)), |g| {
                    (Cell::count(g.group), Cell::number(g.p_holm))
                });
                vec![
                    Cell::count(e.rank),
                    Cell::link(
                        &e.submission,
                        format!("../submissions/{}.html", slug(&e.submission)),
                    ),
                    Cell::text(&e.lab),
                    Cell::text(&e.controller),
                    Cell::text(&e.estimator),
                    Cell::text(value_label(ctx.defs.get(&e.pi), &e.row, &e.column)),
                    Cell::text(e.statistic.name()),
                    Cell::number(e.value),
                    Cell::number(e.sd),
                    Cell::count(e.subjects),
                    Cell::number(lo),
                    Cell::number(hi),
                    group,
                    p,
                    Cell::text(note(e)),
                ]
            })
            .collect(),
    }
}

fn note(e: &Entry) -> &'static str {
    if e.subjects < crate::stats::compare::MIN_N {
        crate::stats::compare::TOO_FEW
    } else if e.tie.is_none() {
        "not a number: not tested"
    } else {
        ""
    }
}

/// A submission's values: per (PI, row, column, condition, subject), the
/// mean over its runs.
pub(super) fn value_rows(values: &Values) -> Vec<ValueRow> {
    values
        .iter()
        .map(|((pi, row, column, condition, subject), v)| {
            let finite: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
            ValueRow {
                pi: pi.clone(),
                row: row.clone(),
                column: column.clone(),
                condition: condition.clone(),
                subject: subject.clone(),
                value: if finite.is_empty() {
                    f64::NAN
                } else {
                    finite.iter().sum::<f64>() / finite.len() as f64
                },
                runs: v.len(),
            }
        })
        .collect()
}

fn encode<T: serde::Serialize>(v: &T, what: &str) -> Result<Vec<u8>> {
    let mut j = serde_json::to_vec_pretty(v)
        .map_err(|e| Error::Data(format!("cannot encode {what}: {e}")))?;
    j.push(b'\n');
    Ok(j)
}

/// A submission's values as CSV and JSON.
pub(super) fn values_data(
    digest: &str,
    info: &SubInfo,
    rows: &[ValueRow],
) -> Result<(String, Vec<u8>)> {
    let mut csv = String::from("submission;pi;row;column;condition;subject;value;runs\n");
    for r in rows {
        csv.push_str(&format!(
            "{};{};{};{};{};{};{};{}\n",
            csv_field(&info.name),
            csv_field(&r.pi),
            csv_field(&r.row),
            csv_field(&r.column),
            csv_field(&r.condition),
            csv_field(&r.subject),
            fmt_f64(r.value),
            r.runs
        ));
    }
    #[derive(serde::Serialize)]
    struct Data<'a> {
        batch: &'a str,
        submission: &'a str,
        values: &'a [ValueRow],
    }
    let json = encode(
        &Data {
            batch: digest,
            submission: &info.name,
            values: rows,
        },
        "a submission's values",
    )?;
    Ok((csv, json))
}

/// The index's submissions as CSV and JSON.
pub(super) fn index_data(
    digest: &str,
    subs: &BTreeMap<String, SubInfo>,
) -> Result<(String, Vec<u8>)> {
    #[derive(serde::Serialize)]
    struct Row<'a> {
        submission: &'a str,
        lab: &'a str,
        controller: &'a str,
        estimator: &'a str,
        board: String,
        trials: usize,
        failures: usize,
    }
    let rows: Vec<Row> = subs
        .values()
        .map(|s| Row {
            submission: &s.name,
            lab: &s.lab,
            controller: &s.controller,
            estimator: &s.estimator,
            board: s
                .board
                .as_ref()
                .map(|(p, v)| format!("{p}_{v}"))
                .unwrap_or_default(),
            trials: s.trials,
            failures: s.failures,
        })
        .collect();
    let mut csv = String::from("submission;lab;controller;estimator;board;trials;failures\n");
    for r in &rows {
        csv.push_str(&format!(
            "{};{};{};{};{};{};{}\n",
            csv_field(r.submission),
            csv_field(r.lab),
            csv_field(r.controller),
            csv_field(r.estimator),
            csv_field(&r.board),
            r.trials,
            r.failures
        ));
    }
    #[derive(serde::Serialize)]
    struct Data<'a> {
        batch: &'a str,
        submissions: &'a [Row<'a>],
    }
    let json = encode(
        &Data {
            batch: digest,
            submissions: &rows,
        },
        "the submissions",
    )?;
    Ok((csv, json))
}

/// A submission's page.
pub(super) fn submission(
    ctx: &Ctx,
    info: &SubInfo,
    rows: &[ValueRow],
    trials: &[TrialProvenance],
    failures: &[Failure],
    figs: &[Fig],
    labels: &BTreeMap<String, String>,
) -> String {
    let stem = slug(&info.name);
    let condition = |id: &str| match labels.get(id) {
        Some(l) => format!("{id}: {l}"),
        None => id.to_owned(),
    };
    let mut per_pi: BTreeMap<&str, Vec<&ValueRow>> = BTreeMap::new();
    for r in rows {
        per_pi.entry(r.pi.as_str()).or_default().push(r);
    }
    let board = info.board.as_ref().map(|(p, v)| format!("{p}_{v}"));
    let inputs = Table {
        class: "inputs".into(),
        head: vec!["trial".into(), "file".into(), "SHA-256".into()],
        rows: trials
            .iter()
            .flat_map(|t| {
                t.provenance.inputs.iter().map(|i| {
                    vec![
                        Cell::text(&t.id),
                        Cell::text(&i.file),
                        Cell::text(&i.sha256),
                    ]
                })
            })
            .collect(),
    };
    let provenance = Table {
        class: "provenance".into(),
        head: [
            "trial",
            "runs",
            "exobench",
            "protocol",
            "protocol SHA-256",
            "testbed SHA-256",
            "definitions digest",
            "image",
        ]
        .map(String::from)
        .to_vec(),
        rows: trials
            .iter()
            .map(|t| {
                vec![
                    Cell::text(&t.id),
                    Cell::text(t.runs.join(", ")),
                    Cell::text(&t.provenance.exobench),
                    Cell::text(&t.protocol),
                    Cell::text(&t.protocol_sha256),
                    Cell::text(&t.provenance.testbed_sha256),
                    Cell::text(&t.provenance.definitions_sha256),
                    Cell::text(t.provenance.image.as_deref().unwrap_or("—")),
                ]
            })
            .collect(),
    };
    let body = html! {
        dl {
            dt { "Lab" } dd { (info.lab) }
            dt { "Controller" } dd { (info.controller) }
            dt { "Estimator" } dd { (info.estimator) }
            @if !info.description.is_empty() { dt { "Description" } dd { (info.description) } }
            @if let Some(b) = &board {
                dt { "Board" } dd { a href={ "../boards/" (b) ".html" } { (b) } }
            }
        }
        (figure_list(ctx, figs))
        h2 { "Values per subject and condition" }
        p { "Each subject's mean over its runs of the condition." }
        (downloads(&stem, ctx.digest))
        @for (pi, rs) in &per_pi {
            h3 id=(pi) { a href={ "../pis/" (pi) ".html" } { (pi) } }
            (Table {
                class: "values".into(),
                head: ["subject", "condition", "value", "mean over runs", "runs"].map(String::from).to_vec(),
                rows: rs.iter().map(|r| vec![
                    Cell::text(&r.subject),
                    Cell::text(condition(&r.condition)),
                    Cell::text(value_label(ctx.defs.get(&r.pi), &r.row, &r.column)),
                    Cell::number(r.value),
                    Cell::count(r.runs),
                ]).collect(),
            }.markup())
        }
        h2 { "Failures" }
        @if failures.is_empty() { p { "None." } } @else { (failure_table(failures).markup()) }
        h2 { "Provenance" }
        (provenance.markup())
        h3 { "Input files" }
        (inputs.markup())
    };
    page(
        &format!("Submission {}", info.name),
        1,
        true,
        footer(ctx),
        body,
    )
}

/// A PI definition's page.
pub(super) fn pi(ctx: &Ctx, d: &Definition) -> String {
    let params = Table {
        class: "parameters".into(),
        head: vec!["parameter".into(), "default".into()],
        rows: d
            .parameters
            .iter()
            .map(|(k, v)| {
                vec![
                    Cell::text(k),
                    match v {
                        Param::Number(x) => Cell::number(*x),
                        Param::Text(t) => Cell::text(t),
                    },
                ]
            })
            .collect(),
    };
    let inputs = Table {
        class: "pi-inputs".into(),
        head: vec!["file type".into(), "columns or keys".into()],
        rows: d
            .inputs
            .iter()
            .map(|i| {
                vec![
                    Cell::text(&i.kind),
                    Cell::text(
                        i.columns
                            .iter()
                            .chain(&i.keys)
                            .cloned()
                            .collect::<Vec<_>>()
                            .join(", "),
                    ),
                ]
            })
            .collect(),
    };
    let labels: Vec<&String> = d
        .labels
        .iter()
        .chain(&d.row_labels)
        .chain(&d.col_labels)
        .collect();
    let body = html! {
        p { (d.description) }
        p class="downloads" { "The definition as data: " a href={ (d.id) ".json" } { (d.id) ".json" } "." }
        h2 { "Formula" }
        p { (d.formula) }
        dl {
            dt { "Version" } dd { (d.version) }
            dt { "Output" } dd { (d.output_type) }
            dt { "Unit" } dd { (d.unit) }
            @if !labels.is_empty() {
                dt { "Labels" }
                dd { (labels.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")) }
            }
            dt { "Which way is better" } dd { (better_text(d)) }
            @if let Some(h) = &d.headline { dt { "Plotted" } dd { (h) } }
            dt { "Same result within" }
            dd { "relative " (d.tolerance().relative) ", absolute " (d.tolerance().absolute)
                 @if d.tolerance.is_none() { " (the default)" } }
        }
        h2 { "Aggregation" }
        dl {
            dt { "Within a run" } dd { (d.aggregations.run) }
            dt { "Over a subject's runs" } dd { (d.aggregations.runs.iter().map(|s| s.name()).collect::<Vec<_>>().join(", ")) }
            dt { "Over subjects" } dd { (d.aggregations.subjects.iter().map(|s| s.name()).collect::<Vec<_>>().join(", ")) }
        }
        h2 { "Parameters" }
        @if params.rows.is_empty() { p { "None." } } @else { (params.markup()) }
        h2 { "Inputs" }
        (inputs.markup())
    };
    page(&d.id, 1, true, footer(ctx), body)
}
