//! Reading the files of a run: `timeseries.csv`, `events.csv`, `summary.json`.

use super::*;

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
    /// Columns computed from the others ([`ESTIMATION_COLUMNS`], when the run had the
    /// estimator in the loop).
    derived: Vec<(&'static str, Vec<f64>)>,
}

/// The columns derived from a run with the estimator in the loop (its `est_*` finite): the tilt
/// of the true and the estimated attitude (`acos(cos phi cos theta)`), and the errors as
/// `summary.json`'s "estimation" block scores them (`sensors::estimate_errors`): tilt = the
/// angle between the estimated and the true body z axes, |yaw| wrapped, position and velocity
/// distances.
pub const ESTIMATION_COLUMNS: [&str; 6] = [
    "true_tilt",
    "est_tilt",
    "err_tilt",
    "err_yaw",
    "err_position",
    "err_velocity",
];

impl Run {
    /// The column `name`, if the file had it.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        match KNOWN_COLUMNS.iter().position(|c| *c == name) {
            Some(i) => self.columns.get(i)?.as_deref(),
            None => self
                .derived
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, v)| v.as_slice()),
        }
    }

    /// Whether the run had the estimator in the loop (the [`ESTIMATION_COLUMNS`] exist).
    pub fn has_estimate(&self) -> bool {
        !self.derived.is_empty()
    }

    #[allow(clippy::needless_range_loop)] // k indexes 18 columns at once
    fn derive_estimation(&mut self) {
        let get = |n: &str| self.column(n).map(<[f64]>::to_vec);
        let names = [
            "x",
            "y",
            "z",
            "phi",
            "theta",
            "psi",
            "vx",
            "vy",
            "vz",
            "est_x",
            "est_y",
            "est_z",
            "est_phi",
            "est_theta",
            "est_psi",
            "est_vx",
            "est_vy",
            "est_vz",
        ];
        let cols: Option<Vec<Vec<f64>>> = names.iter().map(|n| get(n)).collect();
        let Some(c) = cols else { return };
        let n = c[0].len();
        if !c[9].iter().any(|v| v.is_finite()) {
            return;
        }
        let mut out: [Vec<f64>; 6] = Default::default();
        for k in 0..n {
            let at = |i: usize| c[i][k];
            let truth = [at(3), at(4), at(5)];
            let est = [at(12), at(13), at(14)];
            let rt = crate::sensors::rotation(&truth);
            let re = crate::sensors::rotation(&est);
            let d: f64 = (0..3).map(|i| re[i][2] * rt[i][2]).sum();
            let dy = est[2] - truth[2];
            let dist = |a: usize, b: usize| {
                (0..3)
                    .map(|i| (at(a + i) - at(b + i)).powi(2))
                    .sum::<f64>()
                    .sqrt()
            };
            out[0].push((truth[0].cos() * truth[1].cos()).clamp(-1.0, 1.0).acos());
            out[1].push((est[0].cos() * est[1].cos()).clamp(-1.0, 1.0).acos());
            out[2].push(d.clamp(-1.0, 1.0).acos());
            out[3].push(
                ((dy + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI)
                    .abs(),
            );
            out[4].push(dist(9, 0));
            out[5].push(dist(15, 6));
        }
        self.derived = ESTIMATION_COLUMNS.into_iter().zip(out).collect();
    }

    /// The time column, s.
    pub fn t(&self) -> &[f64] {
        self.column("t").unwrap_or(&[])
    }
}

pub(super) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> PlotError + '_ {
    move |source| PlotError::Io {
        path: path.to_path_buf(),
        source,
    }
}

pub(super) fn csv_err(path: &Path, e: csv::Error) -> PlotError {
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
    let mut run = Run {
        controller: controller.to_string(),
        path: path.to_path_buf(),
        columns,
        events,
        derived: Vec::new(),
    };
    run.derive_estimation();
    Ok(run)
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
    /// Increment energy and total variation (absent in older summaries).
    #[serde(default)]
    pub chattering: Option<ChatteringSummary>,
}

/// The `chattering` entry of a controller: per figure, `u1_u3`, `tau`, `rotors`.
#[derive(Debug, Clone, Deserialize)]
pub struct ChatteringSummary {
    /// `1/2 sum ||dv||^2`.
    pub increment_energy: BTreeMap<String, f64>,
    /// `sum ||dv||_1`.
    pub total_variation: BTreeMap<String, f64>,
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
pub(super) const CONTROLLER_ORDER: [&str; 7] = [
    "csmc-paper",
    "csmc",
    "csmc-dob",
    "adaptive-t2",
    "pt2fasmc",
    "pt2fasmc-type1",
    "pt2fasmc-usd",
];

pub(super) fn controller_rank(name: &str) -> usize {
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
pub(super) fn segments<P: Copy>(points: &[P], finite: impl Fn(&P) -> bool) -> Vec<Vec<P>> {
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
pub(super) fn same_in_all(runs: &[Run], col: &str) -> bool {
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
pub(super) fn longest<'a>(runs: &'a [Run], col: &str) -> Option<&'a Run> {
    runs.iter()
        .filter(|r| r.column(col).is_some())
        .max_by_key(|r| r.t().len())
}
