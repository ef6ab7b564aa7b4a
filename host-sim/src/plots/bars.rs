//! Bar charts: the ISE/IAE/ITAE criteria (Fig. 26) and the chattering figures.

use super::*;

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

/// The chattering chart: two panels (increment energy, total variation), three groups each
/// (`U1..U3`, `τ`, rotor forces), one bar per controller, log scale.
#[derive(Debug, Clone)]
pub(super) struct ChatteringFigure {
    header: Header,
    /// `(colour, diverged, [energy; 3], [variation; 3])` per controller.
    series: Vec<(RGBColor, bool, [f64; 3], [f64; 3])>,
}

const GROUPS: [&str; 3] = ["u1_u3", "tau", "rotors"];

/// The chattering chart of a summary, or `None` when no controller has the figures.
pub(super) fn chattering_figure(s: &Summary, ctx: &Context) -> Option<ChatteringFigure> {
    let mut names: Vec<&String> = s.controllers.keys().collect();
    names.sort_by(|a, b| controller_rank(a).cmp(&controller_rank(b)).then(a.cmp(b)));
    let mut series = Vec::new();
    let mut legend = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let c = &s.controllers[*name];
        let Some(ch) = &c.chattering else { continue };
        let pick =
            |m: &BTreeMap<String, f64>| GROUPS.map(|g| m.get(g).copied().unwrap_or(f64::NAN));
        let (color, entry) = ctx.summary_entry(name, i, c.diverged);
        legend.push(entry);
        series.push((
            color,
            c.diverged,
            pick(&ch.increment_energy),
            pick(&ch.total_variation),
        ));
    }
    if series.is_empty() {
        return None;
    }
    let mut footer = vec![
        "At the control rate over the run: increment energy 1/2 Σ|v_k − v_(k−1)|², total \
         variation Σ|v_k − v_(k−1)|₁ (v = U1..U3 in N·m, τ in N·m, the six rotor forces in N)."
            .to_string(),
    ];
    if series.iter().any(|s| s.1) {
        footer.push("* diverged: the sums stop when the run was stopped.".into());
    }
    Some(ChatteringFigure {
        header: Header {
            title: format!("Chattering per controller ({})", ctx.scenario_label),
            legend,
            footer,
        },
        series,
    })
}

impl Figure for ChatteringFigure {
    fn size(&self) -> (u32, u32) {
        (1600, 700)
    }

    fn render<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _bitmap: bool,
    ) -> DrawResult<DB> {
        let body = draw_header(root, &self.header)?;
        let areas = body.split_evenly((1, 2));
        let titles = ["Increment energy", "Total variation"];
        let labels = ["U1..U3", "τ", "rotors"];
        let n = self.series.len().max(1) as f64;
        let width = 0.8 / n;
        for (k, area) in areas.iter().enumerate() {
            let values = |s: &(RGBColor, bool, [f64; 3], [f64; 3])| if k == 0 { s.2 } else { s.3 };
            let positive: Vec<f64> = self
                .series
                .iter()
                .flat_map(&values)
                .filter(|v| v.is_finite() && *v > 0.0)
                .map(|v| v.min(AXIS_LIMIT))
                .collect();
            let lo = positive.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = positive.iter().copied().fold(0.0f64, f64::max);
            let (lo, hi) = if positive.is_empty() {
                (1e-3, 1.0)
            } else {
                (lo / 3.0, hi * 5.0)
            };
            let mut chart = ChartBuilder::on(area)
                .caption(titles[k], font(20))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(78)
                .build_cartesian_2d(-0.5f64..2.5f64, (lo..hi).log_scale())?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(7)
                .y_desc("log scale")
                .label_style(font(16))
                .axis_desc_style(font(17))
                .light_line_style(LIGHT_GRID_COLOR)
                .bold_line_style(GRID_COLOR)
                .x_label_formatter(&|v| {
                    let i = v.round();
                    if (v - i).abs() < 1e-6 && (0.0..3.0).contains(&i) {
                        labels[i as usize].to_string()
                    } else {
                        String::new()
                    }
                })
                .y_label_formatter(&|v| number(*v))
                .draw()?;
            for (j, s) in self.series.iter().enumerate() {
                for (a, &v) in values(s).iter().enumerate() {
                    if !(v.is_finite() && v > 0.0) {
                        continue;
                    }
                    let x0 = a as f64 - 0.4 + j as f64 * width;
                    let x1 = x0 + width * 0.92;
                    let v = v.clamp(lo, hi);
                    chart.draw_series(std::iter::once(Rectangle::new(
                        [(x0, lo), (x1, v)],
                        s.0.filled(),
                    )))?;
                    if s.1 {
                        let (px, py) = chart.plotting_area().map_coordinate(&(0.5 * (x0 + x1), v));
                        root.draw(&Text::new("*", (px - 3, py - 16), font(16)))?;
                    }
                }
            }
        }
        Ok(())
    }
}
