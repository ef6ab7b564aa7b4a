//! Drawing a figure of time series panels.

use super::*;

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
