//! The results site: every board's rows, every link, text from
//! submissions escaped, subjects pseudonymized on request, provenance;
//! then the same site in a real browser (sorting, no request off the
//! disk, a screenshot that is not blank).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use exobench::batch::{
    finish, Failure, Manifest, SubmissionRecord, TrialResult, SUBMISSION_RECORD,
};
use exobench::config::pi_definition::{load_definitions, Definition};
use exobench::pi::aggregate::Score;
use exobench::site::{build, SiteOptions};
use exobench::transport::wire::Key;

use super::browser::Browser;
use super::common::tmp;

fn defs() -> BTreeMap<String, Definition> {
    load_definitions(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("pi_definitions")).unwrap()
}

/// What a hostile lab may write in its manifest (one line each, as the
/// batch requires).
const EVIL_LAB: &str = "<img src=x onerror=alert(1)> Lab";
const EVIL_CONTROLLER: &str = "</td><script>alert(2)</script>";
const EVIL_REASON: &str = "bad file <script>alert(3)</script> & \"quotes\"";

/// A small deterministic number stream.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A batch's output written by the batch's own finishing from made-up
/// results: five submissions (one hostile, one scored with a lab's own
/// protocol), four subjects, three conditions, the headline PIs and RMSE.
/// What the fixture's conditions were, as a batch reads them from their files.
fn condition_label(cond: &str) -> &'static str {
    match cond {
        "02" => "FSM, 1 km/h, treadmill",
        "05" => "Blend, 3.5 km/h, treadmill",
        _ => "sFSM, overground",
    }
}

fn batch(at: &Path) -> PathBuf {
    let out = at.join("batch");
    let mut rng = Lcg(7);
    let subs: [(&str, &str, &str, bool); 5] = [
        ("lab_a/fsm", "Lab A", "fsm", true),
        ("lab_b/blend", "Lab B", "blend", true),
        ("lab_c/sfsm", "Lab C", "sfsm", true),
        ("lab_h/evil", EVIL_LAB, EVIL_CONTROLLER, true),
        ("lab_x/own", "Lab X", "blend", false),
    ];
    let mut results = Vec::new();
    for (sub, lab, controller, official) in subs {
        for subject in 1..=4 {
            for cond in ["02", "05", "08"] {
                let run = format!("subject_{subject:02}_cond_{cond}_run_01");
                let mut scores = Vec::new();
                let mut push = |pi: &str, row: &str, column: &str, v: f64| {
                    scores.push(Score {
                        run: run.clone(),
                        subject: format!("{subject:02}"),
                        condition: cond.into(),
                        pi: pi.into(),
                        row: row.into(),
                        column: column.into(),
                        value: v,
                    })
                };
                push("pi_phase_rmse", "", "", 0.3 + 0.2 * rng.next());
                push("pi_phase_accuracy", "all", "", 75.0 + 15.0 * rng.next());
                for joint in ["l_hip", "l_knee", "r_hip", "r_knee"] {
                    let base = if controller == "fsm" { 3000.0 } else { 900.0 };
                    push(
                        "pi_transition_torque_jerk",
                        joint,
                        "transition_peak_rate",
                        base + 500.0 * rng.next(),
                    );
                }
                for cuff in ["l_thigh", "l_shin", "r_thigh", "r_shin"] {
                    push(
                        "pi_interaction_force",
                        cuff,
                        "rms_transition",
                        40.0 + 30.0 * rng.next(),
                    );
                }
                let record = SubmissionRecord {
                    sha256: exobench::digest::sha256(sub.as_bytes()),
                    manifest: Manifest {
                        lab: lab.into(),
                        testbed: "wearable_walker".into(),
                        protocol: "exosmooth".into(),
                        controller: controller.into(),
                        estimator: "linear".into(),
                        description: "free text with <b>markup</b> & more".into(),
                    },
                    ignored: Vec::new(),
                };
                let rec_path = out.join("submissions").join(sub).join(SUBMISSION_RECORD);
                std::fs::create_dir_all(rec_path.parent().unwrap()).unwrap();
                std::fs::write(&rec_path, serde_json::to_vec(&record).unwrap()).unwrap();
                let id = format!("{sub}/{run}_session");
                let r = TrialResult {
                    key: format!("key-{id}"),
                    id: id.clone(),
                    submission: sub.into(),
                    lab: lab.into(),
                    controller: controller.into(),
                    estimator: "linear".into(),
                    manifest_sha256: record.sha256.clone(),
                    protocol_id: "exosmooth".into(),
                    protocol_version: "1.0".into(),
                    protocol_sha256: if official {
                        "aa".repeat(32)
                    } else {
                        "1b2c3d4e".repeat(8)
                    },
                    official,
                    runs: vec![run.clone()],
                    scores,
                    conditions: [(cond.to_owned(), condition_label(cond).to_owned())].into(),
                    provenance: exobench::batch::Provenance {
                        exobench: exobench::version::BUILD.into(),
                        testbed_sha256: "bb".repeat(32),
                        definitions_sha256: "cc".repeat(32),
                        inputs: vec![exobench::batch::InputFile {
                            file: format!("{run}_session.mcap"),
                            sha256: "dd".repeat(32),
                        }],
                        image: Some(format!("sha256:{}", "ee".repeat(32))),
                    },
                };
                let p = out.join("submissions").join(&id).join("result.json");
                std::fs::create_dir_all(p.parent().unwrap()).unwrap();
                std::fs::write(&p, serde_json::to_vec(&r).unwrap()).unwrap();
                results.push((id, p));
            }
        }
    }
    let failures = vec![
        Failure {
            id: "lab_a/fsm/subject_09_cond_02_run_01_session".into(),
            reason: EVIL_REASON.into(),
        },
        Failure {
            id: "lab_z/typo".into(),
            reason: "submission.yaml: unknown field `colour`".into(),
        },
    ];
    finish(&results, &failures, &defs(), &out).unwrap();
    out
}

fn site(batch: &Path, out: &Path, key: Option<Key>) {
    build(
        &SiteOptions {
            batch: batch.to_path_buf(),
            out: out.to_path_buf(),
            pseudonyms: key,
        },
        &defs(),
    )
    .unwrap();
}

/// Every file below `dir`.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The values of every `attr="…"` in `html`, unescaped as far as the
/// site's names need.
fn attributes(html: &str, attr: &str) -> Vec<String> {
    let pat = format!(" {attr}=\"");
    html.match_indices(&pat)
        .map(|(i, _)| {
            let rest = &html[i + pat.len()..];
            rest[..rest.find('"').unwrap()].replace("&amp;", "&")
        })
        .collect()
}

/// Rows of a `;`-separated file, header left out.
fn csv_rows(p: &Path) -> usize {
    std::fs::read_to_string(p).unwrap().lines().count() - 1
}

/// Body rows of the tables of class `class` in `html`.
fn body_rows(html: &str, class: &str) -> usize {
    html.split("<table class=\"sortable ")
        .skip(1)
        .filter(|t| t.starts_with(&format!("{class}\"")))
        .map(|t| {
            let body = &t[t.find("<tbody>").unwrap()..t.find("</tbody>").unwrap()];
            body.matches("<tr>").count()
        })
        .sum()
}

#[test]
fn the_site_has_every_boards_rows_every_link_resolves_and_nothing_leaves_the_disk() {
    let dir = tmp();
    let batch = batch(dir.path());
    let out = dir.path().join("site");
    site(&batch, &out, None);
    let all = files(&out);
    assert!(all.iter().all(|p| p.starts_with(&out)));
    // Boards: the facility's, and the lab's own protocol apart.
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    let boards: Vec<&PathBuf> = all
        .iter()
        .filter(|p| p.parent().unwrap().ends_with("boards") && p.extension().unwrap() == "html")
        .collect();
    assert_eq!(boards.len(), 2, "{boards:?}");
    let own = index.find("Boards of labs' own protocols").unwrap();
    let own_link = index
        .find("boards/exosmooth_1.0+lab-1b2c3d4e.html")
        .unwrap();
    assert!(own_link > own, "the lab's own board is listed apart");
    for b in &boards {
        let html = std::fs::read_to_string(b).unwrap();
        let csv = b.with_extension("csv");
        assert_eq!(body_rows(&html, "board"), csv_rows(&csv), "{}", b.display());
        assert!(b.with_extension("json").is_file());
        // Intervals and tie groups are in the rows (5 facility submissions' 4 subjects).
        assert!(html.contains("tie group") && html.contains("95 % low"));
    }
    let official = std::fs::read_to_string(out.join("boards/exosmooth_1.0.csv")).unwrap();
    assert_eq!(
        official,
        std::fs::read_to_string(batch.join("leaderboard/exosmooth_1.0.csv")).unwrap(),
        "the site's data is the batch's board"
    );
    if std::env::var_os("XX_KEEP").is_some() {
        let _ = std::process::Command::new("cp")
            .args(["-r", out.to_str().unwrap(), "/tmp/site_keep"])
            .status();
    }
    // Every link and image below the site, no page reaching out.
    for page in all.iter().filter(|p| p.extension().unwrap() == "html") {
        let html = std::fs::read_to_string(page).unwrap();
        let mut refs = attributes(&html, "href");
        refs.extend(attributes(&html, "src"));
        assert!(!refs.is_empty());
        for r in refs {
            assert!(
                !r.contains("://") && !r.starts_with("//"),
                "{}: {r}",
                page.display()
            );
            if let Some(anchor) = r.strip_prefix('#') {
                // An in-page link: to an element of this page.
                assert!(
                    html.contains(&format!("id=\"{anchor}\"")),
                    "{}: {r} is no element of the page",
                    page.display()
                );
                continue;
            }
            let target = page.parent().unwrap().join(r.split('#').next().unwrap());
            assert!(target.is_file(), "{}: {r} does not resolve", page.display());
        }
    }
    // Every submission has a page, its data beside it, its figures.
    for sub in ["lab_a~fsm", "lab_b~blend", "lab_h~evil", "lab_x~own"] {
        let page = out.join(format!("submissions/{sub}.html"));
        let html = std::fs::read_to_string(&page).unwrap();
        let csv = page.with_extension("csv");
        assert_eq!(body_rows(&html, "values"), csv_rows(&csv), "{sub}");
        // 4 subjects × 3 conditions × (1 + 1 + 4 + 4) values.
        assert_eq!(csv_rows(&csv), 4 * 3 * 10);
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(page.with_extension("json")).unwrap())
                .unwrap();
        assert_eq!(json["values"].as_array().unwrap().len(), 120);
        assert_eq!(json["batch"].as_str().unwrap().len(), 64);
        if exobench::figure::font().is_ok() {
            assert!(html.contains("pi_transition_torque_jerk.svg"));
        }
        // Provenance: the build, the digests, the inputs.
        assert!(html.contains(exobench::version::BUILD) && html.contains(&"dd".repeat(32)));
        assert!(
            html.contains(&format!("sha256:{}", "ee".repeat(32))),
            "the image"
        );
    }
    // Conditions by what their files say, in the tables' headings and cells
    // and on the figures' axes, with the id beside.
    let board = std::fs::read_to_string(out.join("boards/exosmooth_1.0.html")).unwrap();
    assert!(board.contains("Condition 02: FSM, 1 km/h, treadmill"));
    let a = std::fs::read_to_string(out.join("submissions/lab_a~fsm.html")).unwrap();
    assert!(a.contains("05: Blend, 3.5 km/h, treadmill"));
    if exobench::figure::font().is_ok() {
        let svg = std::fs::read_to_string(out.join("boards/exosmooth_1.0_pi_phase_accuracy.svg"))
            .unwrap();
        for what in [
            "<title id=\"fig-title\">",
            "<desc id=\"fig-desc\">",
            "sFSM, overground (08):",
            "(05)",
            "Higher is better",
        ] {
            assert!(svg.contains(what), "{what} not in the board's figure");
        }
        // Its alt text on the page is its description; its caption links
        // to the table of its values.
        assert!(board.contains("alt=\"Phase accuracy, all (%) per condition: each submission"));
        assert!(board.contains("href=\"#02-pi_phase_accuracy\""));
    }
    assert!(
        a.contains("subject_09_cond_02_run_01_session"),
        "its failure"
    );
    assert!(
        index.contains("lab_z/typo"),
        "a failure with no results is on the index"
    );
    // Every PI definition has a page saying which way is better.
    for d in defs().values() {
        let html = std::fs::read_to_string(out.join(format!("pis/{}.html", d.id))).unwrap();
        assert!(html.contains("Which way is better"));
    }
    let torque = std::fs::read_to_string(out.join("pis/pi_transition_torque_jerk.html")).unwrap();
    assert!(torque.contains("window_s") && torque.contains("transition_ldlj: higher"));
    // The tolerance a test plan allows: the jerk's own, the default elsewhere.
    assert!(
        torque.contains("relative 0.0000001, absolute 0.000000001"),
        "the tolerance"
    );
    let cadence = std::fs::read_to_string(out.join("pis/pi_cadence.html")).unwrap();
    assert!(
        cadence.contains("absolute 0.000000000001 (the default)"),
        "the default"
    );
}

#[test]
fn text_from_submissions_is_escaped_and_subjects_can_be_pseudonymized() {
    let dir = tmp();
    let batch = batch(dir.path());
    let out = dir.path().join("site");
    site(&batch, &out, None);
    for p in files(&out)
        .into_iter()
        .filter(|p| p.extension().unwrap() == "html")
    {
        let html = std::fs::read_to_string(&p).unwrap();
        for raw in ["<script>alert", "<img src=x", "<b>markup"] {
            assert!(!html.contains(raw), "{}: {raw}", p.display());
        }
        // The script element the site has is its own sorting script.
        assert_eq!(html.matches("<script").count(), 1, "{}", p.display());
    }
    let evil = std::fs::read_to_string(out.join("submissions/lab_h~evil.html")).unwrap();
    assert!(evil.contains("&lt;img src=x onerror=alert(1)&gt; Lab"));
    let a = std::fs::read_to_string(out.join("submissions/lab_a~fsm.html")).unwrap();
    assert!(a.contains("bad file &lt;script&gt;alert(3)&lt;/script&gt; &amp; &quot;quotes&quot;"));
    assert!(a.contains("subject_01_cond_02_run_01"));

    // Pseudonyms: no subject id left on a submission's page or data, the
    // same with the same key, others with another.
    let key = Key::from_bytes([7; 32]);
    let p1 = dir.path().join("p1");
    site(&batch, &p1, Some(key.clone()));
    let p2 = dir.path().join("p2");
    site(&batch, &p2, Some(key));
    let p3 = dir.path().join("p3");
    site(&batch, &p3, Some(Key::from_bytes([8; 32])));
    let names = |d: &Path| {
        let json: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(d.join("submissions/lab_a~fsm.json")).unwrap(),
        )
        .unwrap();
        json["values"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v["subject"].as_str().unwrap().to_owned())
            .collect::<BTreeSet<String>>()
    };
    let n1 = names(&p1);
    assert_eq!(n1.len(), 4);
    assert!(
        n1.iter().all(|n| n.starts_with('P') && n.len() == 9),
        "{n1:?}"
    );
    assert_eq!(n1, names(&p2));
    assert!(n1.is_disjoint(&names(&p3)));
    for f in files(&p1.join("submissions")) {
        if f.extension().unwrap() == "svg" {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        for id in [
            "subject_01",
            "subject_02",
            "subject_09",
            ";01;",
            "\"01\"",
            ">01<",
        ] {
            assert!(!text.contains(id), "{}: {id}", f.display());
        }
    }
    // Boards carry no subject ids: the same with and without pseudonyms.
    assert_eq!(
        std::fs::read(out.join("boards/exosmooth_1.0.csv")).unwrap(),
        std::fs::read(p1.join("boards/exosmooth_1.0.csv")).unwrap()
    );
}

/// A screenshot of the open page, written beside the tests' build as
/// `name`: its pixels and the bytes per pixel.
fn shot(b: &mut Browser, name: &str, what: &str) -> (Vec<u8>, usize) {
    let png = b.screenshot();
    let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::write(&path, &png).unwrap();
    eprintln!("screenshot of {what}: {}", path.display());
    let decoder = png::Decoder::new(std::io::Cursor::new(&png));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (buf, info.color_type.samples())
}

#[test]
fn the_site_works_in_a_real_browser() {
    let Some(mut b) = Browser::launch() else {
        return;
    };
    let dir = tmp();
    let batch = batch(dir.path());
    let out = dir.path().join("site");
    site(&batch, &out, None);
    let pages: Vec<PathBuf> = files(&out)
        .into_iter()
        .filter(|p| p.extension().unwrap() == "html")
        .collect();
    for page in &pages {
        b.open(page);
        // Every link and image resolves to a file of the site, and no
        // attribute names another host.
        let urls = b.eval(
            "Array.from(document.querySelectorAll('[href],[src]')).map(e => e.href || e.src)",
        );
        for u in urls.as_array().unwrap() {
            let u = u.as_str().unwrap();
            let path = u
                .strip_prefix("file://")
                .unwrap_or_else(|| panic!("{}: {u} is not on the disk", page.display()));
            let path = path.split('#').next().unwrap();
            assert!(Path::new(path).is_file(), "{}: {u}", page.display());
        }
        let external = b.eval(
            "Array.from(document.querySelectorAll('*')).flatMap(e => Array.from(e.attributes)).map(a => a.value).filter(v => /(^|[^a-z])(https?:)?\\/\\/[a-z]/i.test(v))",
        );
        assert_eq!(external, serde_json::json!([]), "{}", page.display());
        // Nothing failed to load.
        let broken = b.eval(
            "Array.from(document.images).filter(i => !i.complete || i.naturalWidth === 0).map(i => i.src)",
        );
        assert_eq!(broken, serde_json::json!([]), "{}", page.display());
    }
    // Each board's tables: one row per row of its CSV.
    for board in pages
        .iter()
        .filter(|p| p.parent().unwrap().ends_with("boards"))
    {
        b.open(board);
        let rows = b.eval("document.querySelectorAll('table.board tbody tr').length");
        assert_eq!(
            rows.as_u64().unwrap() as usize,
            csv_rows(&board.with_extension("csv")),
            "{}",
            board.display()
        );
        // Sorting a column leaves it sorted, both ways.
        for (col, name) in [(7, "mean"), (1, "submission")] {
            for _ in 0..2 {
                let got = b.eval(&format!(
                    "(() => {{ const t = document.querySelector('table.board'); \
                     t.tHead.rows[0].cells[{col}].click(); \
                     return [t.tHead.rows[0].cells[{col}].getAttribute('aria-sort'), \
                       Array.from(t.tBodies[0].rows).map(r => r.cells[{col}].getAttribute('data-v') ?? r.cells[{col}].textContent)]; }})()"
                ));
                let dir = got[0].as_str().unwrap().to_owned();
                let keys: Vec<String> = got[1]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_str().unwrap().to_owned())
                    .collect();
                assert!(keys.len() >= 2, "{name}");
                let ordered = keys.windows(2).all(|w| {
                    let o = match (w[0].parse::<f64>(), w[1].parse::<f64>()) {
                        (Ok(x), Ok(y)) => x.partial_cmp(&y).unwrap(),
                        _ => w[0].cmp(&w[1]),
                    };
                    if dir == "ascending" {
                        o.is_le()
                    } else {
                        o.is_ge()
                    }
                });
                assert!(ordered, "{} {name} {dir}: {keys:?}", board.display());
            }
        }
    }
    // Every figure as a reader sees it: each text inside the picture and
    // clear of every other, and something drawn in the palette's colours.
    let figures: Vec<PathBuf> = files(&out)
        .into_iter()
        .filter(|p| p.extension().unwrap() == "svg")
        .collect();
    assert!(exobench::figure::font().is_err() || !figures.is_empty());
    for fig in &figures {
        b.open(fig);
        b.assert_texts_apart(&fig.display().to_string());
    }
    if let Some(fig) = figures
        .iter()
        .find(|p| p.to_string_lossy().contains("boards/"))
    {
        b.open(fig);
        let (px, step) = shot(&mut b, "site_board_figure.png", "a board's figure");
        // The first group's blue (Okabe–Ito 0, 114, 178): marks were drawn.
        let blue = px
            .chunks(step)
            .filter(|c| c[0] < 30 && (100..130).contains(&c[1]) && (160..200).contains(&c[2]))
            .count();
        assert!(blue > 50, "{blue} blue pixels in {}", fig.display());
    }
    // No request left the disk.
    let requests = b.requests();
    assert!(!requests.is_empty());
    for r in &requests {
        assert!(
            r.starts_with("file://") || r.starts_with("data:") || r == "about:blank",
            "{r}"
        );
    }
    // The index, as a reader sees it: written beside the tests' build, not blank.
    b.open(&out.join("index.html"));
    let (px, step) = shot(&mut b, "site_index.png", "the site's index");
    let distinct: BTreeSet<&[u8]> = px.chunks(step).step_by(97).collect();
    let dark = px
        .chunks(step)
        .filter(|c| c[..3].iter().all(|&v| v < 80))
        .count();
    assert!(distinct.len() > 20, "{} colours", distinct.len());
    assert!(dark > 500, "{dark} dark pixels: no text?");
}
