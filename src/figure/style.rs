//! Colours, marker shapes and dash patterns: a group is told apart by two
//! of them, so a reader who cannot tell the colours apart still can.

use plotters::style::RGBColor;

/// Okabe and Ito's palette for colour-blind readers (2008), in the order
/// used; yellow, the faintest on white, last.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(0, 0, 0),       // black
    RGBColor(240, 228, 66),  // yellow
];

/// Group `i`'s colour.
pub fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// A marker's shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// A disc.
    Circle,
    /// A triangle, point up.
    Up,
    /// A square.
    Square,
    /// A diamond.
    Diamond,
    /// A triangle, point down.
    Down,
    /// A pentagon.
    Pentagon,
}

const SHAPES: [Shape; 6] = [
    Shape::Circle,
    Shape::Up,
    Shape::Square,
    Shape::Diamond,
    Shape::Down,
    Shape::Pentagon,
];

/// Group `i`'s marker. With 8 colours and 6 shapes, no two of the first
/// 24 groups share both.
pub fn shape(i: usize) -> Shape {
    SHAPES[i % SHAPES.len()]
}

/// A shape's outline around (0, 0), in pixels, `r` from the centre (none
/// for the circle, which is drawn as one).
pub fn outline(shape: Shape, r: i32) -> Vec<(i32, i32)> {
    let rf = f64::from(r);
    let ring = |n: usize, turn: f64| -> Vec<(i32, i32)> {
        (0..n)
            .map(|k| {
                let a = turn + std::f64::consts::TAU * k as f64 / n as f64;
                (
                    (rf * a.sin()).round() as i32,
                    (-rf * a.cos()).round() as i32,
                )
            })
            .collect()
    };
    match shape {
        Shape::Circle => Vec::new(),
        Shape::Up => ring(3, 0.0),
        Shape::Down => ring(3, std::f64::consts::PI),
        Shape::Square => ring(4, std::f64::consts::FRAC_PI_4),
        Shape::Diamond => ring(4, 0.0),
        Shape::Pentagon => ring(5, 0.0),
    }
}

/// Line `i`'s dash pattern, (dash, gap) in pixels; `None` solid.
pub fn dashes(i: usize) -> Option<(u32, u32)> {
    [
        None,
        Some((10, 5)),
        Some((3, 4)),
        Some((14, 4)),
        Some((6, 6)),
    ][i % 5]
}
