//! Figures as a reader gets them: the SVG's structure (title and alt text,
//! labels, one whisker per interval, no line between categories, the
//! palette and the markers) and its honest axes.

use std::path::Path;

use exobench::config::pi_definition::Direction;
use exobench::figure::{
    describe, svg, Category, Dot, DotGroup, Dots, Figure, Line, Lines, Mark, Plot,
};

/// Every element `<tag …>` of `svg`, as its text.
fn elements<'a>(svg: &'a str, tag: &str) -> Vec<&'a str> {
    let open = format!("<{tag} ");
    let mut out = Vec::new();
    let mut at = 0;
    while let Some(i) = svg[at..].find(&open) {
        let start = at + i;
        let end = start + svg[start..].find('>').unwrap() + 1;
        out.push(&svg[start..end]);
        at = end;
    }
    out
}

/// Attribute `name` of one element's text.
fn attr<'a>(element: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let i = element.find(&key)? + key.len();
    Some(&element[i..i + element[i..].find('"')?])
}

/// The text content of every `<text>` element.
fn texts(svg: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut at = 0;
    while let Some(i) = svg[at..].find("<text ") {
        let start = at + i;
        let body = start + svg[start..].find('>').unwrap() + 1;
        let end = body + svg[body..].find("</text>").unwrap();
        out.push(
            svg[body..end]
                .trim()
                .replace("&amp;", "&")
                .replace("&lt;", "<")
                .replace("&gt;", ">"),
        );
        at = end;
    }
    out
}

/// The Okabe–Ito colours of the first three groups, as plotters writes them.
const BLUE: &str = "#0072B2";
const VERMILLION: &str = "#D55E00";
const GREEN: &str = "#009E73";

/// A value and its interval, or none.
type Value = Option<(f64, Option<(f64, f64)>)>;

/// Three groups' values at three conditions (`values[group][condition]`).
fn dots_figure(values: [[Value; 3]; 3]) -> Figure {
    let names = [
        "Lab A: fsm, linear",
        "Lab B: blend, mlp",
        "Lab C: sfsm, linear",
    ];
    Figure {
        title: "Transition peak rate per condition".into(),
        subtitle: "Each submission's mean over 4 subjects. Whiskers: 95 % interval of the mean."
            .into(),
        x_label: "condition".into(),
        y_label: "transition torque jerk, transition peak rate (N.m/s)".into(),
        better: Some(Direction::Lower),
        plot: Plot::Dots(Dots {
            categories: vec![
                Category {
                    label: "FSM, 1 km/h, treadmill".into(),
                    id: "02".into(),
                },
                Category {
                    label: "Blend, 3.5 km/h, treadmill".into(),
                    id: "05".into(),
                },
                Category {
                    label: "sFSM, overground".into(),
                    id: "08".into(),
                },
            ],
            groups: names
                .iter()
                .zip(values)
                .map(|(name, points)| DotGroup {
                    name: (*name).into(),
                    points: points
                        .iter()
                        .map(|p| p.map(|(value, interval)| Dot { value, interval }))
                        .collect(),
                })
                .collect(),
        }),
    }
}

#[test]
fn a_dot_figure_names_everything_and_draws_one_whisker_per_interval() {
    if exobench::figure::font().is_err() {
        super::skip::skip("a TrueType font", "apt-get install fonts-dejavu-core");
        return;
    }
    let fig = dots_figure([
        [
            Some((3000.0, Some((2800.0, 3200.0)))),
            Some((3100.0, Some((2900.0, 3350.0)))),
            Some((2950.0, Some((2700.0, 3150.0)))),
        ],
        [
            Some((1000.0, Some((900.0, 1100.0)))),
            Some((1050.0, None)),
            Some((980.0, Some((930.0, 1030.0)))),
        ],
        [Some((1200.0, Some((1100.0, 1300.0)))), None, None],
    ]);
    let s = svg(&fig, Path::new("fig.svg")).unwrap();
    // The title and the alt text, first inside the root, as screen readers
    // look for them.
    let open = s.find('>').unwrap();
    assert!(s[..open].starts_with("<svg") && s[..open].contains("role=\"img\""));
    assert!(
        s[open + 1..].starts_with("<title id=\"fig-title\">Transition peak rate per condition</title><desc id=\"fig-desc\">"),
        "{}",
        &s[..open + 200]
    );
    let desc = describe(&fig);
    for what in [
        "FSM, 1 km/h, treadmill (02): Lab A: fsm, linear 3000 [2800, 3200], \
         Lab B: blend, mlp 1000 [900, 1100], Lab C: sfsm, linear 1200 [1100, 1300].",
        "(05): Lab A: fsm, linear 3100 [2900, 3350], Lab B: blend, mlp 1050.",
        "sFSM, overground (08): Lab A: fsm, linear 2950 [2700, 3150], Lab B: blend, mlp 980 [930, 1030].",
        "lower is better",
    ] {
        assert!(desc.contains(what), "{what} not in: {desc}");
    }
    assert!(s.contains(&exobench::format::escape::xml_text(&desc)));
    // The reader's words on the page: the conditions by label with their
    // ids beneath, the quantity with its unit, the direction, the legend.
    let t = texts(&s);
    let all = t.join(" | ");
    for what in [
        "(02)",
        "(05)",
        "(08)",
        "transition torque jerk, transition peak rate (N.m/s)",
        "Lower is better ↓",
        "Lab A: fsm, linear",
        "Lab C: sfsm, linear",
        "condition",
    ] {
        assert!(t.iter().any(|x| x.contains(what)), "{what} not in {all}");
    }
    for word in ["FSM,", "Blend,", "sFSM,", "overground", "3.5"] {
        assert!(all.contains(word), "{word} not in {all}");
    }
    // One whisker (one polyline of six points: cap, bar, cap) per value
    // with an interval, in its group's colour, and no other line in a
    // group's colour: nothing joins two categories.
    for (colour, whiskers) in [(BLUE, 3), (VERMILLION, 2), (GREEN, 1)] {
        let lines: Vec<&str> = elements(&s, "polyline")
            .into_iter()
            .filter(|e| attr(e, "stroke") == Some(colour))
            .collect();
        assert_eq!(lines.len(), whiskers, "{colour}: {lines:?}");
        for l in &lines {
            assert_eq!(
                attr(l, "points").unwrap().split_whitespace().count(),
                6,
                "{l}"
            );
        }
    }
    // A marker per value, a shape per group as well as a colour: discs for
    // the first, triangles for the second, squares for the third (one more
    // of each in the legend).
    let filled = |tag: &str, colour: &str| {
        elements(&s, tag)
            .into_iter()
            .filter(|e| attr(e, "fill") == Some(colour))
            .collect::<Vec<_>>()
    };
    assert_eq!(filled("circle", BLUE).len(), 3 + 1);
    let triangles = filled("polygon", VERMILLION);
    assert_eq!(triangles.len(), 3 + 1);
    assert!(triangles
        .iter()
        .all(|p| attr(p, "points").unwrap().split_whitespace().count() == 3));
    let squares = filled("polygon", GREEN);
    assert_eq!(squares.len(), 1 + 1);
    assert!(squares
        .iter()
        .all(|p| attr(p, "points").unwrap().split_whitespace().count() == 4));
    assert!(filled("circle", VERMILLION).is_empty() && filled("circle", GREEN).is_empty());
}

/// The numbers on the y axis: the texts that parse as numbers.
fn y_ticks(svg: &str) -> Vec<f64> {
    texts(svg)
        .iter()
        .filter_map(|t| t.trim().parse().ok())
        .collect()
}

#[test]
fn a_constant_series_says_its_values_are_equal_on_a_readable_range() {
    if exobench::figure::font().is_err() {
        super::skip::skip("a TrueType font", "apt-get install fonts-dejavu-core");
        return;
    }
    let v = Some((100.0, None));
    let mut fig = dots_figure([[v, v, v], [v, v, v], [None, None, None]]);
    fig.better = Some(Direction::Higher);
    let s = svg(&fig, Path::new("fig.svg")).unwrap();
    assert!(
        texts(&s).iter().any(|t| t == "All values are equal: 100."),
        "{:?}",
        texts(&s)
    );
    assert!(describe(&fig).contains("All values are equal: 100."));
    assert!(texts(&s).iter().any(|t| t == "Higher is better ↑"));
    // The axis spans 100 ± 10, not the 99 to 100.8 that makes rounding
    // look like a difference.
    let ticks = y_ticks(&s);
    let (lo, hi) = ticks
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    assert!(lo <= 92.0 && hi >= 108.0, "ticks {ticks:?}");
    // Values that differ are not called equal.
    let fig = dots_figure([
        [Some((100.0, None)), Some((99.0, None)), None],
        [None; 3],
        [None; 3],
    ]);
    let s = svg(&fig, Path::new("fig.svg")).unwrap();
    assert!(!s.contains("All values are equal"));
}

#[test]
fn lines_keep_a_continuous_axis_with_marks_and_dashes() {
    if exobench::figure::font().is_err() {
        super::skip::skip("a TrueType font", "apt-get install fonts-dejavu-core");
        return;
    }
    let ramp = |k: f64| {
        (0..50)
            .map(|i| (i as f64 * 0.2, k * i as f64))
            .collect::<Vec<_>>()
    };
    let fig = Figure {
        title: "Online training: accuracy over the session".into(),
        subtitle: "Subject 1.".into(),
        x_label: "session time (s)".into(),
        y_label: "accuracy (%)".into(),
        better: Some(Direction::Higher),
        plot: Plot::Lines(Lines {
            series: vec![
                Line {
                    name: "last 5 s".into(),
                    points: ramp(1.0),
                    markers: false,
                },
                Line {
                    name: "cumulative".into(),
                    points: ramp(0.5),
                    markers: false,
                },
            ],
            marks: vec![Mark {
                x: 5.0,
                label: "assistance starts".into(),
            }],
        }),
    };
    let s = svg(&fig, Path::new("fig.svg")).unwrap();
    let t = texts(&s);
    for what in [
        "assistance starts",
        "session time (s)",
        "accuracy (%)",
        "last 5 s",
        "cumulative",
    ] {
        assert!(t.iter().any(|x| x == what), "{what} not in {t:?}");
    }
    // The first line solid (one polyline of every point), the second dashed
    // (many short ones): told apart without colour.
    let of = |colour: &str| {
        elements(&s, "polyline")
            .into_iter()
            .filter(|e| attr(e, "stroke") == Some(colour))
            .count()
    };
    assert_eq!(of(BLUE), 2, "the line and its legend sample");
    assert!(of(VERMILLION) > 5, "{} dashes", of(VERMILLION));
    let d = describe(&fig);
    assert!(
        d.contains("last 5 s: from x 0 to 9.8, y between 0 and 49.")
            && d.contains("assistance starts at x 5."),
        "{d}"
    );
}

/// An element's text with XML's entities read.
fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// The text between `open` and the next `</tag>`.
fn between<'a>(svg: &'a str, open: &str, tag: &str) -> &'a str {
    let i = svg.find(open).unwrap_or_else(|| panic!("no {open}")) + open.len();
    &svg[i..i + svg[i..].find(&format!("</{tag}>")).unwrap()]
}

#[test]
fn golden_figures_hold_their_structure() {
    if exobench::figure::font().is_err() {
        super::skip::skip("a TrueType font", "apt-get install fonts-dejavu-core");
        return;
    }
    let case = super::batch::root().join("tests/data/figure_dots");
    let read = |p: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(case.join(p)).unwrap()).unwrap()
    };
    let (input, expected) = (read("input/figures.json"), read("expected/structure.json"));
    let input = input.as_object().unwrap();
    assert_eq!(input.len(), expected.as_object().unwrap().len());
    for (name, fig) in input {
        let want = &expected[name];
        let fig: Figure = serde_json::from_value(fig.clone()).unwrap();
        let s = svg(&fig, Path::new("fig.svg")).unwrap();
        assert_eq!(
            unescape(between(&s, "<title id=\"fig-title\">", "title")),
            want["title"],
            "{name}"
        );
        assert_eq!(
            unescape(between(&s, "<desc id=\"fig-desc\">", "desc")),
            want["desc"],
            "{name}"
        );
        for w in want["whiskers"].as_array().unwrap() {
            let colour = w["colour"].as_str().unwrap();
            let lines: Vec<&str> = elements(&s, "polyline")
                .into_iter()
                .filter(|e| attr(e, "stroke") == Some(colour))
                .collect();
            assert_eq!(
                lines.len() as u64,
                w["count"].as_u64().unwrap(),
                "{name} {colour}"
            );
            assert!(lines
                .iter()
                .all(|l| attr(l, "points").unwrap().split_whitespace().count() == 6));
        }
        for m in want["markers"].as_array().unwrap() {
            let colour = m["colour"].as_str().unwrap();
            let filled = |tag: &str| {
                elements(&s, tag)
                    .into_iter()
                    .filter(|e| attr(e, "fill") == Some(colour))
                    .collect::<Vec<_>>()
            };
            let count = m["count"].as_u64().unwrap() as usize;
            match &m["shape"] {
                serde_json::Value::String(c) if c == "circle" => {
                    assert_eq!(filled("circle").len(), count, "{name} {colour}");
                    assert!(filled("polygon").is_empty());
                }
                corners => {
                    let ps = filled("polygon");
                    assert_eq!(ps.len(), count, "{name} {colour}");
                    let n = corners.as_u64().unwrap() as usize;
                    assert!(ps.iter().all(|p| attr(p, "points")
                        .unwrap()
                        .split_whitespace()
                        .count()
                        == n));
                    assert!(filled("circle").is_empty());
                }
            }
        }
        let t = texts(&s);
        for w in want["texts"].as_array().unwrap() {
            let w = w.as_str().unwrap();
            assert!(t.iter().any(|x| x == w), "{name}: `{w}` not in {t:?}");
        }
    }
}

#[test]
fn a_crowded_figure_keeps_its_words_apart_in_a_browser() {
    if exobench::figure::font().is_err() {
        super::skip::skip("a TrueType font", "apt-get install fonts-dejavu-core");
        return;
    }
    let Some(mut b) = super::browser::Browser::launch() else {
        return;
    };
    // Twelve conditions with long labels, six groups with long names.
    let labels = [
        "FSM, 1 km/h, treadmill",
        "FSM, 3.5 km/h, treadmill",
        "FSM, overground",
        "sFSM, 1 km/h, treadmill",
        "sFSM, 3.5 km/h, treadmill",
        "sFSM, overground",
        "Blend, 1 km/h, treadmill",
        "Blend, 3.5 km/h, treadmill",
        "Blend, overground",
        "no assistance, 2.5 km/h, inclined treadmill",
        "Supercalifragilisticexpialidocious-controller, 1 km/h",
        "no assistance, overground",
    ];
    let fig = Figure {
        title: "Interaction force, rms transition (N) per condition: each submission's mean over \
                3 to 12 subjects, 95 % interval"
            .into(),
        subtitle: "Whiskers: the 95 % interval of the mean (t interval; percentile bootstrap, \
                   9999 resamples). Each subject's value is the mean of the rows l_thigh, l_shin, \
                   r_thigh, r_shin. From pi_interaction_force; the values are in the table below."
            .into(),
        x_label: "condition".into(),
        y_label: "interaction force, rms transition (N)".into(),
        better: Some(Direction::Lower),
        plot: Plot::Dots(Dots {
            categories: labels
                .iter()
                .enumerate()
                .map(|(i, l)| Category {
                    label: (*l).into(),
                    id: format!("{:02}", i + 2),
                })
                .collect(),
            groups: (0..6)
                .map(|g| DotGroup {
                    name: format!("Laboratory number {g} of a long name: blend-{g}, mlp-{g}"),
                    points: (0..12)
                        .map(|c| {
                            let v = 40.0 + 3.0 * g as f64 + c as f64;
                            Some(Dot {
                                value: v,
                                interval: Some((v - 5.0, v + 5.0)),
                            })
                        })
                        .collect(),
                })
                .collect(),
        }),
    };
    let dir = super::common::tmp();
    let path = dir.path().join("crowded.svg");
    std::fs::write(&path, svg(&fig, &path).unwrap()).unwrap();
    b.open(&path);
    b.assert_texts_apart("the crowded figure");
    if std::env::var_os("XX_KEEP").is_some() {
        std::fs::copy(&path, "/tmp/crowded.svg").unwrap();
    }
}
