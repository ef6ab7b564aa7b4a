//! # The paper's figures, drawn from the files of a run
//!
//! [`draw_all`] reads a run directory written by `mmuav-sim run` / `compare`:
//!
//! - `DIR/<controller>/timeseries.csv` (required per controller; one row per recorded step, the
//!   column names of the "Run output files" contract: `t, x, y, z, phi, theta, psi, x_d, ...`),
//! - `DIR/<controller>/events.csv` (optional: `t, kind, target, magnitude, description`),
//! - `DIR/summary.json` (optional: the figures of merit of issue 4's schema),
//!
//! and writes each figure as PNG and SVG into `DIR/plots/`. All controllers found are overlaid in
//! one figure, in a fixed colour per controller; references (and the true disturbances (103)) are
//! black dashed; fault, mass-change, disturbance and divergence events are numbered grey vertical
//! lines explained in a footer.
//!
//! | file stem (Scenario 1 / 2)  | paper figure | content |
//! |-----------------------------|--------------|---------|
//! | `fig06` / `fig16_position_yaw` | 6 / 16 | x, y, z, ψ with references |
//! | `fig07` / `fig17_attitude_arm` | 7 / 17 | φ, θ, q1, q2 with references |
//! | `fig08` / `fig18_rotor_forces` | 8 / 18 | the six rotor forces F1..F6 |
//! | `fig09` / `fig19_control_inputs` | 9 / 19 | U1..U4 |
//! | `fig10` / `fig20_arm_torques` | 10 / 20 | τ1, τ2 |
//! | `fig11` / `fig21_disturbances_1_4` | 11 / 21 | estimates of α1..α4 against the true ones |
//! | `fig12` / `fig22_disturbances_5_7` | 12 / 22 | estimates of α5, α6, α71, α72 against the true ones |
//! | `fig13` / `fig23_path_3d` | 13 / 23 | the 3D path (projected 3D line chart) |
//! | `fig14` / `fig24_sliding_position_yaw` | 14 / 24 | s_x, s_y, s_z, s_ψ |
//! | `fig15` / `fig25_sliding_attitude_arm` | 15 / 25 | s_φ, s_θ, s_q1, s_q2 |
//! | `fig26_criteria` | 26 | ISE / IAE / ITAE bars for x, y, z (needs `summary.json`) |
//! | `chattering` | - (ours) | increment energy and total variation of U1..U3, τ, rotor forces per controller, log scale (needs `summary.json` with `chattering`) |
//!
//! The scenario (hence the figure numbers) is taken from `summary.json`'s `"scenario"` field; when
//! it names neither scenario 1 nor 2 the stems carry no `figNN_` prefix.
//!
//! Text is drawn with the Ubuntu Light typeface embedded by `epaint_default_fonts` (registered with
//! plotters' `ab_glyph` backend), so nothing depends on the fonts of the machine. Long series are
//! reduced to at most [`MAX_DRAWN_POINTS`] points per curve by min/max decimation, which keeps the
//! envelope of chattering signals.
//!
//! Errors ([`PlotError`]) name the file, and for CSV fields the line and the column; nothing here
//! panics on bad input. A column the contract lists but a file lacks only removes that curve (for
//! example `dhat_*` from a controller without an observer); an estimate column that is zero
//! throughout (the contract's "0 when no observer") is not drawn either.

use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::plot_style::{controller_color, font};

mod bars;
mod catalogue;
mod data;
mod path3d;
mod pil;
#[cfg(test)]
mod tests;
mod time_figure;

pub use catalogue::{draw_all, draw_estimation};
use data::{controller_rank, io_err, longest, same_in_all, segments};
pub use data::{
    decimate, read_events, read_run, read_runs, read_summary, AxisMetrics, ControllerSummary,
    Event, Run, Summary, ESTIMATION_COLUMNS,
};
pub use pil::draw_pil_histogram;

/// Name of the output sub-directory of a run directory.
pub const PLOT_DIR: &str = "plots";

/// Upper bound of the points drawn per curve (min/max decimation above it).
pub const MAX_DRAWN_POINTS: usize = 4000;

/// Columns of `timeseries.csv` that must be present (the rest of the contract is optional).
pub const REQUIRED_COLUMNS: [&str; 7] = ["t", "x", "y", "z", "phi", "theta", "psi"];

/// Every numeric column of the contract that a figure uses: the writer's
/// [`TIMESERIES_HEADER`](crate::output::TIMESERIES_HEADER) without its last column, `status`,
/// which is not drawn.
pub const KNOWN_COLUMNS: &[&str] = match crate::output::TIMESERIES_HEADER.split_last() {
    Some((_status, numeric)) => numeric,
    None => &[],
};

/// Table 6 of the paper, "proposed control method" row: (ISE, IAE, ITAE) for x, y, z.
const PAPER_TABLE6: [[f64; 3]; 3] = [[0.12, 0.11, 0.012], [1.34, 1.02, 0.12], [10.24, 7.21, 1.32]];

/// Why the figures could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// A file or directory could not be read, created or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// A CSV field that is not a number (or not the expected type).
    #[error("{}: line {line}, column `{column}`: {message}", path.display())]
    Field {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number in the file.
        line: u64,
        /// The header name of the column.
        column: String,
        /// What is wrong with the field.
        message: String,
    },
    /// A required column is absent from a CSV header.
    #[error("{}: missing required column `{column}`", path.display())]
    MissingColumn {
        /// The CSV file.
        path: PathBuf,
        /// The column that is absent.
        column: String,
    },
    /// A structural problem of a file (CSV record length, JSON syntax or schema, no data rows).
    #[error("{}: {message}", path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// The run directory holds no `<controller>/timeseries.csv`.
    #[error("{}: no run found (expected <controller>/timeseries.csv below it)", dir.display())]
    NoRuns {
        /// The directory searched.
        dir: PathBuf,
    },
    /// The embedded font could not be registered with plotters.
    #[error("cannot register the embedded font: {0}")]
    Font(String),
    /// Plotters failed to draw or encode a figure.
    #[error("drawing {}: {message}", path.display())]
    Draw {
        /// The output file.
        path: PathBuf,
        /// The plotters error.
        message: String,
    },
}

// ---------------------------------------------------------------------------------------------
// Style
// ---------------------------------------------------------------------------------------------

const REF_COLOR: RGBColor = RGBColor(0, 0, 0);
const GRID_COLOR: RGBColor = RGBColor(215, 215, 215);
const LIGHT_GRID_COLOR: RGBColor = RGBColor(240, 240, 240);
const EVENT_COLOR: RGBColor = RGBColor(120, 120, 120);
const PAPER_COLOR: RGBColor = RGBColor(150, 150, 150);

/// Registers the embedded typefaces once per process ([`crate::plot_style`]).
fn register_fonts() -> Result<(), PlotError> {
    crate::plot_style::register_fonts().map_err(PlotError::Font)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Dash {
    Solid,
    Dashed,
}

#[derive(Debug, Clone)]
struct LegendItem {
    label: String,
    color: RGBColor,
    dash: Dash,
    /// The run it names (`None`: a reference or other non-run item).
    run: Option<usize>,
}

// ---------------------------------------------------------------------------------------------
// Figure descriptions (backend independent)
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone)]
struct Curve {
    /// The run whose measured column this is (`None` for a reference).
    run: Option<usize>,
    color: RGBColor,
    dash: Dash,
    points: Vec<(f64, f64)>,
}

#[derive(Debug, Clone)]
struct Panel {
    title: String,
    y_label: String,
    curves: Vec<Curve>,
}

/// A numbered event line.
#[derive(Debug, Clone)]
struct Marker {
    t: f64,
    color: RGBColor,
}

#[derive(Debug, Clone)]
struct Header {
    title: String,
    legend: Vec<LegendItem>,
    /// Footer lines (event list).
    footer: Vec<String>,
}

#[derive(Debug, Clone)]
struct TimeFigure {
    header: Header,
    panels: Vec<Panel>,
    cols: usize,
    t_range: (f64, f64),
    markers: Vec<Marker>,
    size: (u32, u32),
}

#[derive(Debug, Clone)]
struct Curve3 {
    color: RGBColor,
    dash: Dash,
    points: Vec<(f64, f64, f64)>,
    /// The run diverged: its path does not set the axes and is cut where it leaves them.
    diverged: bool,
}

#[derive(Debug, Clone)]
struct PathFigure {
    header: Header,
    curves: Vec<Curve3>,
}

#[derive(Debug, Clone)]
struct BarSeries {
    color: RGBColor,
    /// The run was stopped as diverged (its integrals cover a shorter time).
    diverged: bool,
    /// `values[criterion][axis]`.
    values: [[Option<f64>; 3]; 3],
}

#[derive(Debug, Clone)]
struct BarFigure {
    header: Header,
    series: Vec<BarSeries>,
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

trait Figure {
    fn size(&self) -> (u32, u32);
    /// `bitmap`: the target is the PNG rasteriser (see [`draw_polyline`]).
    fn render<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        bitmap: bool,
    ) -> DrawResult<DB>;
}

fn save<F: Figure>(fig: &F, dir: &Path, stem: &str) -> Result<Vec<PathBuf>, PlotError> {
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    let draw_err = |path: &Path, e: String| PlotError::Draw {
        path: path.to_path_buf(),
        message: e,
    };
    {
        let root = BitMapBackend::new(&png, fig.size()).into_drawing_area();
        fig.render(&root, true)
            .map_err(|e| draw_err(&png, e.to_string()))?;
        root.present().map_err(|e| draw_err(&png, e.to_string()))?;
    }
    {
        let root = SVGBackend::new(&svg, fig.size()).into_drawing_area();
        fig.render(&root, false)
            .map_err(|e| draw_err(&svg, e.to_string()))?;
        root.present().map_err(|e| draw_err(&svg, e.to_string()))?;
    }
    Ok(vec![png, svg])
}

/// Draws title, legend and footer; returns the body area.
fn draw_header<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    h: &Header,
) -> Result<DrawingArea<DB, Shift>, DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let (w, _) = root.dim_in_pixel();
    let (title, rest) = root.split_vertically(46);
    title.draw(&Text::new(
        h.title.clone(),
        ((w / 2) as i32, 12),
        font(24).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Top,
        )),
    ))?;
    let (legend, rest) = rest.split_vertically(32);
    let lf = font(17);
    let mut x = 60i32;
    for item in &h.legend {
        let y = 14;
        match item.dash {
            Dash::Solid => legend.draw(&PathElement::new(
                vec![(x, y), (x + 36, y)],
                item.color.stroke_width(3),
            ))?,
            Dash::Dashed => {
                for k in 0..3 {
                    legend.draw(&PathElement::new(
                        vec![(x + 14 * k, y), (x + 14 * k + 8, y)],
                        item.color.stroke_width(2),
                    ))?;
                }
            }
        }
        legend.draw(&Text::new(item.label.clone(), (x + 44, y - 9), lf.clone()))?;
        let (tw, _) = legend.estimate_text_size(&item.label, &lf)?;
        x += 44 + tw as i32 + 30;
    }
    let footer_h = if h.footer.is_empty() {
        6
    } else {
        10 + 20 * h.footer.len() as u32
    };
    let (_, total_h) = rest.dim_in_pixel();
    let (body, footer) = rest.split_vertically(total_h.saturating_sub(footer_h));
    let ff = font(15);
    for (i, line) in h.footer.iter().enumerate() {
        footer.draw(&Text::new(
            line.clone(),
            (20, 4 + 20 * i as i32),
            ff.clone(),
        ))?;
    }
    Ok(body)
}

/// Largest magnitude an axis shows: values beyond it (a diverging run) are drawn at the edge.
const AXIS_LIMIT: f64 = 1e12;

/// Axis range over the finite values, with a margin; within `+-AXIS_LIMIT`.
fn finite_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        let v = v.clamp(-AXIS_LIMIT, AXIS_LIMIT);
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * (1.0 + lo.abs().max(hi.abs())) {
        let pad = (0.1 * lo.abs()).max(0.1);
        return (lo - pad, hi + pad);
    }
    (lo - 0.06 * span, hi + 0.06 * span)
}

/// A tick label for an axis spanning `span`: decimals from the span, zero printed as `0`.
fn tick_label(v: f64, span: f64) -> String {
    let span = if span.is_finite() && span > 0.0 {
        span
    } else {
        1.0
    };
    if v.abs() <= 1e-6 * span {
        return "0".into();
    }
    let a = v.abs();
    if a >= 1e5 || span < 1e-3 {
        return format!("{v:.2e}");
    }
    let decimals = (-(span / 10.0).log10()).ceil().clamp(0.0, 6.0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// A number in running text (event times and magnitudes, bar values): 3 significant digits,
/// trailing zeros dropped.
fn number(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.2e}")
    } else {
        let decimals = (2.0 - a.log10().floor()).clamp(0.0, 6.0) as usize;
        let s = format!("{v:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    }
}

/// Draws a polyline given in backend pixels on `root`.
///
/// plotters rasterises lines wider than one pixel as polygons whose inner joins spike far out of
/// the chart on the sharp reversals of a chattering signal; in a bitmap a curve is therefore drawn
/// as four one-pixel lines offset by one pixel (a 2x2 pen). SVG keeps real 2-pixel strokes, which
/// the viewer joins correctly.
fn draw_polyline<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    px: &[(i32, i32)],
    color: RGBColor,
    dash: Dash,
    bitmap: bool,
) -> DrawResult<DB> {
    let mut pts: Vec<(i32, i32)> = Vec::with_capacity(px.len());
    for p in px {
        if pts.last() != Some(p) {
            pts.push(*p);
        }
    }
    let (offsets, width): (&[(i32, i32)], u32) = match (bitmap, dash) {
        (true, Dash::Solid) => (&[(0, 0), (1, 0), (0, 1), (1, 1)], 1),
        (true, Dash::Dashed) => (&[(0, 0), (0, 1)], 1),
        (false, Dash::Solid) => (&[(0, 0)], 2),
        (false, Dash::Dashed) => (&[(0, 0)], 1),
    };
    for (dx, dy) in offsets {
        let shifted: Vec<(i32, i32)> = pts.iter().map(|p| (p.0 + dx, p.1 + dy)).collect();
        match dash {
            Dash::Solid => root.draw(&PathElement::new(shifted, color.stroke_width(width)))?,
            Dash::Dashed => root.draw(&plotters::element::DashedPathElement::new(
                shifted,
                8,
                5,
                color.stroke_width(width),
            ))?,
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Building the figures of a run
// ---------------------------------------------------------------------------------------------

/// Which of the paper's scenarios a summary names (1, 2 or none).
fn scenario_number(name: &str) -> Option<u32> {
    let flat: String = name
        .to_lowercase()
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .collect();
    if flat.contains("scenario1") {
        Some(1)
    } else if flat.contains("scenario2") {
        Some(2)
    } else {
        None
    }
}

struct Context<'a> {
    runs: &'a [Run],
    scenario: Option<u32>,
    scenario_label: String,
    legend: Vec<LegendItem>,
    markers: Vec<Marker>,
    footer: Vec<String>,
    t_range: (f64, f64),
}

impl Context<'_> {
    fn color(&self, i: usize) -> RGBColor {
        controller_color(&self.runs[i].controller, i)
    }

    /// Colour and legend entry of controller `name`, the `i`-th of a summary: the colour of
    /// its run when one is plotted, its own otherwise; "(diverged)" in the label when it did.
    fn summary_entry(&self, name: &str, i: usize, diverged: bool) -> (RGBColor, LegendItem) {
        let color = self
            .runs
            .iter()
            .position(|r| r.controller == name)
            .map_or_else(|| controller_color(name, i), |j| self.color(j));
        let label = if diverged {
            format!("{name} (diverged)")
        } else {
            name.to_string()
        };
        let item = LegendItem {
            label,
            color,
            dash: Dash::Solid,
            run: None,
        };
        (color, item)
    }

    /// `("fig16_position_yaw", "Fig. 16")` for offset 0 of Scenario 2.
    fn name(&self, offset: u32, stem: &str) -> (String, String) {
        match self.scenario {
            Some(s) => {
                let n = if s == 1 { 6 } else { 16 } + offset;
                (format!("fig{n:02}_{stem}"), format!("Fig. {n}. "))
            }
            None => (stem.to_string(), String::new()),
        }
    }

    fn header(&self, fig: &str, what: &str, extra: Vec<LegendItem>) -> Header {
        let mut legend = self.legend.clone();
        legend.extend(extra);
        Header {
            title: format!("{fig}{what} ({})", self.scenario_label),
            legend,
            footer: self.footer.clone(),
        }
    }
}
