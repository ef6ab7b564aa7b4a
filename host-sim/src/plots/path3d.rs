//! Drawing the 3D path figure.

use super::*;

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
