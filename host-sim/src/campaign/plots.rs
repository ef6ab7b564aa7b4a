//! Campaign plots (PNG), drawn from `runs.csv`:
//! - `failure-loe.png`: per controller, the harshest loss of effectiveness of each run (the
//!   smallest `k` over the six channels) against its onset, green kept / red diverged;
//! - `failure-rotor.png`: per controller, the rotor fault's factor (off = 0) against its onset;
//! - `failure-mass-disturbance.png`: per controller, the `m` factor against the (103) scale;
//! - `distributions.png`: the empirical distribution (CDF, log axis) of nine figures, one line
//!   per controller, over the runs that did not diverge.
//!
//! Text uses the embedded Ubuntu Light of `epaint_default_fonts`, as the scenario plots do.

use super::table::{Meta, Table};
use crate::plot_style::font;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

const KEPT: RGBColor = RGBColor(44, 160, 44);
const LOST: RGBColor = RGBColor(214, 39, 40);
const LINES: [RGBColor; 8] = [
    RGBColor(214, 39, 40),
    RGBColor(255, 127, 14),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

struct Cols<'a> {
    t: &'a Table,
}

impl Cols<'_> {
    fn idx(&self, name: &str) -> Option<usize> {
        self.t.header.iter().position(|h| h == name)
    }
    fn num(&self, row: &[String], name: &str) -> Option<f64> {
        self.idx(name)
            .and_then(|i| row.get(i))
            .and_then(|s| s.parse().ok())
    }
    fn text<'r>(&self, row: &'r [String], name: &str) -> &'r str {
        self.idx(name)
            .and_then(|i| row.get(i))
            .map_or("", String::as_str)
    }
}

type Points = Vec<(f64, f64, bool)>;

fn per_controller(
    meta: &Meta,
    t: &Table,
    f: impl Fn(&Cols, &[String]) -> Option<(f64, f64)>,
) -> Vec<Points> {
    let c = Cols { t };
    meta.controllers
        .iter()
        .map(|name| {
            t.rows
                .iter()
                .filter(|r| c.text(r, "controller") == name)
                .filter_map(|r| f(&c, r).map(|(x, y)| (x, y, c.text(r, "diverged") == "true")))
                .collect()
        })
        .collect()
}

fn bounds(pts: &[Points]) -> Option<((f64, f64), (f64, f64))> {
    let all: Vec<&(f64, f64, bool)> = pts.iter().flatten().collect();
    if all.is_empty() {
        return None;
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in all {
        x0 = x0.min(p.0);
        x1 = x1.max(p.0);
        y0 = y0.min(p.1);
        y1 = y1.max(p.1);
    }
    let pad = |a: f64, b: f64| {
        let d = if b > a { 0.05 * (b - a) } else { 0.5 };
        (a - d, b + d)
    };
    Some((pad(x0, x1), pad(y0, y1)))
}

fn scatter(
    path: &Path,
    title: &str,
    labels: (&str, &str),
    meta: &Meta,
    pts: &[Points],
) -> Result<bool, String> {
    let Some(((x0, x1), (y0, y1))) = bounds(pts) else {
        return Ok(false);
    };
    let n = pts.len().max(1);
    let cols = n.min(2);
    let rows = n.div_ceil(cols);
    let root =
        BitMapBackend::new(path, (560 * cols as u32, 420 * rows as u32 + 50)).into_drawing_area();
    let e = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (top, body) = root.split_vertically(50);
    top.titled(title, font(22)).map_err(|x| e(&x))?;
    let panels = body.split_evenly((rows, cols));
    for (k, p) in pts.iter().enumerate() {
        let lost = p.iter().filter(|q| q.2).count();
        let mut ch = ChartBuilder::on(&panels[k])
            .caption(
                format!(
                    "{}: {} of the {} runs shown diverged",
                    meta.controllers[k],
                    lost,
                    p.len()
                ),
                font(17),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|x| e(&x))?;
        ch.configure_mesh()
            .x_desc(labels.0)
            .y_desc(labels.1)
            .label_style(font(13))
            .axis_desc_style(font(15))
            .draw()
            .map_err(|x| e(&x))?;
        ch.draw_series(
            p.iter()
                .filter(|q| !q.2)
                .map(|q| Circle::new((q.0, q.1), 3, KEPT.stroke_width(1))),
        )
        .map_err(|x| e(&x))?;
        ch.draw_series(
            p.iter()
                .filter(|q| q.2)
                .map(|q| Cross::new((q.0, q.1), 4, LOST.stroke_width(2))),
        )
        .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(true)
}

/// The nine figures whose distributions are drawn.
const DIST_FIGURES: [&str; 9] = [
    "ise_x",
    "ise_y",
    "ise_z",
    "ise_psi",
    "ise_q1",
    "ise_q2",
    "j1",
    "j2",
    "max_err_z",
];

fn distributions(path: &Path, meta: &Meta, t: &Table) -> Result<bool, String> {
    let c = Cols { t };
    let root = BitMapBackend::new(path, (1500, 1150)).into_drawing_area();
    let e = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (top, body) = root.split_vertically(50);
    top.titled(
        &format!(
            "{}: distribution of each figure over the runs that did not diverge (CDF)",
            meta.campaign
        ),
        font(22),
    )
    .map_err(|x| e(&x))?;
    let panels = body.split_evenly((3, 3));
    let mut any = false;
    for (k, fig) in DIST_FIGURES.iter().enumerate() {
        let series: Vec<Vec<f64>> = meta
            .controllers
            .iter()
            .map(|name| {
                let mut v: Vec<f64> = t
                    .rows
                    .iter()
                    .filter(|r| c.text(r, "controller") == name && c.text(r, "diverged") != "true")
                    .filter_map(|r| c.num(r, fig))
                    .map(|v| v.max(1e-12))
                    .collect();
                v.sort_by(f64::total_cmp);
                v
            })
            .collect();
        let all: Vec<f64> = series.iter().flatten().copied().collect();
        if all.is_empty() {
            continue;
        }
        any = true;
        let lo = all.iter().copied().fold(f64::MAX, f64::min);
        let hi = all.iter().copied().fold(f64::MIN, f64::max);
        let (lo, hi) = if hi > lo * 1.0001 {
            (lo / 1.2, hi * 1.2)
        } else {
            (lo / 2.0, hi * 2.0)
        };
        let mut ch = ChartBuilder::on(&panels[k])
            .caption(*fig, font(17))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d((lo..hi).log_scale(), 0.0..1.0)
            .map_err(|x| e(&x))?;
        ch.configure_mesh()
            .y_desc("fraction of runs <=")
            .label_style(font(12))
            .axis_desc_style(font(13))
            .x_labels(5)
            .draw()
            .map_err(|x| e(&x))?;
        for (j, v) in series.iter().enumerate() {
            if v.is_empty() {
                continue;
            }
            let n = v.len() as f64;
            let col = LINES[j % LINES.len()];
            ch.draw_series(LineSeries::new(
                v.iter().enumerate().map(|(i, &x)| (x, (i + 1) as f64 / n)),
                col.stroke_width(2),
            ))
            .map_err(|x| e(&x))?
            .label(meta.controllers[j].clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(2)));
        }
        if k == 0 {
            ch.configure_series_labels()
                .label_font(font(12))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::LowerRight)
                .draw()
                .map_err(|x| e(&x))?;
        }
    }
    root.present().map_err(|x| e(&x))?;
    Ok(any)
}

/// Draw every campaign plot into `dir`; returns the files written (a plot with no data, e.g.
/// rotor faults in a campaign without them, is left out).
pub fn draw(dir: &Path, meta: &Meta, t: &Table) -> Result<Vec<PathBuf>, String> {
    crate::plot_style::register_fonts()?;
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut out = Vec::new();
    let loe = per_controller(meta, t, |c, r| {
        ["U1", "U2", "U3", "U4", "tau1", "tau2"]
            .iter()
            .filter(|ch| c.text(r, &format!("{ch}_kind")) == "loss_of_effectiveness")
            .filter_map(|ch| {
                Some((
                    c.num(r, &format!("{ch}_onset_s"))?,
                    c.num(r, &format!("{ch}_size"))?,
                ))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
    });
    let p = dir.join("failure-loe.png");
    if scatter(
        &p,
        &format!(
            "{}: harshest loss of effectiveness of each run vs its onset (o kept, x diverged)",
            meta.campaign
        ),
        ("onset, s", "smallest k over U1..U4, tau"),
        meta,
        &loe,
    )? {
        out.push(p);
    }
    let rotor = per_controller(meta, t, |c, r| {
        (1..=6).find_map(|k| {
            let factor = match c.text(r, &format!("rotor{k}_kind")) {
                "off" => 0.0,
                "scale" => c.num(r, &format!("rotor{k}_value"))?,
                _ => return None,
            };
            Some((c.num(r, &format!("rotor{k}_onset_s"))?, factor))
        })
    });
    let p = dir.join("failure-rotor.png");
    if scatter(
        &p,
        &format!(
            "{}: rotor factor (off = 0; stuck and bias not shown) vs onset (o kept, x diverged)",
            meta.campaign
        ),
        ("onset, s", "rotor force factor"),
        meta,
        &rotor,
    )? {
        out.push(p);
    }
    let mass = per_controller(meta, t, |c, r| {
        Some((c.num(r, "disturbance_scale")?, c.num(r, "m_factor")?))
    });
    let p = dir.join("failure-mass-disturbance.png");
    if scatter(
        &p,
        &format!(
            "{}: airframe mass factor vs (103) scale (o kept, x diverged)",
            meta.campaign
        ),
        ("scale of (103)", "m factor"),
        meta,
        &mass,
    )? {
        out.push(p);
    }
    let p = dir.join("distributions.png");
    if distributions(&p, meta, t)? {
        out.push(p);
    }
    Ok(out)
}
