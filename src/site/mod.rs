//! `exobench site` (and `batch --site`): a batch's results as a static web
//! site a facility can publish, self-contained, working opened from disk.
//!
//! Read from a batch's output folder: every trial's `result.json` and
//! `failures.csv`. The boards are ranked again from the results by the
//! same [`Accumulator`] the batch ranks with, so the site's tables are the
//! batch's, and their CSV and JSON are written beside them by the same
//! writer ([`leaderboard::render`]). Written into the site folder:
//!
//! - `index.html`: the boards per protocol (the facility's, then those of
//!   labs' own protocols), the submissions, the PI definitions, the
//!   failures; `submissions.csv`/`.json` behind its table;
//! - `boards/<protocol>_<version>.html`: per condition and over all, a
//!   sortable table per PI with intervals and tie groups;
//!   `<stem>.csv`/`.json` beside it; an SVG figure per headline PI (each
//!   controller per condition);
//! - `submissions/<name>.html`: per subject × condition values, its
//!   subjects against the board's spread (SVG), failures with their
//!   reasons, provenance; `<name>.csv`/`.json` beside it;
//! - `pis/<pi>.html`: what each PI measures, its parameters, which way is
//!   better, how it is aggregated; `<pi>.json` beside it;
//! - `style.css`, `sort.js`.
//!
//! Every page's foot and every data file carries the batch's digest
//! ([`batch_digest`]). Every text from a submission is escaped by the
//! templates ([`crate::html`]); file names are made from names the batch
//! checked against the name grammar, and every path written is checked to
//! lie below the site folder. With [`SiteOptions::pseudonyms`]
//! every subject id in the site is replaced by a keyed pseudonym.

mod figures;
mod pages;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Component, Path, PathBuf};

use crate::batch::leaderboard::{self, board_of, Accumulator, Entry, ALL, OWN};
use crate::batch::{gather, read_result, read_submission_record, Failure, Found, TrialResult};
use crate::config::pi_definition::Definition;
use crate::digest::Digest;
use crate::error::{Error, Result};
use crate::format::atomic::write_atomic;
use crate::transport::wire::Key;

/// What to build and where.
#[derive(Debug, Clone)]
pub struct SiteOptions {
    /// A batch's output folder (`batch --out`, or `merge --out`).
    pub batch: PathBuf,
    /// The site folder.
    pub out: PathBuf,
    /// Subject ids replaced by pseudonyms keyed by this key; none: shown
    /// as the submissions give them.
    pub pseudonyms: Option<Key>,
}

/// What a site build wrote.
#[derive(Debug, Clone, Default)]
pub struct SiteSummary {
    /// Boards.
    pub boards: usize,
    /// Submission pages.
    pub submissions: usize,
    /// Every file written.
    pub written: Vec<PathBuf>,
    /// Why there are no figures, if there are none.
    pub no_figures: Option<String>,
}

/// The site folder, confining every write to lie below it.
struct Out {
    root: PathBuf,
    written: Vec<PathBuf>,
}

impl Out {
    /// Writes `rel` (a `/`-separated path of plain names) below the root.
    fn write(&mut self, rel: &str, bytes: &[u8]) -> Result<()> {
        let path = Path::new(rel);
        let plain = path.components().all(|c| match c {
            Component::Normal(n) => n.to_str().is_some_and(|n| !n.starts_with('.')),
            _ => false,
        });
        if !plain || rel.is_empty() {
            return Err(Error::in_field(
                &self.root,
                "",
                format!("`{rel}`: not a path below the site folder"),
            ));
        }
        let p = self.root.join(path);
        write_atomic(&p, bytes)?;
        self.written.push(p);
        Ok(())
    }
}

/// A board: its protocol, version and whether the facility's.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct BoardId {
    protocol: String,
    version: String,
}

impl BoardId {
    fn official(&self) -> bool {
        !self.version.contains(OWN)
    }

    /// Its files' stem: the leaderboard's, a name the grammar allows but
    /// for the `+` of a lab's own protocol.
    fn stem(&self) -> String {
        format!("{}_{}", self.protocol, self.version)
    }
}

/// A submission as the site shows it.
#[derive(Debug, Clone, Default)]
struct SubInfo {
    name: String,
    lab: String,
    controller: String,
    estimator: String,
    description: String,
    board: Option<(String, String)>,
    trials: usize,
    failures: usize,
}

/// Per board and headline PI, per condition: (submission, subject, value)
/// of every subject of every submission, the value averaged over the
/// PI's rows and the subject's runs.
type Spread = BTreeMap<(String, String, String), BTreeMap<String, Vec<(String, String, f64)>>>;

/// Per board, each condition's label as its results give it (labels that
/// differ between submissions joined by " / ").
type Labels = BTreeMap<(String, String), BTreeMap<String, String>>;

/// The digest of a batch's results: every trial's id and key, in id order,
/// then every failure. Two sites of one batch show the same digest.
pub fn batch_digest(found: &[Found], failures: &[Failure]) -> String {
    let mut d = Digest::new();
    for f in found {
        d.text(&f.id).text(&f.key);
    }
    for f in failures {
        d.text(&f.id).text(&f.reason);
    }
    d.hex()
}

/// A submission's name as a file name: its folders joined by `~`, which the
/// name grammar leaves out of names, so no two submissions share one.
fn slug(name: &str) -> String {
    name.replace('/', "~")
}

/// Subject ids replaced by keyed pseudonyms.
struct Pseudonyms<'a>(Option<&'a Key>);

impl Pseudonyms<'_> {
    /// The subject's name in the site.
    fn subject(&self, submission: &str, subject: &str) -> String {
        match self.0 {
            None => subject.to_owned(),
            Some(k) => {
                let tag = k.keyed_digest(format!("{submission}\0{subject}").as_bytes());
                format!("P{}", &tag[..8])
            }
        }
    }

    /// `text` with every `subject_<id>` of a file or run name replaced.
    fn text(&self, submission: &str, text: &str) -> String {
        if self.0.is_none() {
            return text.to_owned();
        }
        const AT: &str = "subject_";
        let mut out = String::with_capacity(text.len());
        let mut rest = text;
        while let Some(i) = rest.find(AT) {
            out.push_str(&rest[..i + AT.len()]);
            rest = &rest[i + AT.len()..];
            let end = rest
                .find(|c: char| !c.is_ascii_alphanumeric())
                .unwrap_or(rest.len());
            if end > 0 {
                out.push_str(&self.subject(submission, &rest[..end]));
            }
            rest = &rest[end..];
        }
        out.push_str(rest);
        out
    }
}

/// The failures a batch listed (`failures.csv`), none when it has none.
fn read_failures(batch: &Path) -> Result<Vec<Failure>> {
    let path = batch.join("failures.csv");
    if !path.is_file() {
        return Ok(Vec::new());
    }
    let mut r = csv::ReaderBuilder::new()
        .delimiter(b';')
        .from_path(&path)
        .map_err(|e| Error::in_field(&path, "", e.to_string()))?;
    let mut out = Vec::new();
    for (i, rec) in r.records().enumerate() {
        let rec =
            rec.map_err(|e| Error::in_field(&path, format!("line {}", i + 2), e.to_string()))?;
        let (Some(id), Some(reason)) = (rec.get(0), rec.get(1)) else {
            return Err(Error::in_field(
                &path,
                format!("line {}", i + 2),
                "needs the columns trial;reason",
            ));
        };
        out.push(Failure {
            id: id.to_owned(),
            reason: reason.to_owned(),
        });
    }
    Ok(out)
}

/// (protocol, version, pi, condition, submission, subject): one subject's
/// headline values.
type SpreadKey = (String, String, String, String, String, String);

/// Each (pi, row, column, condition, subject)'s run values of one
/// submission's results.
type Values = BTreeMap<(String, String, String, String, String), Vec<f64>>;

/// The first pass over the results: the boards' accumulator, every
/// submission's headline information, and each subject's headline values
/// for the spreads.
fn first_pass(
    found: &[Found],
    defs: &BTreeMap<String, Definition>,
) -> Result<(Accumulator, BTreeMap<String, SubInfo>, Spread, Labels)> {
    let mut acc = Accumulator::default();
    let mut labels: Labels = BTreeMap::new();
    let mut subs: BTreeMap<String, SubInfo> = BTreeMap::new();
    let mut spread_runs: BTreeMap<SpreadKey, Vec<f64>> = BTreeMap::new();
    for f in found {
        let r: TrialResult = read_result(&f.path)?;
        check_names(&r, &f.path)?;
        let board = board_of(&r);
        let info = subs.entry(r.submission.clone()).or_default();
        if info.name.is_empty() {
            // The description is in the manifest's record, once per
            // submission, not in each result.
            info.description = read_submission_record(&f.path, &r)?.manifest.description;
        }
        info.name = r.submission.clone();
        info.lab = r.lab.clone();
        info.controller = r.controller.clone();
        info.estimator = r.estimator.clone();
        info.board = Some(board.clone());
        info.trials += 1;
        let board_labels = labels.entry(board.clone()).or_default();
        for (cond, label) in &r.conditions {
            match board_labels.get_mut(cond) {
                None => {
                    board_labels.insert(cond.clone(), label.clone());
                }
                Some(l) if !l.split(" / ").any(|x| x == label) => {
                    l.push_str(" / ");
                    l.push_str(label);
                }
                Some(_) => {}
            }
        }
        for s in &r.scores {
            let Some(def) = defs.get(&s.pi) else { continue };
            if def.is_headline(&s.row, &s.column) {
                spread_runs
                    .entry((
                        board.0.clone(),
                        board.1.clone(),
                        s.pi.clone(),
                        s.condition.clone(),
                        r.submission.clone(),
                        s.subject.clone(),
                    ))
                    .or_default()
                    .push(s.value);
            }
        }
        acc.add(&r, defs);
    }
    let mut spread: Spread = BTreeMap::new();
    for ((p, v, pi, cond, sub, subject), vals) in spread_runs {
        let finite: Vec<f64> = vals.into_iter().filter(|v| v.is_finite()).collect();
        if finite.is_empty() {
            continue;
        }
        let mean = finite.iter().sum::<f64>() / finite.len() as f64;
        spread
            .entry((p, v, pi))
            .or_default()
            .entry(cond)
            .or_default()
            .push((sub, subject, mean));
    }
    Ok((acc, subs, spread, labels))
}

/// Every board's table, data, figures and page.
fn write_boards(
    out: &mut Out,
    ctx: &pages::Ctx<'_>,
    boards: &BTreeMap<(String, String), Vec<Entry>>,
    spread: &Spread,
    labels: &Labels,
    batch: &Path,
) -> Result<Vec<BoardId>> {
    let defs = ctx.defs;
    let mut board_ids = Vec::new();
    for ((protocol, version), entries) in boards {
        let id = BoardId {
            protocol: protocol.clone(),
            version: version.clone(),
        };
        let files = leaderboard::render(protocol, version, entries)?;
        let stem = id.stem();
        check_stem(&stem, batch)?;
        out.write(&format!("boards/{stem}.csv"), files.csv.as_bytes())?;
        out.write(&format!("boards/{stem}.json"), &files.json)?;
        let key = (protocol.clone(), version.clone());
        let none = BTreeMap::new();
        let names = labels.get(&key).unwrap_or(&none);
        let mut figs = Vec::new();
        if ctx.figures.is_ok() {
            for (pi, fig) in figures::board(&key, entries, spread, defs, names) {
                let file = format!("{stem}_{pi}.svg");
                let svg = crate::figure::svg(&fig, &out.root.join("boards").join(&file))?;
                out.write(&format!("boards/{file}"), svg.as_bytes())?;
                // The first condition's table of the PI: the figure's first category.
                let first = entries
                    .iter()
                    .filter(|e| e.pi == pi && e.condition != ALL)
                    .map(|e| e.condition.as_str())
                    .min()
                    .unwrap_or(ALL);
                figs.push(pages::Fig {
                    table: format!("{first}-{pi}"),
                    desc: crate::figure::describe(&fig),
                    title: fig.title,
                    pi,
                    file,
                });
            }
        }
        let html = pages::board(ctx, &id, entries, &figs, names);
        out.write(&format!("boards/{stem}.html"), html.as_bytes())?;
        board_ids.push(id);
    }

    Ok(board_ids)
}

/// A submission's page, data and figures, its results read again.
fn write_submission(
    out: &mut Out,
    ctx: &pages::Ctx<'_>,
    info: &SubInfo,
    files: &[&Found],
    failures: &[Failure],
    names: &Pseudonyms<'_>,
    (spread, labels): (&Spread, &Labels),
) -> Result<()> {
    let mut values: Values = BTreeMap::new();
    let mut trials = Vec::new();
    for f in files {
        let r: TrialResult = read_result(&f.path)?;
        for s in &r.scores {
            values
                .entry((
                    s.pi.clone(),
                    s.row.clone(),
                    s.column.clone(),
                    s.condition.clone(),
                    names.subject(&info.name, &s.subject),
                ))
                .or_default()
                .push(s.value);
        }
        trials.push(pages::TrialProvenance {
            id: names.text(&info.name, &r.id),
            runs: r.runs.iter().map(|x| names.text(&info.name, x)).collect(),
            protocol: format!("{} {}", r.protocol_id, r.protocol_version),
            protocol_sha256: r.protocol_sha256.clone(),
            provenance: {
                let mut p = r.provenance.clone();
                for i in &mut p.inputs {
                    i.file = names.text(&info.name, &i.file);
                }
                p
            },
        });
    }
    let own_failures: Vec<Failure> = failures
        .iter()
        .filter(|f| owns(&info.name, &f.id))
        .map(|f| Failure {
            id: names.text(&info.name, &f.id),
            reason: names.text(&info.name, &f.reason),
        })
        .collect();
    let slug = slug(&info.name);
    let rows = pages::value_rows(&values);
    let (csv, json) = pages::values_data(ctx.digest, info, &rows)?;
    out.write(&format!("submissions/{slug}.csv"), csv.as_bytes())?;
    out.write(&format!("submissions/{slug}.json"), &json)?;
    let mut figs = Vec::new();
    if let (Ok(()), Some(board)) = (&ctx.figures, &info.board) {
        let none = BTreeMap::new();
        let names = labels.get(board).unwrap_or(&none);
        for (pi, fig) in figures::spread(spread, board, &info.name, ctx.defs, names) {
            let file = format!("{slug}_{pi}.svg");
            let svg = crate::figure::svg(&fig, &out.root.join("submissions").join(&file))?;
            out.write(&format!("submissions/{file}"), svg.as_bytes())?;
            figs.push(pages::Fig {
                table: pi.clone(),
                desc: crate::figure::describe(&fig),
                title: fig.title,
                pi,
                file,
            });
        }
    }
    let none = BTreeMap::new();
    let board_labels = info
        .board
        .as_ref()
        .and_then(|b| labels.get(b))
        .unwrap_or(&none);
    let html = pages::submission(
        ctx,
        info,
        &rows,
        &trials,
        &own_failures,
        &figs,
        board_labels,
    );
    out.write(&format!("submissions/{slug}.html"), html.as_bytes())?;
    Ok(())
}

/// Each PI definition's data and page.
fn write_pis(out: &mut Out, ctx: &pages::Ctx<'_>) -> Result<()> {
    for def in ctx.defs.values() {
        crate::names::grammar::word(&def.id).map_err(|m| Error::in_field(&def.path, "id", m))?;
        let json = serde_json::to_vec_pretty(def)
            .map_err(|e| Error::Data(format!("cannot encode {}: {e}", def.id)))?;
        out.write(&format!("pis/{}.json", def.id), &json)?;
        out.write(
            &format!("pis/{}.html", def.id),
            pages::pi(ctx, def).as_bytes(),
        )?;
    }

    Ok(())
}

/// Builds the site; see the module's documentation.
pub fn build(opts: &SiteOptions, defs: &BTreeMap<String, Definition>) -> Result<SiteSummary> {
    if !opts.batch.join("submissions").is_dir() && !opts.batch.join("failures.csv").is_file() {
        return Err(Error::in_field(
            &opts.batch,
            "",
            "not a batch's output folder (no submissions/, no failures.csv)",
        ));
    }
    let (found, mut failures) = gather(std::slice::from_ref(&opts.batch))?;
    failures.extend(read_failures(&opts.batch)?);
    failures.sort_by(|a, b| a.id.cmp(&b.id));
    failures.dedup();
    let digest = batch_digest(&found, &failures);
    let names = Pseudonyms(opts.pseudonyms.as_ref());
    let mut out = Out {
        root: opts.out.clone(),
        written: Vec::new(),
    };

    let (acc, mut subs, spread, labels) = first_pass(&found, defs)?;
    for f in &failures {
        if let Some(info) = subs.values_mut().find(|s| owns(&s.name, &f.id)) {
            info.failures += 1;
        }
    }

    let boards = acc.entries(defs);
    let mut summary = SiteSummary {
        boards: boards.len(),
        submissions: subs.len(),
        ..SiteSummary::default()
    };
    let figures_ok = crate::figure::font().map(|_| ()).map_err(str::to_owned);
    if let Err(why) = &figures_ok {
        summary.no_figures = Some(why.clone());
    }
    let ctx = pages::Ctx {
        digest: &digest,
        defs,
        figures: figures_ok.clone(),
    };

    let board_ids = write_boards(&mut out, &ctx, &boards, &spread, &labels, &opts.batch)?;

    // Second pass: a page per submission, its results read again one
    // submission at a time.
    let mut by_sub: BTreeMap<&str, Vec<&Found>> = BTreeMap::new();
    for f in &found {
        let sub = f.id.rsplit_once('/').map_or("", |(s, _)| s);
        by_sub.entry(sub).or_default().push(f);
    }
    for info in subs.values() {
        let files = by_sub.get(info.name.as_str()).map_or(&[][..], |v| &v[..]);
        let seen = (&spread, &labels);
        write_submission(&mut out, &ctx, info, files, &failures, &names, seen)?;
    }

    write_pis(&mut out, &ctx)?;

    let (csv, json) = pages::index_data(&digest, &subs)?;
    out.write("submissions.csv", csv.as_bytes())?;
    out.write("submissions.json", &json)?;
    let anonymous: Vec<Failure> = failures
        .iter()
        .filter(|f| !subs.keys().any(|s| owns(s, &f.id)))
        .cloned()
        .collect();
    let html = pages::index(&ctx, &board_ids, &subs, &anonymous, names.0.is_some());
    out.write("index.html", html.as_bytes())?;
    out.write(crate::html::STYLE_FILE, crate::html::STYLE.as_bytes())?;
    out.write(crate::html::SCRIPT_FILE, crate::html::SCRIPT.as_bytes())?;
    summary.written = out.written;
    Ok(summary)
}

/// Whether failure `id` is of submission `sub` (the submission, or one of its trials).
fn owns(sub: &str, id: &str) -> bool {
    id.strip_prefix(sub)
        .is_some_and(|rest| rest.is_empty() || rest.starts_with('/'))
}

/// A result's names are what its files will be named by: the grammar's.
fn check_names(r: &TrialResult, path: &Path) -> Result<()> {
    r.submission
        .split('/')
        .try_for_each(crate::names::grammar::word)
        .map_err(|m| Error::in_field(path, "submission", m))?;
    crate::names::grammar::word(&r.protocol_id)
        .map_err(|m| Error::in_field(path, "protocol_id", m))?;
    crate::names::grammar::word(&r.protocol_version)
        .map_err(|m| Error::in_field(path, "protocol_version", m))?;
    if !r.protocol_sha256.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(Error::in_field(path, "protocol_sha256", "not hex digits"));
    }
    Ok(())
}

/// A board's stem: names the grammar allows, and the `+` of a lab's own.
fn check_stem(stem: &str, batch: &Path) -> Result<()> {
    let ok = !stem.starts_with('.')
        && stem
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.+".contains(c));
    if ok {
        Ok(())
    } else {
        Err(Error::in_field(
            batch,
            "",
            format!("board `{stem}`: not a file name"),
        ))
    }
}

/// The conditions of a board's entries, `all` first.
fn conditions(entries: &[Entry]) -> Vec<String> {
    let set: BTreeSet<&str> = entries.iter().map(|e| e.condition.as_str()).collect();
    let mut v: Vec<String> = set
        .into_iter()
        .filter(|c| *c != ALL)
        .map(str::to_owned)
        .collect();
    if entries.iter().any(|e| e.condition == ALL) {
        v.insert(0, ALL.to_owned());
    }
    v
}
