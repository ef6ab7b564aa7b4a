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
use std::sync::OnceLock;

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
// Reading the run files
// ---------------------------------------------------------------------------------------------

/// One event of `events.csv`.
#[derive(Debug, Clone, Deserialize)]
pub struct Event {
    /// Time of the event, s.
    pub t: f64,
    /// Kind (`fault`, `mass_change`, `disturbance`, `divergence`, ...).
    pub kind: String,
    /// What it acts on (`U1`, `rotor3`, `m`, ...).
    #[serde(default)]
    pub target: String,
    /// Size of the event, unit depending on the kind.
    #[serde(default)]
    pub magnitude: Option<f64>,
    /// Free text.
    #[serde(default)]
    pub description: String,
}

/// The recorded series of one controller.
#[derive(Debug, Clone)]
pub struct Run {
    /// Controller name (the directory name).
    pub controller: String,
    /// Path of its `timeseries.csv`.
    pub path: PathBuf,
    /// Columns by [`KNOWN_COLUMNS`] index; `None` when the file lacks the column.
    columns: Vec<Option<Vec<f64>>>,
    /// Events of `events.csv` (empty without the file).
    pub events: Vec<Event>,
}

impl Run {
    /// The column `name`, if the file had it.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        let i = KNOWN_COLUMNS.iter().position(|c| *c == name)?;
        self.columns.get(i)?.as_deref()
    }

    /// The time column, s.
    pub fn t(&self) -> &[f64] {
        self.column("t").unwrap_or(&[])
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> PlotError + '_ {
    move |source| PlotError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn csv_err(path: &Path, e: csv::Error) -> PlotError {
    let line = e.position().map(|p| p.line());
    let message = match line {
        Some(l) => format!("line {l}: {e}"),
        None => e.to_string(),
    };
    if let csv::ErrorKind::Io(_) = e.kind() {
        if let csv::ErrorKind::Io(io) = e.into_kind() {
            return PlotError::Io {
                path: path.to_path_buf(),
                source: io,
            };
        }
    }
    PlotError::Malformed {
        path: path.to_path_buf(),
        message,
    }
}

/// Reads one `timeseries.csv` (and the `events.csv` beside it, if any).
pub fn read_run(controller: &str, path: &Path) -> Result<Run, PlotError> {
    let file = std::fs::File::open(path).map_err(io_err(path))?;
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(std::io::BufReader::new(file));
    let headers = rdr.headers().map_err(|e| csv_err(path, e))?.clone();
    // (index in KNOWN_COLUMNS, field index in the file)
    let mut map: Vec<(usize, usize)> = Vec::new();
    for (k, name) in KNOWN_COLUMNS.iter().enumerate() {
        if let Some(f) = headers.iter().position(|h| h == *name) {
            map.push((k, f));
        }
    }
    for req in REQUIRED_COLUMNS {
        if !headers.iter().any(|h| h == req) {
            return Err(PlotError::MissingColumn {
                path: path.to_path_buf(),
                column: req.to_string(),
            });
        }
    }
    let mut columns: Vec<Option<Vec<f64>>> = vec![None; KNOWN_COLUMNS.len()];
    for &(k, _) in &map {
        columns[k] = Some(Vec::new());
    }
    let mut record = csv::StringRecord::new();
    loop {
        match rdr.read_record(&mut record) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(csv_err(path, e)),
        }
        let line = record.position().map_or(0, |p| p.line());
        for &(k, f) in &map {
            let field = record.get(f).unwrap_or("");
            let v: f64 = field.parse().map_err(|_| PlotError::Field {
                path: path.to_path_buf(),
                line,
                column: KNOWN_COLUMNS[k].to_string(),
                message: format!("`{field}` is not a number"),
            })?;
            if k == 0 && !v.is_finite() {
                return Err(PlotError::Field {
                    path: path.to_path_buf(),
                    line,
                    column: "t".into(),
                    message: format!("time `{field}` is not finite"),
                });
            }
            if let Some(c) = columns[k].as_mut() {
                c.push(v);
            }
        }
    }
    if columns[0].as_ref().is_none_or(|t| t.is_empty()) {
        return Err(PlotError::Malformed {
            path: path.to_path_buf(),
            message: "no data rows".into(),
        });
    }
    let events_path = path.with_file_name("events.csv");
    let events = if events_path.is_file() {
        read_events(&events_path)?
    } else {
        Vec::new()
    };
    Ok(Run {
        controller: controller.to_string(),
        path: path.to_path_buf(),
        columns,
        events,
    })
}

/// Reads an `events.csv`.
pub fn read_events(path: &Path) -> Result<Vec<Event>, PlotError> {
    let file = std::fs::File::open(path).map_err(io_err(path))?;
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(std::io::BufReader::new(file));
    let headers = rdr.headers().map_err(|e| csv_err(path, e))?.clone();
    for req in ["t", "kind"] {
        if !headers.iter().any(|h| h == req) {
            return Err(PlotError::MissingColumn {
                path: path.to_path_buf(),
                column: req.into(),
            });
        }
    }
    let mut out = Vec::new();
    for rec in rdr.deserialize::<Event>() {
        match rec {
            Ok(ev) if ev.t.is_finite() => out.push(ev),
            Ok(ev) => {
                return Err(PlotError::Field {
                    path: path.to_path_buf(),
                    line: 0,
                    column: "t".into(),
                    message: format!("event `{}` has a non-finite time", ev.kind),
                })
            }
            Err(e) => {
                if let csv::ErrorKind::Deserialize { pos, err } = e.kind() {
                    let column = err
                        .field()
                        .and_then(|f| headers.get(f as usize))
                        .unwrap_or("?")
                        .to_string();
                    return Err(PlotError::Field {
                        path: path.to_path_buf(),
                        line: pos.as_ref().map_or(0, |p| p.line()),
                        column,
                        message: err.kind().to_string(),
                    });
                }
                return Err(csv_err(path, e));
            }
        }
    }
    Ok(out)
}

/// The figures of merit of one axis set (`{"x": .., "y": .., ...}`); `null` for a value that
/// could not be computed.
pub type AxisMetrics = BTreeMap<String, Option<f64>>;

/// One controller's entry of `summary.json` (the fields the plots use; others are ignored).
#[derive(Debug, Clone, Deserialize)]
pub struct ControllerSummary {
    /// Integral of squared error per axis.
    pub ise: AxisMetrics,
    /// Integral of absolute error per axis.
    pub iae: AxisMetrics,
    /// Integral of time-weighted absolute error per axis.
    pub itae: AxisMetrics,
    /// J1 (104).
    #[serde(default)]
    pub j1: Option<f64>,
    /// J2 (105).
    #[serde(default)]
    pub j2: Option<f64>,
    /// Whether the run was stopped as diverged.
    #[serde(default)]
    pub diverged: bool,
}

/// `summary.json` (issue 4's schema, the fields the plots use).
#[derive(Debug, Clone, Deserialize)]
pub struct Summary {
    /// Scenario name or path.
    pub scenario: String,
    /// Simulated duration, s.
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// Per controller.
    pub controllers: BTreeMap<String, ControllerSummary>,
}

/// Reads a `summary.json`.
pub fn read_summary(path: &Path) -> Result<Summary, PlotError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    serde_json::from_str(&text).map_err(|e| PlotError::Malformed {
        path: path.to_path_buf(),
        message: format!("not a summary.json of the documented schema: {e}"),
    })
}

/// Controllers in the order of the paper's comparison, then any other name alphabetically.
const CONTROLLER_ORDER: [&str; 4] = ["csmc", "adaptive-t2", "pt2fasmc", "pt2fasmc-type1"];

fn controller_rank(name: &str) -> usize {
    CONTROLLER_ORDER
        .iter()
        .position(|c| *c == name)
        .unwrap_or(CONTROLLER_ORDER.len())
}

/// Reads every `<controller>/timeseries.csv` below `run_dir`, in the paper's controller order.
pub fn read_runs(run_dir: &Path) -> Result<Vec<Run>, PlotError> {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(run_dir).map_err(io_err(run_dir))? {
        let entry = entry.map_err(io_err(run_dir))?;
        let p = entry.path();
        if p.is_dir() && p.join("timeseries.csv").is_file() {
            if let Some(name) = p.file_name().and_then(|n| n.to_str()) {
                names.push(name.to_string());
            }
        }
    }
    names.sort_by(|a, b| controller_rank(a).cmp(&controller_rank(b)).then(a.cmp(b)));
    if names.is_empty() {
        return Err(PlotError::NoRuns {
            dir: run_dir.to_path_buf(),
        });
    }
    names
        .iter()
        .map(|n| read_run(n, &run_dir.join(n).join("timeseries.csv")))
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Series preparation
// ---------------------------------------------------------------------------------------------

/// Reduces `(t, y)` to at most `max_points` points: above it, each bucket of consecutive samples
/// contributes its minimum and its maximum (in time order), so peaks and the envelope of a
/// chattering signal survive. A non-finite `y` becomes a gap (a `NaN` point) in the output.
pub fn decimate(t: &[f64], y: &[f64], max_points: usize) -> Vec<(f64, f64)> {
    let n = t.len().min(y.len());
    if n <= max_points.max(2) {
        return t[..n].iter().copied().zip(y[..n].iter().copied()).collect();
    }
    let buckets = (max_points / 2).max(1);
    let size = n.div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets + 8);
    let mut start = 0;
    while start < n {
        let end = (start + size).min(n);
        let mut lo: Option<usize> = None;
        let mut hi: Option<usize> = None;
        let mut gap = false;
        for i in start..end {
            let v = y[i];
            if !v.is_finite() {
                gap = true;
                continue;
            }
            if lo.is_none_or(|j| v < y[j]) {
                lo = Some(i);
            }
            if hi.is_none_or(|j| v > y[j]) {
                hi = Some(i);
            }
        }
        match (lo, hi) {
            (Some(a), Some(b)) if a == b => out.push((t[a], y[a])),
            (Some(a), Some(b)) => {
                let (first, second) = if a < b { (a, b) } else { (b, a) };
                out.push((t[first], y[first]));
                out.push((t[second], y[second]));
            }
            _ => {}
        }
        if gap {
            out.push((t[end - 1], f64::NAN));
        }
        start = end;
    }
    out
}

/// Splits a point list at non-finite coordinates into drawable segments.
fn segments<P: Copy>(points: &[P], finite: impl Fn(&P) -> bool) -> Vec<Vec<P>> {
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for p in points {
        if finite(p) {
            cur.push(*p);
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Same reference in every run (over the common length, relative tolerance 1e-9)?
fn same_in_all(runs: &[Run], col: &str) -> bool {
    let Some(first) = runs.iter().find_map(|r| r.column(col)) else {
        return true;
    };
    runs.iter().filter_map(|r| r.column(col)).all(|c| {
        c.iter()
            .zip(first)
            .all(|(a, b)| (a - b).abs() <= 1e-9 * (1.0 + b.abs()) || (a.is_nan() && b.is_nan()))
    })
}

/// The run with the longest record of `col`.
fn longest<'a>(runs: &'a [Run], col: &str) -> Option<&'a Run> {
    runs.iter()
        .filter(|r| r.column(col).is_some())
        .max_by_key(|r| r.t().len())
}

// ---------------------------------------------------------------------------------------------
// Style
// ---------------------------------------------------------------------------------------------

const FONT: &str = "sans-serif";
const REF_COLOR: RGBColor = RGBColor(0, 0, 0);
const GRID_COLOR: RGBColor = RGBColor(215, 215, 215);
const LIGHT_GRID_COLOR: RGBColor = RGBColor(240, 240, 240);
const EVENT_COLOR: RGBColor = RGBColor(120, 120, 120);
const PAPER_COLOR: RGBColor = RGBColor(150, 150, 150);
/// Palette of controllers beyond the four known ones.
const PALETTE: [RGBColor; 6] = [
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(127, 127, 127),
];

fn controller_color(name: &str, index: usize) -> RGBColor {
    match name {
        "csmc" => RGBColor(214, 39, 40),
        "adaptive-t2" => RGBColor(255, 127, 14),
        "pt2fasmc" => RGBColor(31, 119, 180),
        "pt2fasmc-type1" => RGBColor(44, 160, 44),
        _ => PALETTE[index % PALETTE.len()],
    }
}

/// Registers the embedded typeface once per process.
fn register_fonts() -> Result<(), PlotError> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
            .map_err(|_| {
                "Ubuntu-Light from epaint_default_fonts is not a valid font".to_string()
            })?;
        plotters::style::register_font(
            "monospace",
            FontStyle::Normal,
            epaint_default_fonts::HACK_REGULAR,
        )
        .map_err(|_| "Hack-Regular from epaint_default_fonts is not a valid font".to_string())
    })
    .clone()
    .map_err(PlotError::Font)
}

fn font(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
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

impl Figure for TimeFigure {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn render<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        bitmap: bool,
    ) -> DrawResult<DB> {
        let body = draw_header(root, &self.header)?;
        let rows = self.panels.len().div_ceil(self.cols.max(1));
        let areas = body.split_evenly((rows, self.cols.max(1)));
        let (t0, t1) = self.t_range;
        for (panel, area) in self.panels.iter().zip(areas.iter()) {
            let (y0, y1) = finite_range(
                panel
                    .curves
                    .iter()
                    .flat_map(|c| c.points.iter().map(|p| p.1)),
            );
            let mut chart = ChartBuilder::on(area)
                .caption(panel.title.clone(), font(20))
                .margin(8)
                .margin_right(20)
                .x_label_area_size(42)
                .y_label_area_size(78)
                .build_cartesian_2d(t0..t1, y0..y1)?;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc(panel.y_label.clone())
                .label_style(font(15))
                .axis_desc_style(font(17))
                .light_line_style(LIGHT_GRID_COLOR)
                .bold_line_style(GRID_COLOR)
                .y_label_formatter(&|v| tick_label(*v, y1 - y0))
                .x_label_formatter(&|v| tick_label(*v, t1 - t0))
                .x_max_light_lines(2)
                .y_max_light_lines(2)
                .draw()?;
            let area = chart.plotting_area();
            for c in &panel.curves {
                for seg in segments(&c.points, |p| p.1.is_finite()) {
                    let px: Vec<(i32, i32)> = seg
                        .iter()
                        .map(|p| area.map_coordinate(&(p.0, p.1.clamp(y0, y1))))
                        .collect();
                    draw_polyline(root, &px, c.color, c.dash, bitmap)?;
                }
            }
            // Event lines, numbered at the top; close numbers are stacked, not overprinted.
            let mut last: Option<(i32, i32)> = None;
            for (n, m) in self.markers.iter().enumerate() {
                chart.draw_series(DashedLineSeries::new(
                    vec![(m.t, y0), (m.t, y1)],
                    6,
                    4,
                    m.color.stroke_width(1),
                ))?;
                let (x, top) = chart.plotting_area().map_coordinate(&(m.t, y1));
                let level = match last {
                    Some((lx, l)) if x - lx < 16 => (l + 1) % 4,
                    _ => 0,
                };
                last = Some((x, level));
                root.draw(&Text::new(
                    format!("{}", n + 1),
                    (x + 3, top + 1 + 15 * level),
                    font(14).color(&m.color),
                ))?;
            }
        }
        Ok(())
    }
}

impl Figure for PathFigure {
    fn size(&self) -> (u32, u32) {
        (1400, 1100)
    }

    fn render<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        bitmap: bool,
    ) -> DrawResult<DB> {
        let body = draw_header(root, &self.header)?;
        // A diverged run would otherwise stretch the box until the others are a dot.
        let any_kept = self.curves.iter().any(|c| !c.diverged);
        let pts = || {
            self.curves
                .iter()
                .filter(move |c| !c.diverged || !any_kept)
                .flat_map(|c| c.points.iter())
        };
        let xr = finite_range(pts().map(|p| p.0));
        let yr = finite_range(pts().map(|p| p.1));
        let zr = finite_range(pts().map(|p| p.2));
        // plotters' 3D y axis is the vertical one: world (x, y, z) is drawn at (x, z, y).
        let mut chart = ChartBuilder::on(&body).margin(30).build_cartesian_3d(
            xr.0..xr.1,
            zr.0..zr.1,
            yr.0..yr.1,
        )?;
        chart.with_projection(|mut pb| {
            pb.yaw = 0.6;
            pb.pitch = 0.35;
            pb.scale = 0.85;
            pb.into_matrix()
        });
        chart
            .configure_axes()
            .label_style(font(15))
            .light_grid_style(GRID_COLOR)
            .bold_grid_style(GRID_COLOR.mix(0.9))
            .max_light_lines(2)
            .x_formatter(&|v| tick_label(*v, xr.1 - xr.0))
            .y_formatter(&|v| tick_label(*v, zr.1 - zr.0))
            .z_formatter(&|v| tick_label(*v, yr.1 - yr.0))
            .draw()?;
        // With this projection the x axis runs along the front-left floor edge (at y = max), the
        // y axis along the front-right edge (at x = max) and z up the back-left corner.
        let lab = font(20);
        let (xs, ys) = (xr.1 - xr.0, yr.1 - yr.0);
        let labels = [
            ("x (m)", (0.5 * (xr.0 + xr.1), zr.0, yr.1 + 0.22 * ys)),
            ("y (m)", (xr.1 + 0.22 * xs, zr.0, 0.5 * (yr.0 + yr.1))),
            ("z (m)", (xr.0, zr.1 + 0.07 * (zr.1 - zr.0), yr.1)),
        ];
        for (text, at) in labels {
            chart.draw_series(std::iter::once(Text::new(text, at, lab.clone())))?;
        }
        for c in &self.curves {
            let inside = |v: f64, r: (f64, f64)| v >= r.0 && v <= r.1;
            let finite =
                |p: &(f64, f64, f64)| inside(p.0, xr) && inside(p.1, yr) && inside(p.2, zr);
            for seg in segments(&c.points, finite) {
                let area = chart.plotting_area();
                let px: Vec<(i32, i32)> = seg
                    .iter()
                    .map(|p| {
                        area.map_coordinate(&(
                            p.0.clamp(xr.0, xr.1),
                            p.2.clamp(zr.0, zr.1),
                            p.1.clamp(yr.0, yr.1),
                        ))
                    })
                    .collect();
                draw_polyline(root, &px, c.color, c.dash, bitmap)?;
            }
            if let Some(p) = c.points.iter().find(|p| finite(p)) {
                chart.draw_series(std::iter::once(Circle::new(
                    (p.0, p.2, p.1),
                    5,
                    c.color.filled(),
                )))?;
            }
        }
        Ok(())
    }
}

impl Figure for BarFigure {
    fn size(&self) -> (u32, u32) {
        (1800, 700)
    }

    fn render<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _bitmap: bool,
    ) -> DrawResult<DB> {
        let body = draw_header(root, &self.header)?;
        let areas = body.split_evenly((1, 3));
        let names = ["ISE", "IAE", "ITAE"];
        let units = ["ISE (m²·s)", "IAE (m·s)", "ITAE (m·s²)"];
        let axes = ["x", "y", "z"];
        let n = self.series.len().max(1) as f64;
        let width = 0.8 / n;
        for (k, area) in areas.iter().enumerate() {
            let top = self
                .series
                .iter()
                .flat_map(|s| s.values[k].iter().flatten().copied())
                .filter(|v| v.is_finite())
                .fold(0.0f64, f64::max)
                .min(AXIS_LIMIT);
            let top = if top > 0.0 { top * 1.3 } else { 1.0 };
            let mut chart = ChartBuilder::on(area)
                .caption(names[k], font(20))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(78)
                .build_cartesian_2d(-0.5f64..2.5f64, 0.0..top)?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .y_max_light_lines(1)
                .x_labels(7)
                .x_desc("axis")
                .y_desc(units[k])
                .label_style(font(16))
                .axis_desc_style(font(17))
                .light_line_style(GRID_COLOR)
                .bold_line_style(GRID_COLOR.mix(0.9))
                .x_label_formatter(&|v| {
                    let i = v.round();
                    if (v - i).abs() < 1e-6 && (0.0..3.0).contains(&i) {
                        axes[i as usize].to_string()
                    } else {
                        String::new()
                    }
                })
                .y_label_formatter(&|v| tick_label(*v, top))
                .draw()?;
            for (j, s) in self.series.iter().enumerate() {
                for (a, v) in s.values[k].iter().enumerate() {
                    let x0 = a as f64 - 0.4 + j as f64 * width;
                    let x1 = x0 + width * 0.92;
                    // Values are written upwards above their bar: adjacent small bars would
                    // overprint horizontal labels.
                    let label_style = font(14).transform(FontTransform::Rotate270).pos(
                        plotters::style::text_anchor::Pos::new(
                            plotters::style::text_anchor::HPos::Left,
                            plotters::style::text_anchor::VPos::Center,
                        ),
                    );
                    let xc = 0.5 * (x0 + x1);
                    match v {
                        Some(v) if v.is_finite() => {
                            chart.draw_series(std::iter::once(Rectangle::new(
                                [(x0, 0.0), (x1, v.min(top))],
                                s.color.filled(),
                            )))?;
                            let mark = if s.diverged { "*" } else { "" };
                            let (px, py) = chart.plotting_area().map_coordinate(&(xc, v.min(top)));
                            root.draw(&Text::new(
                                format!("{}{mark}", number(*v)),
                                (px, py - 4),
                                label_style,
                            ))?;
                        }
                        _ => {
                            let (px, py) = chart.plotting_area().map_coordinate(&(xc, 0.0));
                            root.draw(&Text::new("n/a", (px, py - 4), label_style))?;
                        }
                    }
                }
            }
        }
        Ok(())
    }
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

/// A panel spec: (title, y label, measured column, reference column).
type PanelSpec<'a> = (&'a str, &'a str, &'a str, Option<&'a str>);

/// What the dashed curves of a time figure are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// No dashed curves.
    Plain,
    /// Dashed references.
    Tracking,
    /// Dashed true disturbances; all-zero estimate columns (no observer) are not drawn.
    Disturbance,
}

/// A time figure spec: (offset from the scenario's first figure, stem, title, panels, columns,
/// kind).
type FigSpec<'a> = (u32, &'a str, &'a str, Vec<PanelSpec<'a>>, usize, Kind);

/// Curves of one panel: each run's `col` solid; `reference` dashed, once in black when it is the
/// same in every run, else per run in the run's colour. `skip_zero` drops all-zero columns.
fn panel_curves(ctx: &Context, col: &str, reference: Option<&str>, skip_zero: bool) -> Vec<Curve> {
    let mut curves = Vec::new();
    // The proposed controller is drawn last among the runs so that it stays visible.
    let mut order: Vec<usize> = (0..ctx.runs.len()).collect();
    order.sort_by_key(|&i| ctx.runs[i].controller == "pt2fasmc");
    for &i in &order {
        let r = &ctx.runs[i];
        if let Some(y) = r.column(col) {
            if skip_zero && y.iter().all(|v| *v == 0.0) {
                continue;
            }
            curves.push(Curve {
                run: Some(i),
                color: ctx.color(i),
                dash: Dash::Solid,
                points: decimate(r.t(), y, MAX_DRAWN_POINTS),
            });
        }
    }
    // References on top, dashed.
    if let Some(rc) = reference {
        if same_in_all(ctx.runs, rc) {
            if let Some(r) = longest(ctx.runs, rc) {
                if let Some(y) = r.column(rc) {
                    curves.push(Curve {
                        run: None,
                        color: REF_COLOR,
                        dash: Dash::Dashed,
                        points: decimate(r.t(), y, MAX_DRAWN_POINTS),
                    });
                }
            }
        } else {
            for &i in &order {
                let r = &ctx.runs[i];
                if let Some(y) = r.column(rc) {
                    curves.push(Curve {
                        run: None,
                        color: ctx.color(i),
                        dash: Dash::Dashed,
                        points: decimate(r.t(), y, MAX_DRAWN_POINTS),
                    });
                }
            }
        }
    }
    curves
}

fn time_figure(
    ctx: &Context,
    title: Header,
    specs: &[PanelSpec],
    cols: usize,
    skip_zero: bool,
) -> Option<TimeFigure> {
    let panels: Vec<Panel> = specs
        .iter()
        .map(|(t, y, c, r)| Panel {
            title: t.to_string(),
            y_label: y.to_string(),
            curves: panel_curves(ctx, c, *r, skip_zero),
        })
        .collect();
    // Measured curves only (a figure of references alone is not worth drawing).
    let any = specs
        .iter()
        .any(|(_, _, c, _)| ctx.runs.iter().any(|r| r.column(c).is_some()));
    if !any {
        return None;
    }
    let rows = specs.len().div_ceil(cols) as u32;
    let mut header = title;
    let dashed = panels
        .iter()
        .any(|p| p.curves.iter().any(|c| c.dash == Dash::Dashed));
    let drawn = |i: usize| {
        panels
            .iter()
            .any(|p| p.curves.iter().any(|c| c.run == Some(i)))
    };
    header.legend.retain(|l| match l.run {
        Some(i) => drawn(i),
        None => dashed,
    });
    let per_run: Vec<&str> = specs
        .iter()
        .filter_map(|(_, _, _, r)| *r)
        .filter(|r| !same_in_all(ctx.runs, r))
        .collect();
    if !per_run.is_empty() {
        header.footer.insert(
            0,
            format!(
                "Dashed in a controller's colour: that controller's own {} (they differ between \
                 runs).",
                per_run
                    .iter()
                    .map(|r| display_name(r))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        );
    }
    let footer_lines = header.footer.len() as u32;
    Some(TimeFigure {
        header,
        panels,
        cols,
        t_range: ctx.t_range,
        markers: ctx.markers.clone(),
        size: (1700, 260 + 340 * rows + 20 * footer_lines),
    })
}

/// A column name as printed (`phi_d` -> `φ_d`).
fn display_name(col: &str) -> String {
    col.replace("theta", "θ")
        .replace("phi", "φ")
        .replace("psi", "ψ")
        .replace("tau", "τ")
}

fn event_label(e: &Event) -> String {
    let mut s = e.kind.replace('_', " ");
    if !e.target.is_empty() {
        s.push(' ');
        s.push_str(&e.target);
    }
    if let Some(m) = e.magnitude {
        s.push_str(&format!(" ({})", number(m)));
    }
    s
}

/// Numbered markers and the footer lines explaining them.
fn build_markers(runs: &[Run]) -> (Vec<Marker>, Vec<String>) {
    // (t, colour, label); identical (t, label) from several runs appear once.
    let mut evs: Vec<(f64, RGBColor, String)> = Vec::new();
    for (i, r) in runs.iter().enumerate() {
        for e in &r.events {
            let diverged = e.kind.to_lowercase().contains("diverg");
            let (color, label) = if diverged {
                (
                    controller_color(&r.controller, i),
                    format!("{} diverged", r.controller),
                )
            } else {
                (EVENT_COLOR, event_label(e))
            };
            if !evs
                .iter()
                .any(|(t, _, l)| (t - e.t).abs() < 1e-9 && *l == label)
            {
                evs.push((e.t, color, label));
            }
        }
    }
    evs.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Events at the same time share one line and number.
    let mut markers: Vec<Marker> = Vec::new();
    let mut texts: Vec<String> = Vec::new();
    for (t, color, label) in evs {
        match markers.last() {
            Some(m) if (m.t - t).abs() < 1e-9 && m.color == color => {
                if let Some(s) = texts.last_mut() {
                    s.push_str(", ");
                    s.push_str(&label);
                }
            }
            _ => {
                markers.push(Marker { t, color });
                texts.push(format!("{} t={} s: {}", markers.len(), number(t), label));
            }
        }
    }
    // Wrap the event list into footer lines of about 150 characters.
    let mut footer: Vec<String> = Vec::new();
    let mut line = String::new();
    for s in texts {
        let piece = if line.is_empty() {
            format!("Events: {s}")
        } else {
            format!(";  {s}")
        };
        if !line.is_empty() && line.len() + piece.len() > 150 {
            footer.push(std::mem::take(&mut line));
            line = s;
        } else {
            line.push_str(&piece);
        }
    }
    if !line.is_empty() {
        footer.push(line);
    }
    (markers, footer)
}

/// Draws every figure of the run in `run_dir` into `run_dir/plots/` (PNG and SVG) and returns
/// the paths written.
pub fn draw_all(run_dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    register_fonts()?;
    let runs = read_runs(run_dir)?;
    let summary_path = run_dir.join("summary.json");
    let summary = if summary_path.is_file() {
        Some(read_summary(&summary_path)?)
    } else {
        log::info!(
            "{}: absent, the ISE/IAE/ITAE chart is not drawn",
            summary_path.display()
        );
        None
    };
    let out_dir = run_dir.join(PLOT_DIR);
    std::fs::create_dir_all(&out_dir).map_err(io_err(&out_dir))?;

    let scenario_name = summary.as_ref().map(|s| s.scenario.clone());
    let scenario = scenario_name.as_deref().and_then(scenario_number);
    let scenario_label = match (scenario, &scenario_name) {
        (Some(n), _) => format!("Scenario {n}"),
        (None, Some(s)) => s.clone(),
        (None, None) => run_dir
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("run")
            .to_string(),
    };
    let diverged = |name: &str| {
        summary
            .as_ref()
            .and_then(|s| s.controllers.get(name))
            .is_some_and(|c| c.diverged)
    };
    let legend: Vec<LegendItem> = runs
        .iter()
        .enumerate()
        .map(|(i, r)| LegendItem {
            label: if diverged(&r.controller) {
                format!("{} (diverged)", r.controller)
            } else {
                r.controller.clone()
            },
            color: controller_color(&r.controller, i),
            dash: Dash::Solid,
            run: Some(i),
        })
        .collect();
    let t0 = runs
        .iter()
        .filter_map(|r| r.t().first())
        .fold(f64::INFINITY, |a, b| a.min(*b));
    let t1 = runs
        .iter()
        .filter_map(|r| r.t().last())
        .fold(f64::NEG_INFINITY, |a, b| a.max(*b));
    let t_range = if t1 > t0 { (t0, t1) } else { (t0, t0 + 1.0) };
    let (markers, footer) = build_markers(&runs);
    let ctx = Context {
        runs: &runs,
        scenario,
        scenario_label,
        legend,
        markers,
        footer,
        t_range,
    };
    let reference = || {
        vec![LegendItem {
            label: "reference".into(),
            color: REF_COLOR,
            dash: Dash::Dashed,
            run: None,
        }]
    };
    let truth = || {
        vec![LegendItem {
            label: "true disturbance (103)".into(),
            color: REF_COLOR,
            dash: Dash::Dashed,
            run: None,
        }]
    };
    let mut written = Vec::new();
    let mut emit = |fig: Option<TimeFigure>, stem: String| -> Result<(), PlotError> {
        match fig {
            Some(f) => {
                written.extend(save(&f, &out_dir, &stem)?);
                Ok(())
            }
            None => {
                log::info!("{stem}: no data in any run, not drawn");
                Ok(())
            }
        }
    };

    let specs: [FigSpec; 9] = [
        (
            0,
            "position_yaw",
            "Positions (x, y, z) and yaw ψ",
            vec![
                ("x", "x (m)", "x", Some("x_d")),
                ("y", "y (m)", "y", Some("y_d")),
                ("z", "z (m)", "z", Some("z_d")),
                ("yaw ψ", "ψ (rad)", "psi", Some("psi_d")),
            ],
            2,
            Kind::Tracking,
        ),
        (
            1,
            "attitude_arm",
            "Roll φ, pitch θ and arm joints q1, q2",
            vec![
                ("roll φ", "φ (rad)", "phi", Some("phi_d")),
                ("pitch θ", "θ (rad)", "theta", Some("theta_d")),
                ("joint q1", "q1 (rad)", "q1", Some("q1_d")),
                ("joint q2", "q2 (rad)", "q2", Some("q2_d")),
            ],
            2,
            Kind::Tracking,
        ),
        (
            2,
            "rotor_forces",
            "The six rotor forces",
            vec![
                ("rotor 1", "F1 (N)", "f1", None),
                ("rotor 2", "F2 (N)", "f2", None),
                ("rotor 3", "F3 (N)", "f3", None),
                ("rotor 4", "F4 (N)", "f4", None),
                ("rotor 5", "F5 (N)", "f5", None),
                ("rotor 6", "F6 (N)", "f6", None),
            ],
            2,
            Kind::Plain,
        ),
        (
            3,
            "control_inputs",
            "Control inputs U1..U4",
            vec![
                ("U1 (roll torque)", "U1 (N·m)", "u1", None),
                ("U2 (pitch torque)", "U2 (N·m)", "u2", None),
                ("U3 (yaw torque)", "U3 (N·m)", "u3", None),
                ("U4 (thrust)", "U4 (N)", "u4", None),
            ],
            2,
            Kind::Plain,
        ),
        (
            4,
            "arm_torques",
            "Torque inputs of the manipulator",
            vec![
                ("τ1 (joint 1)", "τ1 (N·m)", "tau1", None),
                ("τ2 (joint 2)", "τ2 (N·m)", "tau2", None),
            ],
            1,
            Kind::Plain,
        ),
        (
            5,
            "disturbances_1_4",
            "Disturbance estimates of α1..α4 against the true disturbances",
            vec![
                ("α1 (roll channel)", "α1 (rad/s²)", "dhat_1", Some("d_1")),
                ("α2 (pitch channel)", "α2 (rad/s²)", "dhat_2", Some("d_2")),
                ("α3 (yaw channel)", "α3 (rad/s²)", "dhat_3", Some("d_3")),
                ("α4 (z channel)", "α4 (m/s²)", "dhat_4", Some("d_4")),
            ],
            2,
            Kind::Disturbance,
        ),
        (
            6,
            "disturbances_5_7",
            "Disturbance estimates of α5, α6, α71, α72 against the true disturbances",
            vec![
                ("α5 (x channel)", "α5 (m/s²)", "dhat_5", Some("d_5")),
                ("α6 (y channel)", "α6 (m/s²)", "dhat_6", Some("d_6")),
                ("α71 (joint 1)", "α71 (rad/s²)", "dhat_71", Some("d_71")),
                ("α72 (joint 2)", "α72 (rad/s²)", "dhat_72", Some("d_72")),
            ],
            2,
            Kind::Disturbance,
        ),
        (
            8,
            "sliding_position_yaw",
            "Sliding surfaces along x, y, z and yaw ψ",
            vec![
                ("s_x", "s_x (m/s)", "s_x", None),
                ("s_y", "s_y (m/s)", "s_y", None),
                ("s_z", "s_z (m/s)", "s_z", None),
                ("s_ψ", "s_ψ (rad/s)", "s_psi", None),
            ],
            2,
            Kind::Plain,
        ),
        (
            9,
            "sliding_attitude_arm",
            "Sliding surfaces along φ, θ, q1 and q2",
            vec![
                ("s_φ", "s_φ (rad/s)", "s_phi", None),
                ("s_θ", "s_θ (rad/s)", "s_theta", None),
                ("s_q1", "s_q1 (rad/s)", "s_q1", None),
                ("s_q2", "s_q2 (rad/s)", "s_q2", None),
            ],
            2,
            Kind::Plain,
        ),
    ];
    for (offset, stem, what, panels, cols, kind) in specs {
        let (stem, fig) = ctx.name(offset, stem);
        let extra = match kind {
            Kind::Disturbance => truth(),
            Kind::Tracking => reference(),
            Kind::Plain => Vec::new(),
        };
        let header = ctx.header(&fig, what, extra);
        let skip_zero = kind == Kind::Disturbance;
        emit(time_figure(&ctx, header, &panels, cols, skip_zero), stem)?;
    }

    // Fig. 13 / 23: the 3D path.
    let (stem, fig) = ctx.name(7, "path_3d");
    let mut curves3 = Vec::new();
    let xyz = |r: &Run, c: [&str; 3]| -> Option<Vec<(f64, f64, f64)>> {
        let (x, y, z) = (r.column(c[0])?, r.column(c[1])?, r.column(c[2])?);
        let n = x.len().min(y.len()).min(z.len());
        let stride = n.div_ceil(MAX_DRAWN_POINTS).max(1);
        let mut v: Vec<_> = (0..n).step_by(stride).map(|i| (x[i], y[i], z[i])).collect();
        if n > 0 && (n - 1) % stride != 0 {
            v.push((x[n - 1], y[n - 1], z[n - 1]));
        }
        Some(v)
    };
    let run_diverged = |r: &Run| {
        diverged(&r.controller)
            || r.events
                .iter()
                .any(|e| e.kind.to_lowercase().contains("diverg"))
    };
    let mut order: Vec<usize> = (0..runs.len()).collect();
    order.sort_by_key(|&i| runs[i].controller == "pt2fasmc");
    for &i in &order {
        let r = &runs[i];
        if let Some(p) = xyz(r, ["x", "y", "z"]) {
            curves3.push(Curve3 {
                color: ctx.color(i),
                dash: Dash::Solid,
                points: p,
                diverged: run_diverged(r),
            });
        }
    }
    let refs = ["x_d", "y_d", "z_d"];
    if refs.iter().all(|c| same_in_all(&runs, c)) {
        if let Some(p) = longest(&runs, "x_d").and_then(|r| xyz(r, refs)) {
            curves3.push(Curve3 {
                color: REF_COLOR,
                dash: Dash::Dashed,
                points: p,
                diverged: false,
            });
        }
    } else {
        for &i in &order {
            let r = &runs[i];
            if let Some(p) = xyz(r, refs) {
                curves3.push(Curve3 {
                    color: ctx.color(i),
                    dash: Dash::Dashed,
                    points: p,
                    diverged: run_diverged(r),
                });
            }
        }
    }
    let has_ref = curves3.iter().any(|c| c.dash == Dash::Dashed);
    let mut header = ctx.header(
        &fig,
        "3D position tracking",
        if has_ref { reference() } else { Vec::new() },
    );
    header.footer = vec!["Dots mark the start of each path; z is vertical.".into()];
    if curves3.iter().any(|c| c.diverged) && curves3.iter().any(|c| !c.diverged) {
        header.footer.push(
            "The axes fit the runs that did not diverge; a diverged path is cut at them.".into(),
        );
    }
    written.extend(save(
        &PathFigure {
            header,
            curves: curves3,
        },
        &out_dir,
        &stem,
    )?);

    // Fig. 26: ISE / IAE / ITAE bars from summary.json.
    if let Some(s) = &summary {
        let mut series = Vec::new();
        let mut legend = Vec::new();
        let mut names: Vec<&String> = s.controllers.keys().collect();
        names.sort_by(|a, b| controller_rank(a).cmp(&controller_rank(b)).then(a.cmp(b)));
        for (i, name) in names.iter().enumerate() {
            let c = &s.controllers[*name];
            let mut values = [[None; 3]; 3];
            for (k, m) in [&c.ise, &c.iae, &c.itae].iter().enumerate() {
                for (a, axis) in ["x", "y", "z"].iter().enumerate() {
                    values[k][a] = m.get(*axis).copied().flatten();
                }
            }
            let color = runs
                .iter()
                .position(|r| &r.controller == *name)
                .map_or_else(|| controller_color(name, i), |j| ctx.color(j));
            legend.push(LegendItem {
                label: if c.diverged {
                    format!("{name} (diverged)")
                } else {
                    name.to_string()
                },
                color,
                dash: Dash::Solid,
                run: None,
            });
            series.push(BarSeries {
                color,
                diverged: c.diverged,
                values,
            });
        }
        let mut footer = Vec::new();
        if s.controllers.values().any(|c| c.diverged) {
            footer.push(
                "* diverged: the run was stopped, its integrals cover only the time until then."
                    .to_string(),
            );
        }
        if scenario == Some(2) {
            let mut values = [[None; 3]; 3];
            for (k, row) in PAPER_TABLE6.iter().enumerate() {
                for (a, v) in row.iter().enumerate() {
                    values[k][a] = Some(*v);
                }
            }
            series.push(BarSeries {
                color: PAPER_COLOR,
                diverged: false,
                values,
            });
            legend.push(LegendItem {
                label: "paper, Table 6 (proposed method)".into(),
                color: PAPER_COLOR,
                dash: Dash::Solid,
                run: None,
            });
            footer.push(
                "The paper's values depend on its initial state and sampling, which it does not \
                 state; ours are over the run of summary.json."
                    .into(),
            );
        }
        let title = format!(
            "Fig. 26. ISE, IAE and ITAE of the position errors ({})",
            ctx.scenario_label
        );
        let fig = BarFigure {
            header: Header {
                title,
                legend,
                footer,
            },
            series,
        };
        written.extend(save(&fig, &out_dir, "fig26_criteria")?);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fmt::Write as _;

    /// A fresh directory under the system temp dir.
    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("mmuav-plots-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// Writes a synthetic `timeseries.csv` with the contract's header: a sine tracking task with a
    /// first-order lag, chattering inputs for `csmc`, and observer estimates only when `observer`.
    fn write_timeseries(path: &Path, rows: usize, observer: bool, chatter: f64, skip: &[&str]) {
        let header: Vec<&str> = KNOWN_COLUMNS
            .iter()
            .copied()
            .chain(std::iter::once("status"))
            .filter(|c| !skip.contains(c))
            .collect();
        let mut s = header.join(",");
        s.push('\n');
        let dt = 45.0 / rows as f64;
        for k in 0..rows {
            let t = k as f64 * dt;
            let w = std::f64::consts::PI / 20.0;
            let lag = (-t).exp();
            let row: Vec<String> = header
                .iter()
                .map(|c| {
                    let v = match *c {
                        "t" => t,
                        "x_d" => 0.5 * (w * t).cos(),
                        "y_d" => 0.5 * (w * t).sin(),
                        "z_d" => 3.0 - 2.0 * (w * t).cos(),
                        "psi_d" => 0.5,
                        "x" => 0.5 * (w * t).cos() * (1.0 - lag),
                        "y" => 0.5 * (w * t).sin() + 0.02 * lag,
                        "z" => 3.0 - 2.0 * (w * t).cos() - lag,
                        "psi" => 0.5 * (1.0 - lag),
                        "q1_d" | "q1" => 0.2 * (t / 3.0).cos(),
                        "q2_d" | "q2" => 0.2 * (t / 3.0).sin(),
                        "u4" => 38.0 + chatter * (1000.0 * t).sin(),
                        c if c.starts_with('f') => 6.3 + chatter * (900.0 * t).sin(),
                        c if c.starts_with("s_") => lag * (3.0 * t).sin(),
                        c if c.starts_with("d_") => {
                            if t > 20.0 {
                                0.5 * (0.4 * t).cos() + 1.0
                            } else {
                                0.0
                            }
                        }
                        c if c.starts_with("dhat_") => {
                            if observer && t > 20.0 {
                                0.5 * (0.4 * t).cos() + 1.0 - (-(t - 20.0) * 5.0).exp()
                            } else {
                                0.0
                            }
                        }
                        "status" => 0.0,
                        _ => 0.01 * (t).sin(),
                    };
                    format!("{v}")
                })
                .collect();
            s.push_str(&row.join(","));
            s.push('\n');
        }
        std::fs::write(path, s).unwrap();
    }

    fn write_events(path: &Path) {
        let mut s = String::from("t,kind,target,magnitude,description\n");
        for (t, target) in [(5.0, "U1"), (10.0, "U2"), (15.0, "U3"), (20.0, "U4")] {
            writeln!(s, "{t},fault,{target},0.5,loss of effectiveness").unwrap();
        }
        s.push_str("5,mass_change,m,0.9,\n20,disturbance,all,,(103) on\n");
        std::fs::write(path, s).unwrap();
    }

    fn write_summary(dir: &Path, scenario: &str) {
        let c = |v: f64, diverged: bool| {
            serde_json::json!({
                "ise": {"x": v, "y": v * 0.9, "z": v * 0.1, "psi": v, "q1": v, "q2": v},
                "iae": {"x": 10.0 * v, "y": 9.0 * v, "z": v, "psi": v, "q1": v, "q2": v},
                "itae": {"x": 80.0 * v, "y": 70.0 * v, "z": null, "psi": v, "q1": v, "q2": v},
                "j1": 1e4, "j2": 2e4, "max_abs_error": {"x": v}, "diverged": diverged,
                "steps": 45000, "wall_s": 1.0
            })
        };
        let s = serde_json::json!({
            "scenario": scenario, "duration_s": 45.0,
            "controllers": {"csmc": c(1.2, false), "pt2fasmc": c(0.15, false)}
        });
        std::fs::write(dir.join("summary.json"), s.to_string()).unwrap();
    }

    /// A run dir with `csmc` (no observer, chattering) and `pt2fasmc`.
    fn synthetic_run(name: &str, rows: usize) -> PathBuf {
        let dir = temp_dir(name);
        for (c, obs, chat) in [("csmc", false, 3.0), ("pt2fasmc", true, 0.2)] {
            std::fs::create_dir_all(dir.join(c)).unwrap();
            write_timeseries(&dir.join(c).join("timeseries.csv"), rows, obs, chat, &[]);
            write_events(&dir.join(c).join("events.csv"));
        }
        write_summary(&dir, "scenarios/scenario2.toml");
        dir
    }

    fn assert_images(files: &[PathBuf]) {
        for f in files {
            let bytes = std::fs::read(f).unwrap();
            assert!(
                bytes.len() > 1000,
                "{} is {} bytes",
                f.display(),
                bytes.len()
            );
            match f.extension().and_then(|e| e.to_str()) {
                Some("png") => assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", f.display()),
                Some("svg") => {
                    let s = String::from_utf8_lossy(&bytes);
                    assert!(s.contains("<svg"), "{}", f.display());
                    assert!(s.contains("<polyline") || s.contains("<rect"));
                }
                _ => panic!("unexpected output {}", f.display()),
            }
        }
    }

    #[test]
    fn draws_every_figure_of_scenario_2_as_png_and_svg() {
        let dir = synthetic_run("all", 600);
        let files = draw_all(&dir).unwrap();
        let stems: Vec<String> = files
            .iter()
            .filter(|f| f.extension().is_some_and(|e| e == "png"))
            .map(|f| f.file_stem().unwrap().to_string_lossy().into_owned())
            .collect();
        let expected = [
            "fig16_position_yaw",
            "fig17_attitude_arm",
            "fig18_rotor_forces",
            "fig19_control_inputs",
            "fig20_arm_torques",
            "fig21_disturbances_1_4",
            "fig22_disturbances_5_7",
            "fig23_path_3d",
            "fig24_sliding_position_yaw",
            "fig25_sliding_attitude_arm",
            "fig26_criteria",
        ];
        for e in expected {
            assert!(stems.iter().any(|s| s == e), "{e} missing from {stems:?}");
        }
        assert_eq!(files.len(), 2 * expected.len());
        assert!(files.iter().all(|f| f.starts_with(dir.join(PLOT_DIR))));
        assert_images(&files);
        // The SVG carries the figure number and the legend names.
        let svg = std::fs::read_to_string(dir.join("plots/fig16_position_yaw.svg")).unwrap();
        assert!(svg.contains("Fig. 16."));
        assert!(svg.contains("pt2fasmc") && svg.contains("csmc") && svg.contains("reference"));
        assert!(svg.contains("t=20 s"), "event footer missing");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn scenario_1_numbers_and_missing_summary() {
        let dir = synthetic_run("s1", 200);
        write_summary(&dir, "Scenario 1");
        let files = draw_all(&dir).unwrap();
        assert!(files
            .iter()
            .any(|f| f.ends_with("plots/fig06_position_yaw.png")));
        assert!(files
            .iter()
            .any(|f| f.ends_with("plots/fig15_sliding_attitude_arm.svg")));
        std::fs::remove_file(dir.join("summary.json")).unwrap();
        std::fs::remove_dir_all(dir.join(PLOT_DIR)).unwrap();
        let files = draw_all(&dir).unwrap();
        // Without a summary: no figure numbers, no bar chart, everything else.
        assert!(files.iter().any(|f| f.ends_with("plots/position_yaw.png")));
        assert!(!files
            .iter()
            .any(|f| f.to_string_lossy().contains("criteria")));
        assert_eq!(files.len(), 20);
        assert_images(&files);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn malformed_value_names_file_line_and_column() {
        let dir = synthetic_run("bad", 50);
        let path = dir.join("pt2fasmc/timeseries.csv");
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let zi = KNOWN_COLUMNS.iter().position(|c| *c == "z").unwrap();
        let mut fields: Vec<String> = lines[4].split(',').map(String::from).collect();
        fields[zi] = "1.2.3".into();
        lines[4] = fields.join(",");
        std::fs::write(&path, lines.join("\n")).unwrap();
        let err = draw_all(&dir).unwrap_err();
        let msg = err.to_string();
        assert!(
            matches!(&err, PlotError::Field { line: 5, column, .. } if column == "z"),
            "{msg}"
        );
        assert!(
            msg.contains("pt2fasmc/timeseries.csv") && msg.contains("`z`"),
            "{msg}"
        );
        assert!(msg.contains("1.2.3"), "{msg}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn structural_errors_are_reported_not_panics() {
        let dir = synthetic_run("struct", 30);
        let ts = dir.join("csmc/timeseries.csv");
        // A short record.
        let mut text = std::fs::read_to_string(&ts).unwrap();
        text.push_str("1,2,3\n");
        std::fs::write(&ts, &text).unwrap();
        let msg = draw_all(&dir).unwrap_err().to_string();
        assert!(
            msg.contains("csmc/timeseries.csv") && msg.contains("line 32"),
            "{msg}"
        );
        // A missing required column.
        write_timeseries(&ts, 30, false, 1.0, &["theta"]);
        let err = draw_all(&dir).unwrap_err();
        assert!(
            matches!(&err, PlotError::MissingColumn { column, .. } if column == "theta"),
            "{err}"
        );
        // Header only.
        std::fs::write(&ts, "t,x,y,z,phi,theta,psi\n").unwrap();
        let msg = draw_all(&dir).unwrap_err().to_string();
        assert!(msg.contains("no data rows"), "{msg}");
        write_timeseries(&ts, 30, false, 1.0, &[]);
        // A broken events.csv.
        std::fs::write(dir.join("csmc/events.csv"), "t,kind\nsoon,fault\n").unwrap();
        let err = draw_all(&dir).unwrap_err();
        assert!(
            matches!(&err, PlotError::Field { column, line: 2, .. } if column == "t"),
            "{err}"
        );
        write_events(&dir.join("csmc/events.csv"));
        // A summary.json of another schema.
        std::fs::write(
            dir.join("summary.json"),
            r#"{"scenario": "s", "controllers": 3}"#,
        )
        .unwrap();
        let msg = draw_all(&dir).unwrap_err().to_string();
        assert!(
            msg.contains("summary.json") && msg.contains("schema"),
            "{msg}"
        );
        // No run at all.
        let empty = temp_dir("empty");
        assert!(matches!(draw_all(&empty), Err(PlotError::NoRuns { .. })));
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_dir_all(&empty);
    }

    #[test]
    fn missing_optional_columns_skip_curves_and_figures() {
        let dir = temp_dir("optional");
        std::fs::create_dir_all(dir.join("csmc")).unwrap();
        let skip: Vec<&str> = KNOWN_COLUMNS
            .iter()
            .copied()
            .filter(|c| c.starts_with("dhat_") || c.starts_with("d_") || c.starts_with('f'))
            .collect();
        write_timeseries(&dir.join("csmc/timeseries.csv"), 100, false, 1.0, &skip);
        let files = draw_all(&dir).unwrap();
        let names: Vec<String> = files
            .iter()
            .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert!(
            !names.iter().any(|n| n.contains("disturbances")),
            "{names:?}"
        );
        assert!(
            !names.iter().any(|n| n.contains("rotor_forces")),
            "{names:?}"
        );
        assert!(names.iter().any(|n| n == "attitude_arm.png"), "{names:?}");
        assert!(names.iter().any(|n| n == "path_3d.svg"), "{names:?}");
        assert_images(&files);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn non_finite_samples_do_not_break_drawing() {
        let dir = synthetic_run("nan", 100);
        let path = dir.join("csmc/timeseries.csv");
        let text = std::fs::read_to_string(&path).unwrap();
        let xi = KNOWN_COLUMNS.iter().position(|c| *c == "x").unwrap();
        let lines: Vec<String> = text
            .lines()
            .enumerate()
            .map(|(i, l)| {
                if i > 90 {
                    let mut f: Vec<&str> = l.split(',').collect();
                    f[xi] = "NaN";
                    f.join(",")
                } else {
                    l.to_string()
                }
            })
            .collect();
        std::fs::write(&path, lines.join("\n")).unwrap();
        let files = draw_all(&dir).unwrap();
        assert_images(&files);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn huge_values_of_a_diverging_run_are_drawn_at_the_edge() {
        let dir = synthetic_run("huge", 100);
        let path = dir.join("csmc/timeseries.csv");
        let text = std::fs::read_to_string(&path).unwrap();
        let cols = ["x", "u4", "s_x"].map(|c| KNOWN_COLUMNS.iter().position(|k| *k == c).unwrap());
        let lines: Vec<String> = text
            .lines()
            .enumerate()
            .map(|(i, l)| {
                let mut f: Vec<String> = l.split(',').map(String::from).collect();
                if i > 80 {
                    for c in cols {
                        f[c] = if i % 2 == 0 { "1e308" } else { "-inf" }.into();
                    }
                }
                f.join(",")
            })
            .collect();
        std::fs::write(&path, lines.join("\n")).unwrap();
        let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
        let summary = summary.replacen("\"x\":1.2", "\"x\":1e308", 1);
        assert!(summary.contains("1e308"));
        std::fs::write(dir.join("summary.json"), summary).unwrap();
        let files = draw_all(&dir).unwrap();
        assert_images(&files);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn decimation_bounds_points_and_keeps_extremes() {
        let n = 450_000;
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 1e-4).collect();
        let mut y: Vec<f64> = t.iter().map(|t| (1000.0 * t).sin()).collect();
        y[123_457] = 7.5;
        y[300_001] = -9.0;
        let d = decimate(&t, &y, MAX_DRAWN_POINTS);
        assert!(d.len() <= MAX_DRAWN_POINTS + 2, "{}", d.len());
        let max = d.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        let min = d.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        assert_eq!(max, 7.5);
        assert_eq!(min, -9.0);
        assert!(d.windows(2).all(|w| w[0].0 <= w[1].0), "time order lost");
        // The chattering envelope survives: most buckets reach close to +-1.
        assert!(d.iter().filter(|p| p.1 > 0.99).count() > 1000);
        // Short series are passed through; a NaN becomes a gap.
        let d = decimate(&[0.0, 1.0, 2.0], &[1.0, f64::NAN, 3.0], 10);
        assert_eq!(d.len(), 3);
        assert_eq!(segments(&d, |p| p.1.is_finite()).len(), 2);
    }

    #[test]
    fn known_columns_are_the_writers_header() {
        let written = crate::output::TIMESERIES_HEADER;
        assert_eq!(written.last(), Some(&"status"));
        assert_eq!(KNOWN_COLUMNS, &written[..written.len() - 1]);
        assert_eq!(
            crate::output::EVENTS_HEADER,
            ["t", "kind", "target", "magnitude", "description"]
        );
    }

    #[test]
    fn draws_a_real_short_compare_run() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/scenario2.toml");
        let mut sc = crate::scenario::Scenario::load(&path).unwrap();
        sc.duration_s = 1.5;
        let dir = temp_dir("real");
        let variants = [
            mmuav_core::controller::Variant::Csmc,
            mmuav_core::controller::Variant::Pt2fasmc,
        ];
        crate::runner::compare(
            &sc,
            &variants,
            Some(&dir),
            crate::runner::RunOptions { progress: false },
        )
        .unwrap();
        let files = draw_all(&dir).unwrap();
        assert_eq!(files.len(), 22, "{files:?}");
        assert!(files
            .iter()
            .any(|f| f.ends_with("plots/fig16_position_yaw.png")));
        assert_images(&files);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn scenario_names_map_to_paper_figures() {
        assert_eq!(scenario_number("scenarios/scenario2.toml"), Some(2));
        assert_eq!(scenario_number("Scenario 1"), Some(1));
        assert_eq!(scenario_number("scenario_2"), Some(2));
        assert_eq!(scenario_number("hover"), None);
    }
}
