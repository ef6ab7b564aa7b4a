//! The catalogue of the figures: which columns of which runs make each of the paper's figures
//! (the table in the module doc of [`super`]), their panels and footers, and [`draw_all`], which
//! reads a run directory and writes them all.

use super::*;

/// A panel spec: (title, y label, measured column, reference column).
pub(super) type PanelSpec<'a> = (&'a str, &'a str, &'a str, Option<&'a str>);

/// What the dashed curves of a time figure are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kind {
    /// No dashed curves.
    Plain,
    /// Dashed references.
    Tracking,
    /// Dashed true disturbances; all-zero estimate columns (no observer) are not drawn.
    Disturbance,
}

/// A time figure spec: (offset from the scenario's first figure, stem, title, panels, columns,
/// kind).
pub(super) type FigSpec<'a> = (u32, &'a str, &'a str, Vec<PanelSpec<'a>>, usize, Kind);

/// Curves of one panel: each run's `col` solid; `reference` dashed, once in black when it is the
/// same in every run, else per run in the run's colour. `skip_zero` drops all-zero columns.
pub(super) fn panel_curves(
    ctx: &Context,
    col: &str,
    reference: Option<&str>,
    skip_zero: bool,
) -> Vec<Curve> {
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

pub(super) fn time_figure(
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
pub(super) fn display_name(col: &str) -> String {
    col.replace("theta", "θ")
        .replace("phi", "φ")
        .replace("psi", "ψ")
        .replace("tau", "τ")
}

pub(super) fn event_label(e: &Event) -> String {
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
pub(super) fn build_markers(runs: &[Run]) -> (Vec<Marker>, Vec<String>) {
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
    draw(run_dir, false)
}

/// Draws only the truth-against-estimate figure (`plots/estimation.{png,svg}`) of the run in
/// `run_dir`, when every run had the estimator in the loop (else nothing); `mmuav-sim run` calls
/// it.
pub fn draw_estimation(run_dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    draw(run_dir, true)
}

fn draw(run_dir: &Path, only_estimation: bool) -> Result<Vec<PathBuf>, PlotError> {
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
    for (offset, stem, what, panels, cols, kind) in specs.into_iter().filter(|_| !only_estimation) {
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

    // Not a paper figure: the body rates, drawn when a rotor fault happened outside the
    // paper's scenarios (the yaw rate of a vehicle with a rotor out, issue 10).
    let rotor_fault = runs
        .iter()
        .any(|r| r.events.iter().any(|e| e.kind == "rotor_fault"));
    if ctx.scenario.is_none() && rotor_fault && !only_estimation {
        let panels: Vec<PanelSpec> = vec![
            ("roll rate", "φ̇ (rad/s)", "phi_dot", None),
            ("pitch rate", "θ̇ (rad/s)", "theta_dot", None),
            ("yaw rate", "ψ̇ (rad/s)", "psi_dot", None),
        ];
        let header = ctx.header("", "Body rates φ̇, θ̇, ψ̇", Vec::new());
        emit(
            time_figure(&ctx, header, &panels, 1, false),
            "body_rates".into(),
        )?;
    }

    // Not a paper figure: truth against estimate, drawn when the estimator was in the loop
    // (issue 17): the estimate solid, the true state dashed in the run's colour; the errors as
    // summary.json's "estimation" block scores them.
    if !runs.is_empty() && runs.iter().all(Run::has_estimate) {
        let panels: Vec<PanelSpec> = vec![
            (
                "tilt (estimate; true dashed)",
                "tilt (rad)",
                "est_tilt",
                Some("true_tilt"),
            ),
            ("tilt error", "rad", "err_tilt", None),
            (
                "yaw ψ (estimate; true dashed)",
                "ψ (rad)",
                "est_psi",
                Some("psi"),
            ),
            ("yaw error |Δψ|", "rad", "err_yaw", None),
            ("x (estimate; true dashed)", "x (m)", "est_x", Some("x")),
            ("position error |Δp|", "m", "err_position", None),
            (
                "vx (estimate; true dashed)",
                "vx (m/s)",
                "est_vx",
                Some("vx"),
            ),
            ("velocity error |Δv|", "m/s", "err_velocity", None),
        ];
        let extra = vec![LegendItem {
            label: "true state".into(),
            color: REF_COLOR,
            dash: Dash::Dashed,
            run: None,
        }];
        let header = ctx.header("", "The estimator: truth against estimate", extra);
        emit(
            time_figure(&ctx, header, &panels, 2, false),
            "estimation".into(),
        )?;
    }
    if only_estimation {
        return Ok(written);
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
            let (color, entry) = ctx.summary_entry(name, i, c.diverged);
            legend.push(entry);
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
        if let Some(fig) = bars::chattering_figure(s, &ctx) {
            written.extend(save(&fig, &out_dir, "chattering")?);
        }
    }
    Ok(written)
}
