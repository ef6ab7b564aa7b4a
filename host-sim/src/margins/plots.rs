//! The margins plot (`margins.png`, `margins.svg`): above, the delay margin of each loop group,
//! one bar per variant, with the 10 ms target; below, each variant's gain range per group
//! as a bar from its lowest to its highest factor on a log axis, with the x0.5 and x2 targets.
//! A margin at the grid's end (at least that much) carries a `+`.

use super::MarginsReport;
use crate::loop_break::LoopGroup;
use crate::plot_style::{controller_color, font};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

const TARGET: RGBColor = RGBColor(90, 90, 90);

/// True when `dir` holds no `margins.json` (a finished result is not overwritten).
pub fn out_is_free(dir: &Path) -> bool {
    !dir.join("margins.json").exists()
}

/// Draw `margins.png` and `margins.svg` into `dir`.
pub fn draw(dir: &Path, r: &MarginsReport) -> Result<(), String> {
    crate::plot_style::register_fonts()?;
    let size = (1600, 1100);
    let png = dir.join("margins.png");
    let svg = dir.join("margins.svg");
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        render(&root, r).map_err(|e| format!("{}: {e}", png.display()))?;
        root.present()
            .map_err(|e| format!("{}: {e}", png.display()))?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        render(&root, r).map_err(|e| format!("{}: {e}", svg.display()))?;
        root.present()
            .map_err(|e| format!("{}: {e}", svg.display()))?;
    }
    Ok(())
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn render<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, r: &MarginsReport) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (title, rest) = root.split_vertically(50);
    title.draw(&Text::new(
        if r.seeds.is_empty() {
            format!(
                "Margins on {} (extra delay and gain per loop group)",
                r.scenario
            )
        } else {
            format!(
                "Margins on {} (extra delay and gain per loop group; the worst over sensor seeds {:?})",
                r.scenario, r.seeds
            )
        },
        (20, 12),
        font(24),
    ))?;
    let (legend, rest) = rest.split_vertically(36);
    let names: Vec<&String> = r.variants.keys().collect();
    let mut x = 20;
    for (i, n) in names.iter().enumerate() {
        let c = controller_color(n, i);
        legend.draw(&Rectangle::new([(x, 10), (x + 18, 26)], c.filled()))?;
        legend.draw(&Text::new(n.to_string(), (x + 24, 8), font(18)))?;
        x += 40 + 10 * n.len() as i32;
    }
    let mut foot: Vec<String> = r
        .unperturbed_fails
        .iter()
        .map(|(v, w)| format!("{v}: no margins, does not fly and track unperturbed ({w})"))
        .collect();
    foot.push("+ : at the grid's end (the margin is at least that)".into());
    let (body, footer) =
        rest.split_vertically(rest.dim_in_pixel().1 as i32 - 24 * foot.len() as i32 - 10);
    for (i, l) in foot.iter().enumerate() {
        footer.draw(&Text::new(l.clone(), (20, 4 + 24 * i as i32), font(16)))?;
    }
    let (top, bottom) = body.split_vertically(body.dim_in_pixel().1 / 2);
    let groups = LoopGroup::ALL;
    let n = names.len().max(1) as f64;
    let w = 0.8 / n;
    let at_end = |v: &str, g: LoopGroup, k: &str| {
        r.at_grid_end
            .iter()
            .any(|s| s == &format!("{v}/{}/{k}", g.name()))
    };
    let label = |v: &f64| {
        let i = v.round();
        if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < groups.len() {
            groups[i as usize].name().to_string()
        } else {
            String::new()
        }
    };

    let dmax = r
        .variants
        .values()
        .flat_map(|m| m.delay_margin_s.values())
        .fold(0.0f64, |a, &b| a.max(b * 1e3))
        .max(12.0)
        * 1.15;
    let mut chart = ChartBuilder::on(&top)
        .caption(
            "delay margin (extra transport delay that still flies and tracks)",
            font(20),
        )
        .margin(14)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(-0.5f64..(groups.len() as f64 - 0.5), 0.0..dmax)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(groups.len() * 2 + 1)
        .x_label_formatter(&label)
        .y_desc("ms")
        .label_style(font(16))
        .axis_desc_style(font(17))
        .draw()?;
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(-0.5, 10.0), (groups.len() as f64 - 0.5, 10.0)],
        TARGET.stroke_width(2),
    )))?;
    for (j, (v, m)) in r.variants.iter().enumerate() {
        let c = controller_color(v, j);
        for (gi, g) in groups.iter().enumerate() {
            let Some(&d) = m.delay_margin_s.get(g.name()) else {
                continue;
            };
            let x0 = gi as f64 - 0.4 + j as f64 * w;
            let x1 = x0 + 0.9 * w;
            let ms = d * 1e3;
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x0, 0.0), (x1, ms)],
                c.filled(),
            )))?;
            let mark = if at_end(v, *g, "delay") { "+" } else { "" };
            chart.draw_series(std::iter::once(Text::new(
                format!("{ms:.0}{mark}"),
                (x0, ms + dmax * 0.01),
                font(13),
            )))?;
        }
    }

    let mut chart = ChartBuilder::on(&bottom)
        .caption(
            "gain range (factor on the group's commands that still flies and tracks)",
            font(20),
        )
        .margin(14)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(
            -0.5f64..(groups.len() as f64 - 0.5),
            (0.07f64..14.0).log_scale(),
        )?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(groups.len() * 2 + 1)
        .x_label_formatter(&label)
        .y_desc("gain factor")
        .label_style(font(16))
        .axis_desc_style(font(17))
        .draw()?;
    for t in [0.5, 2.0] {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(-0.5, t), (groups.len() as f64 - 0.5, t)],
            TARGET.stroke_width(2),
        )))?;
    }
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(-0.5, 1.0), (groups.len() as f64 - 0.5, 1.0)],
        TARGET.mix(0.4).stroke_width(1),
    )))?;
    for (j, (v, m)) in r.variants.iter().enumerate() {
        let c = controller_color(v, j);
        for (gi, g) in groups.iter().enumerate() {
            let Some(&[lo, hi]) = m.gain_range.get(g.name()) else {
                continue;
            };
            let x0 = gi as f64 - 0.4 + j as f64 * w;
            let x1 = x0 + 0.9 * w;
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x0, lo), (x1, hi)],
                c.filled(),
            )))?;
            let lm = if at_end(v, *g, "gain_low") { "+" } else { "" };
            let hm = if at_end(v, *g, "gain_high") { "+" } else { "" };
            chart.draw_series(std::iter::once(Text::new(
                format!("{hi:.2}{hm}"),
                (x0, hi * 1.12),
                font(12),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                format!("{lo:.2}{lm}"),
                (x0, lo / 1.02),
                font(12),
            )))?;
        }
    }
    Ok(())
}
