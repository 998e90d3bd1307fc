//! `energy.png/.svg`: the Lyapunov function of eq. (12) and its rate, and the passivity
//! balance of the open-loop plant (eq. 9) with its margin. Energies in V m (eq. (5) is written
//! in volts: the force equation divided by beta2, so 1 V m = beta2 J).

use crate::plots::{err, line_panel, panel, robust_range, window_marks, Panel, Series, COLORS};
use anyhow::Result;
use omnipbc_sim::report::Run;
use plotters::coord::Shift;
use plotters::prelude::*;

pub fn energy<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &Run,
    marks: &[f64],
) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((4, 1));
    let t: Vec<f64> = run.records.iter().map(|r| r.t).collect();
    let pts = |f: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> {
        t.iter().enumerate().map(|(i, t)| (*t, f(i))).collect()
    };
    let l = &run.lyapunov;
    // The energies are those of eq. (5) as written, in volts: M, D in V s^2/m and V s/m
    // (the force equation divided by beta2), so an energy is in V m (1 V m = beta2 J).
    // V spans many decades (a spike at t = 0, then a slow decay): plot log10 V, with zeros
    // drawn at 1e-16 of the peak so that a vanishing V stays on the chart.
    let v_max = l
        .iter()
        .map(|s| s.v)
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let floor = if v_max > 0.0 { v_max * 1e-16 } else { 1e-300 };
    line_panel(
        &panels[0],
        "Lyapunov function V = 1/2 e'^T M e' + 1/2 e^T K_p e  (eq. 12), log scale",
        "t [s]",
        "log10 (V / 1 V m)",
        &[("log10 V", COLORS[0], pts(&|i| l[i].v.max(floor).log10()))],
        marks,
    )?;
    let rates: Vec<Series<'_>> = vec![
        (
            "e'^T M e'' + e^T K_p e'",
            COLORS[0],
            pts(&|i| l[i].rate_direct),
        ),
        (
            "-e'^T (D + K_d) e'",
            COLORS[1],
            pts(&|i| l[i].rate_identity),
        ),
    ];
    // The rate is dominated by the transient at t = 0: the axis spans the 0.5 %..99.5 %
    // quantiles and the caption gives the extremes drawn at its edge.
    let (y_range, outside) =
        robust_range(rates.iter().flat_map(|s| s.2.iter().map(|p| p.1)), 0.005);
    let caption = match outside {
        Some((lo, hi)) => format!(
            "dV/dt (eq. 12); off scale, drawn at the edge: extremes {lo:.3} .. {hi:.3} V m/s"
        ),
        None => "dV/dt (eq. 12)".to_string(),
    };
    panel(
        &panels[1],
        &Panel {
            caption: &caption,
            x_label: "t [s]",
            y_label: "dV/dt [V m/s]",
            series: &rates,
            marks: &window_marks(marks),
            y_range: outside.map(|_| y_range),
        },
    )?;
    let p = &run.passivity;
    let h0 = p.first().map(|s| s.storage).unwrap_or(0.0);
    let balance: Vec<Series<'_>> = vec![
        ("supplied S", COLORS[1], pts(&|i| p[i].supplied)),
        (
            "stored H_0(t) - H_0(0)",
            COLORS[0],
            pts(&|i| p[i].storage - h0),
        ),
    ];
    line_panel(
        &panels[2],
        "Passivity of the plant (eq. 9): H_0(t) - H_0(0) <= S(t) = int q'^T tau dt",
        "t [s]",
        "energy [V m]",
        &balance,
        marks,
    )?;
    let margin: Vec<Series<'_>> = vec![
        (
            "margin S - (H_0 - H_0(0))",
            COLORS[2],
            pts(&|i| p[i].supplied - (p[i].storage - h0)),
        ),
        (
            "margin - W_D (residual)",
            COLORS[0],
            pts(&|i| p[i].supplied - (p[i].storage - h0) - p[i].dissipated),
        ),
    ];
    line_panel(
        &panels[3],
        "Margin (>= 0: passive); W_D = int q'^T D q' dt explains it, residual",
        "t [s]",
        "energy [V m]",
        &margin,
        marks,
    )
}
