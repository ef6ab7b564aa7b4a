//! `type-reduce` and `fis eval` subcommands: the fuzzy engine of `mmuav-core` on JSON lines, so
//! other toolboxes (PyIT2FLS, MATLAB, ...) can cross-check it.
//!
//! Both read stdin one JSON value per line and write stdout one JSON object per non-blank input
//! line, in order. A line that cannot be used gets `{"line": n, "error": "line n: problem"}`
//! (1-based line number) and the stream goes on; the exit status is then 1 (after the whole
//! stream), with a count on stderr. Numbers are read as f64 and rounded to f32 (the core's
//! precision); outputs are f32 values printed in their shortest round-trip form.

use mmuav_core::fuzzy::{
    grid_firing, uniform_partition, DynSortOrder, FuzzyError, It2Gaussian, TypeReducer,
    MAX_DYN_RULES,
};
use serde::{Deserialize, Serialize};
use std::io::{self, BufRead, BufWriter, Write};
use std::path::PathBuf;

/// Type-reduction method on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Karnik–Mendel, the paper's listing.
    Km,
    /// Enhanced Karnik–Mendel (Wu & Mendel 2009).
    Ekm,
    /// Every switch point by prefix sums (fixed operation count).
    Exact,
}

impl From<Method> for TypeReducer {
    fn from(m: Method) -> Self {
        match m {
            Method::Km => TypeReducer::KarnikMendel,
            Method::Ekm => TypeReducer::EnhancedKarnikMendel,
            Method::Exact => TypeReducer::Exact,
        }
    }
}

/// Arguments of `mmuav-sim type-reduce`.
///
/// Input, one system per line: `{"theta":[...], "f_lower":[...], "f_upper":[...]}` (1 to 256
/// rules, any order). Output, one line each:
/// `{"y_l":..,"y_r":..,"y":..,"k_l":..,"k_r":..,"iterations":..}`, `k_*` being switch indices
/// into the ascending order of `theta` (the first `k_l` rules take their upper firing for
/// `y_l`, the first `k_r` their lower firing for `y_r`), `iterations` 0 for `exact`.
#[derive(Debug, clap::Args)]
pub struct TypeReduceArgs {
    /// Type-reduction method.
    #[arg(long, value_enum, default_value = "exact")]
    pub method: Method,
    /// Also print the basis vectors `w_l`, `w_r` (rule order).
    #[arg(long)]
    pub basis: bool,
}

/// `mmuav-sim fis ...` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum FisCommand {
    /// Evaluate an IT2 grid rule base (JSON file) at input points read from stdin.
    ///
    /// System file: `{"inputs":[{"means":[..],"stds":[..]}, ..], "lower_scale":0.8,
    /// "theta":[..]}` (every input with the same number of sets), or with
    /// `"inputs":[{"range":[lo,hi]}, ..]` and `"mfs":3` for evenly spaced sets. Optional
    /// `"method"` (`km|ekm|exact`). Rules are in row-major order: the last input varies
    /// fastest. Points, one per line: `{"x":[..]}` or `[..]`. Output per point:
    /// `{"y","y_l","y_r","k_l","k_r","iterations","w"}` (`w` = mean basis (57), rule order).
    Eval(FisEvalArgs),
}

/// Arguments of `mmuav-sim fis eval`.
#[derive(Debug, clap::Args)]
pub struct FisEvalArgs {
    /// The rule base description (JSON).
    pub system: PathBuf,
    /// Type-reduction method (overrides the file's `"method"`; default exact).
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// Use the literal firing (47)-(48), which underflows far from every centre, instead of
    /// the scaled one the controller uses.
    #[arg(long)]
    pub literal: bool,
    /// Also print the basis vectors `w_l`, `w_r`.
    #[arg(long)]
    pub basis: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SystemLine {
    theta: Vec<f64>,
    f_lower: Vec<f64>,
    f_upper: Vec<f64>,
}

#[derive(Debug, Serialize)]
struct ReductionLine {
    y_l: f32,
    y_r: f32,
    y: f32,
    k_l: usize,
    k_r: usize,
    iterations: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    w: Option<Vec<f32>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    w_l: Option<Vec<f32>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    w_r: Option<Vec<f32>>,
}

#[derive(Debug, Serialize)]
struct ErrorLine {
    line: usize,
    error: String,
}

/// f64 -> f32, naming the field when the value does not fit.
fn to_f32(v: &[f64], what: &str) -> Result<Vec<f32>, String> {
    v.iter()
        .enumerate()
        .map(|(i, &x)| {
            let y = x as f32;
            if y.is_finite() {
                Ok(y)
            } else {
                Err(format!("{what}[{i}] = {x} is outside the f32 range"))
            }
        })
        .collect()
}

fn describe(e: FuzzyError) -> String {
    e.to_string()
}

/// Runs `handle` on every non-blank stdin line; writes its output or an error line.
fn stream<F>(mut handle: F) -> Result<(), String>
where
    F: FnMut(&[u8]) -> Result<String, String>,
{
    let stdin = io::stdin();
    let stdout = io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    let mut errors = 0usize;
    let mut total = 0usize;
    for (i, line) in stdin.lock().split(b'\n').enumerate() {
        let n = i + 1;
        let line = line.map_err(|e| format!("reading stdin at line {n}: {e}"))?;
        if line.iter().all(|b| b.is_ascii_whitespace()) {
            continue;
        }
        total += 1;
        let text = match handle(&line) {
            Ok(t) => t,
            Err(problem) => {
                errors += 1;
                let e = ErrorLine {
                    line: n,
                    error: format!("line {n}: {problem}"),
                };
                serde_json::to_string(&e).map_err(|e| e.to_string())?
            }
        };
        writeln!(out, "{text}").map_err(|e| format!("writing stdout: {e}"))?;
    }
    out.flush().map_err(|e| format!("writing stdout: {e}"))?;
    if errors > 0 {
        Err(format!(
            "{errors} of {total} lines had errors (see the error lines on stdout)"
        ))
    } else {
        Ok(())
    }
}

/// `mmuav-sim type-reduce`.
pub fn type_reduce(a: TypeReduceArgs) -> Result<(), String> {
    let method = TypeReducer::from(a.method);
    let mut order = DynSortOrder::new();
    stream(|line| reduce_line(method, a.basis, &mut order, line))
}

/// One line of `type-reduce`: a JSON system in, the JSON reduction (or the problem) out. Also
/// the entry point of the `json_lines` fuzz target.
pub(crate) fn reduce_line(
    method: TypeReducer,
    basis: bool,
    order: &mut DynSortOrder,
    line: &[u8],
) -> Result<String, String> {
    let sys: SystemLine =
        serde_json::from_slice(line).map_err(|e| format!("invalid JSON system: {e}"))?;
    let n = sys.theta.len();
    if n == 0 || n > MAX_DYN_RULES {
        return Err(format!(
            "theta has {n} entries; 1 to {MAX_DYN_RULES} are supported"
        ));
    }
    if sys.f_lower.len() != n || sys.f_upper.len() != n {
        return Err(format!(
            "lengths differ: theta {n}, f_lower {}, f_upper {}",
            sys.f_lower.len(),
            sys.f_upper.len()
        ));
    }
    let theta = to_f32(&sys.theta, "theta")?;
    let lo = to_f32(&sys.f_lower, "f_lower")?;
    let up = to_f32(&sys.f_upper, "f_upper")?;
    let mut w_l = vec![0.0f32; n];
    let mut w_r = vec![0.0f32; n];
    let r = method
        .reduce_slice(&theta, &lo, &up, order, &mut w_l, &mut w_r)
        .map_err(describe)?;
    let out = ReductionLine {
        y_l: r.y_l,
        y_r: r.y_r,
        y: r.y,
        k_l: r.k_l,
        k_r: r.k_r,
        iterations: r.iterations,
        w: None,
        w_l: basis.then_some(w_l),
        w_r: basis.then_some(w_r),
    };
    serde_json::to_string(&out).map_err(|e| e.to_string())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct InputDesc {
    #[serde(default)]
    means: Option<Vec<f64>>,
    #[serde(default)]
    stds: Option<Vec<f64>>,
    #[serde(default)]
    range: Option<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FisDesc {
    inputs: Vec<InputDesc>,
    #[serde(default)]
    mfs: Option<usize>,
    #[serde(default = "default_lower_scale")]
    lower_scale: f64,
    theta: Vec<f64>,
    #[serde(default)]
    method: Option<String>,
}

fn default_lower_scale() -> f64 {
    0.8
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum Point {
    Object { x: Vec<f64> },
    Array(Vec<f64>),
}

/// A checked dynamic rule base.
pub(crate) struct DynFis {
    sets: Vec<It2Gaussian>,
    mfs: usize,
    inputs: usize,
    lower_scale: f32,
    theta: Vec<f32>,
    method: TypeReducer,
}

pub(crate) fn parse_fis(text: &str, method: Option<Method>) -> Result<DynFis, String> {
    let d: FisDesc =
        serde_json::from_str(text).map_err(|e| format!("invalid system description: {e}"))?;
    let inputs = d.inputs.len();
    if inputs == 0 {
        return Err("the system has no inputs".into());
    }
    let mut sets = Vec::new();
    let mut mfs: Option<usize> = None;
    for (p, inp) in d.inputs.iter().enumerate() {
        let row: Vec<It2Gaussian> = match (&inp.means, &inp.stds, &inp.range) {
            (Some(m), Some(s), None) => {
                if m.len() != s.len() {
                    return Err(format!("input {p}: {} means but {} stds", m.len(), s.len()));
                }
                let m = to_f32(m, &format!("inputs[{p}].means"))?;
                let s = to_f32(s, &format!("inputs[{p}].stds"))?;
                m.into_iter()
                    .zip(s)
                    .map(|(m, s)| It2Gaussian::new(m, s))
                    .collect()
            }
            (None, None, Some([lo, hi])) => {
                let k = d.mfs.ok_or_else(|| {
                    format!("input {p} gives a range but the system has no \"mfs\"")
                })?;
                if k == 0 || k > MAX_DYN_RULES {
                    return Err(format!("mfs = {k} is out of range"));
                }
                let mut row = vec![It2Gaussian::new(0.0, 1.0); k];
                uniform_partition(*lo as f32, *hi as f32, &mut row)
                    .map_err(|e| format!("input {p}: range [{lo}, {hi}]: {e}"))?;
                row
            }
            _ => {
                return Err(format!(
                    "input {p}: give either \"means\" and \"stds\", or \"range\""
                ))
            }
        };
        for (j, s) in row.iter().enumerate() {
            s.validate()
                .map_err(|e| format!("input {p} set {j}: {e}"))?;
        }
        match mfs {
            None => mfs = Some(row.len()),
            Some(k) if k != row.len() => {
                return Err(format!(
                    "input {p} has {} sets, input 0 has {k}; a grid needs the same count",
                    row.len()
                ))
            }
            _ => {}
        }
        sets.extend(row);
    }
    let mfs = mfs.unwrap_or(0);
    if mfs == 0 {
        return Err("an input has no sets".into());
    }
    let n = (0..inputs)
        .try_fold(1usize, |n, _| n.checked_mul(mfs))
        .filter(|&n| n <= MAX_DYN_RULES);
    let n = n.ok_or_else(|| format!("{mfs}^{inputs} rules exceed {MAX_DYN_RULES}"))?;
    if d.theta.len() != n {
        return Err(format!(
            "theta has {} entries, the grid has {mfs}^{inputs} = {n} rules",
            d.theta.len()
        ));
    }
    let theta = to_f32(&d.theta, "theta")?;
    let lower_scale = d.lower_scale as f32;
    if !(0.0..=1.0).contains(&lower_scale) {
        return Err(format!("lower_scale = {} is outside [0, 1]", d.lower_scale));
    }
    let method = match (method, d.method.as_deref()) {
        (Some(m), _) => m.into(),
        (None, Some(name)) => TypeReducer::from_name(name)
            .ok_or_else(|| format!("unknown method {name:?} (km, ekm, exact)"))?,
        (None, None) => TypeReducer::Exact,
    };
    Ok(DynFis {
        sets,
        mfs,
        inputs,
        lower_scale,
        theta,
        method,
    })
}

/// `mmuav-sim fis ...`.
pub fn fis(c: FisCommand) -> Result<(), String> {
    match c {
        FisCommand::Eval(a) => fis_eval(a),
    }
}

fn fis_eval(a: FisEvalArgs) -> Result<(), String> {
    let text = std::fs::read_to_string(&a.system)
        .map_err(|e| format!("reading {}: {e}", a.system.display()))?;
    let fis = parse_fis(&text, a.method).map_err(|e| format!("{}: {e}", a.system.display()))?;
    let mut order = DynSortOrder::new();
    stream(|line| eval_line(&fis, a.literal, a.basis, &mut order, line))
}

/// One line of `fis eval`: a JSON point in, the JSON output (or the problem) out. Also the
/// entry point of the `json_lines` fuzz target.
pub(crate) fn eval_line(
    fis: &DynFis,
    literal: bool,
    basis: bool,
    order: &mut DynSortOrder,
    line: &[u8],
) -> Result<String, String> {
    let n = fis.theta.len();
    let p: Point = serde_json::from_slice(line)
        .map_err(|e| format!("invalid point (want {{\"x\":[..]}} or [..]): {e}"))?;
    let x = match p {
        Point::Object { x } | Point::Array(x) => x,
    };
    if x.len() != fis.inputs {
        return Err(format!(
            "point has {} coordinates, the system has {} inputs",
            x.len(),
            fis.inputs
        ));
    }
    let x = to_f32(&x, "x")?;
    let mut lo = vec![0.0f32; n];
    let mut up = vec![0.0f32; n];
    grid_firing(
        &fis.sets,
        fis.mfs,
        fis.lower_scale,
        &x,
        !literal,
        &mut lo,
        &mut up,
    )
    .map_err(describe)?;
    let mut w_l = vec![0.0f32; n];
    let mut w_r = vec![0.0f32; n];
    let r = fis
        .method
        .reduce_slice(&fis.theta, &lo, &up, order, &mut w_l, &mut w_r)
        .map_err(describe)?;
    let w = w_l
        .iter()
        .zip(&w_r)
        .map(|(l, r)| 0.5 * l + 0.5 * r)
        .collect();
    let out = ReductionLine {
        y_l: r.y_l,
        y_r: r.y_r,
        y: r.y,
        k_l: r.k_l,
        k_r: r.k_r,
        iterations: r.iterations,
        w: Some(w),
        w_l: basis.then_some(w_l),
        w_r: basis.then_some(w_r),
    };
    serde_json::to_string(&out).map_err(|e| e.to_string())
}
