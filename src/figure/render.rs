//! Drawing a [`Figure`] on any plotters backend: a header (title,
//! subtitle, notes), the chart, and the legend in a strip of its own to the
//! right, where it can cover neither a mark nor a label.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axis::{equal_note, range, tick, wrap};
use super::style::{colour, dashes, outline, shape, Shape};
use super::{Category, Dot, Figure, Plot};
use crate::config::pi_definition::Direction;

/// The legend's strip, pixels.
const LEGEND_W: u32 = 220;
/// Characters per line of the legend's names.
const LEGEND_CHARS: usize = 26;
/// A marker's size from centre to corner, pixels.
const MARKER: i32 = 6;
/// A strip's markers, pixels.
const SMALL: i32 = 4;

type Failure = String;

fn fail<E: std::fmt::Display>(e: E) -> Failure {
    e.to_string()
}

/// The figure's header lines under its title: the subtitle wrapped, a note
/// when every value is equal, and which way is better.
fn header_lines(fig: &Figure, chars: usize) -> Vec<String> {
    let mut lines = wrap(&fig.subtitle, chars);
    if let Some(note) = equal_note(values(&fig.plot)) {
        lines.push(note);
    }
    match fig.better {
        Some(Direction::Higher) => lines.push("Higher is better ↑".into()),
        Some(Direction::Lower) => lines.push("Lower is better ↓".into()),
        None => {}
    }
    lines
}

/// Every value a figure draws, interval ends included.
pub(super) fn values(plot: &Plot) -> Box<dyn Iterator<Item = f64> + '_> {
    match plot {
        Plot::Dots(d) => Box::new(d.groups.iter().flat_map(|g| {
            g.points.iter().flatten().flat_map(|p| {
                let (lo, hi) = p.interval.unwrap_or((p.value, p.value));
                [p.value, lo, hi]
            })
        })),
        Plot::Strip(s) => Box::new(
            s.groups
                .iter()
                .flat_map(|g| g.values.iter().flatten().copied()),
        ),
        Plot::Lines(l) => Box::new(l.series.iter().flat_map(|s| s.points.iter().map(|p| p.1))),
    }
}

/// Draws `fig` on `backend`.
pub(super) fn plot<DB: DrawingBackend>(backend: DB, fig: &Figure) -> Result<(), Failure>
where
    DB::ErrorType: 'static,
{
    let root = backend.into_drawing_area();
    root.fill(&WHITE).map_err(fail)?;
    let (w, _) = root.dim_in_pixel();
    let (main, legend) = root.split_horizontally(w.saturating_sub(LEGEND_W));
    let chars = ((w - LEGEND_W) / 8) as usize;
    let title = wrap(&fig.title, ((w - LEGEND_W) / 11) as usize);
    let lines = header_lines(fig, chars);
    let below = 16 + 23 * title.len() as i32;
    let header_h = below as u32 + 8 + 18 * lines.len() as u32;
    let (header, body) = main.split_vertically(header_h);
    for (k, l) in title.iter().enumerate() {
        header
            .draw(&Text::new(
                l.clone(),
                (12, 10 + 23 * k as i32),
                ("sans-serif", 19).into_font().color(&BLACK),
            ))
            .map_err(fail)?;
    }
    for (k, l) in lines.iter().enumerate() {
        header
            .draw(&Text::new(
                l.clone(),
                (12, below + 18 * k as i32),
                ("sans-serif", 14).into_font().color(&RGBColor(60, 60, 60)),
            ))
            .map_err(fail)?;
    }
    let (y0, y1) = range(values(&fig.plot));
    let entries = match &fig.plot {
        Plot::Dots(d) => {
            categorical(&root, &body, fig, &d.categories, (y0, y1), |chart| {
                dots(chart, d)
            })?;
            d.groups
                .iter()
                .map(|g| (g.name.clone(), Sample::Marker))
                .collect::<Vec<_>>()
        }
        Plot::Strip(s) => {
            categorical(&root, &body, fig, &s.categories, (y0, y1), |chart| {
                strip(chart, s)
            })?;
            s.groups
                .iter()
                .map(|g| (g.name.clone(), Sample::Marker))
                .collect()
        }
        Plot::Lines(l) => {
            lines_chart(&body, fig, l, (y0, y1))?;
            l.series
                .iter()
                .map(|s| (s.name.clone(), Sample::Line))
                .collect()
        }
    };
    draw_legend(&legend, header_h, &entries)?;
    root.present().map_err(fail)?;
    Ok(())
}

/// How a legend entry shows its group.
#[derive(Clone, Copy)]
enum Sample {
    Marker,
    Line,
}

type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The axes of a categorical figure, its categories' labels drawn on
/// `root` under their places (wrapped, the id beneath in grey), then its
/// marks by `marks`.
fn categorical<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    body: &DrawingArea<DB, Shift>,
    fig: &Figure,
    categories: &[Category],
    (y0, y1): (f64, f64),
    marks: impl FnOnce(&mut Chart<'_, DB>) -> Result<(), Failure>,
) -> Result<(), Failure>
where
    DB::ErrorType: 'static,
{
    let n = categories.len().max(1);
    let (bw, _) = body.dim_in_pixel();
    let per = ((bw.saturating_sub(110)) as usize / n).max(40);
    let chars = (per / 8).max(5);
    let labels: Vec<Vec<String>> = categories.iter().map(|c| wrap(&c.label, chars)).collect();
    let most = labels.iter().map(Vec::len).max().unwrap_or(1) as u32;
    let ids = categories
        .iter()
        .any(|c| !c.id.is_empty() && c.id != c.label);
    let label_h = 10 + 16 * most + if ids { 16 } else { 0 } + 30;
    let mut chart = ChartBuilder::on(body)
        .margin(10)
        .x_label_area_size(label_h)
        .y_label_area_size(90)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), y0..y1)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .max_light_lines(1)
        .x_labels(0)
        .x_desc(fig.x_label.clone())
        .y_desc(fig.y_label.clone())
        .y_labels(8)
        .y_label_formatter(&|v| tick(*v))
        .axis_desc_style(("sans-serif", 15))
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(fail)?;
    for (i, (c, lines)) in categories.iter().zip(&labels).enumerate() {
        let (px, py) = chart.backend_coord(&(i as f64, y0));
        let top = py + 8;
        for (k, l) in lines.iter().enumerate() {
            root.draw(&Text::new(
                l.clone(),
                (px, top + 16 * k as i32),
                ("sans-serif", 13)
                    .into_font()
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Center, VPos::Top)),
            ))
            .map_err(fail)?;
        }
        if ids && !c.id.is_empty() {
            root.draw(&Text::new(
                format!("({})", c.id),
                (px, top + 16 * lines.len() as i32),
                ("sans-serif", 11)
                    .into_font()
                    .color(&RGBColor(110, 110, 110))
                    .pos(Pos::new(HPos::Center, VPos::Top)),
            ))
            .map_err(fail)?;
        }
    }
    marks(&mut chart)
}

/// Group `g` of `groups`' x offset within a category, and the half width
/// of a whisker's caps.
fn offsets(groups: usize) -> (impl Fn(usize) -> f64, f64) {
    let step = (0.7 / groups.max(1) as f64).min(0.18);
    let mid = (groups.max(1) - 1) as f64 / 2.0;
    (
        move |g: usize| (g as f64 - mid) * step,
        (0.3 * step).min(0.06),
    )
}

/// Markers of `shape` in `style` at `points`.
fn markers<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    points: Vec<(f64, f64)>,
    s: Shape,
    r: i32,
    style: ShapeStyle,
) -> Result<(), Failure>
where
    DB::ErrorType: 'static,
{
    if s == Shape::Circle {
        chart
            .draw_series(
                points
                    .into_iter()
                    .map(|p| EmptyElement::at(p) + Circle::new((0, 0), r, style)),
            )
            .map_err(fail)?;
    } else {
        let outline = outline(s, r + 1);
        chart
            .draw_series(
                points
                    .into_iter()
                    .map(|p| EmptyElement::at(p) + Polygon::new(outline.clone(), style)),
            )
            .map_err(fail)?;
    }
    Ok(())
}

fn dots<DB: DrawingBackend>(chart: &mut Chart<'_, DB>, d: &super::Dots) -> Result<(), Failure>
where
    DB::ErrorType: 'static,
{
    let (off, cap) = offsets(d.groups.len());
    for (g, group) in d.groups.iter().enumerate() {
        let c = colour(g);
        for (i, p) in group.points.iter().enumerate() {
            let Some(Dot { value, interval }) = *p else {
                continue;
            };
            if !value.is_finite() {
                continue;
            }
            let x = i as f64 + off(g);
            if let Some((lo, hi)) = interval.filter(|(a, b)| a.is_finite() && b.is_finite()) {
                // One polyline per whisker: lower cap, the bar, upper cap.
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![
                            (x - cap, lo),
                            (x + cap, lo),
                            (x, lo),
                            (x, hi),
                            (x - cap, hi),
                            (x + cap, hi),
                        ],
                        c.stroke_width(2),
                    )))
                    .map_err(fail)?;
            }
            markers(chart, vec![(x, value)], shape(g), MARKER, c.filled())?;
        }
    }
    Ok(())
}

fn strip<DB: DrawingBackend>(chart: &mut Chart<'_, DB>, s: &super::Strip) -> Result<(), Failure>
where
    DB::ErrorType: 'static,
{
    let (off, _) = offsets(s.groups.len());
    for (g, group) in s.groups.iter().enumerate() {
        let c = colour(g);
        for (i, vals) in group.values.iter().enumerate() {
            let x = i as f64 + off(g);
            let pts = vals
                .iter()
                .filter(|v| v.is_finite())
                .map(|&v| (x, v))
                .collect();
            markers(chart, pts, shape(g), SMALL, c.mix(0.75).filled())?;
        }
    }
    Ok(())
}

fn lines_chart<DB: DrawingBackend>(
    body: &DrawingArea<DB, Shift>,
    fig: &Figure,
    l: &super::Lines,
    (y0, y1): (f64, f64),
) -> Result<(), Failure>
where
    DB::ErrorType: 'static,
{
    let (x0, x1) = range(l.series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let mut chart = ChartBuilder::on(body)
        .margin(10)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .max_light_lines(1)
        .x_desc(fig.x_label.clone())
        .y_desc(fig.y_label.clone())
        .x_labels(10)
        .y_labels(8)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .axis_desc_style(("sans-serif", 15))
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(fail)?;
    for m in &l.marks {
        let grey = RGBColor(120, 120, 120);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(m.x, y0), (m.x, y1)],
                6,
                4,
                grey.stroke_width(1),
            ))
            .map_err(fail)?;
        let (px, py) = chart.backend_coord(&(m.x, y1));
        body.draw(&Text::new(
            m.label.clone(),
            (
                px + 4 - body.get_base_pixel().0,
                py + 4 - body.get_base_pixel().1,
            ),
            ("sans-serif", 12).into_font().color(&grey),
        ))
        .map_err(fail)?;
    }
    for (i, s) in l.series.iter().enumerate() {
        let c = colour(i);
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        match dashes(i) {
            None => {
                chart
                    .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                    .map_err(fail)?;
            }
            Some((dash, gap)) => {
                chart
                    .draw_series(DashedLineSeries::new(
                        pts.clone(),
                        dash,
                        gap,
                        c.stroke_width(2),
                    ))
                    .map_err(fail)?;
            }
        }
        if s.markers {
            markers(&mut chart, pts, shape(i), SMALL, c.filled())?;
        }
    }
    Ok(())
}

/// The legend: each group's marker or line sample, and its name wrapped.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    top: u32,
    entries: &[(String, Sample)],
) -> Result<(), Failure>
where
    DB::ErrorType: 'static,
{
    let mut y = top as i32 + 14;
    for (i, (name, sample)) in entries.iter().enumerate() {
        let c = colour(i);
        match sample {
            Sample::Marker => {
                let s = shape(i);
                let at = (20, y + 8);
                if s == Shape::Circle {
                    area.draw(&Circle::new(at, MARKER, c.filled()))
                        .map_err(fail)?;
                } else {
                    let pts: Vec<(i32, i32)> = outline(s, MARKER + 1)
                        .into_iter()
                        .map(|(dx, dy)| (at.0 + dx, at.1 + dy))
                        .collect();
                    area.draw(&Polygon::new(pts, c.filled())).map_err(fail)?;
                }
            }
            Sample::Line => {
                let pts = vec![(6, y + 8), (36, y + 8)];
                match dashes(i) {
                    None => area
                        .draw(&PathElement::new(pts, c.stroke_width(2)))
                        .map_err(fail)?,
                    Some((dash, gap)) => area
                        .draw(&plotters::element::DashedPathElement::new(
                            pts,
                            dash,
                            gap,
                            c.stroke_width(2),
                        ))
                        .map_err(fail)?,
                }
            }
        }
        let lines = wrap(name, LEGEND_CHARS);
        for (k, l) in lines.iter().enumerate() {
            area.draw(&Text::new(
                l.clone(),
                (44, y + 16 * k as i32),
                ("sans-serif", 13).into_font().color(&BLACK),
            ))
            .map_err(fail)?;
        }
        y += 16 * lines.len().max(1) as i32 + 10;
    }
    Ok(())
}
