//! `supervisor budget`'s figure: tracking error against latency, one curve per law.

use plotters::prelude::*;
use std::path::Path;

/// One law's curve for [`plot_budget`]: its name, and (delay [µs], RMS e [rad]) points
/// by delay (a diverged run left out).
pub type BudgetCurve = (String, Vec<(f64, f64)>);

/// `supervisor budget`'s figure into `path` (`.svg`, and `.png` beside it): RMS e of
/// the worse joint against the emulated delay, one curve per law, on a log scale of
/// error against a log scale of delay (1 µs to the longest searched), with the
/// measured tick → arrival p50 and p99 of this machine marked when given.
pub fn plot_budget(
    path: &Path,
    rate_hz: u32,
    curves: &[BudgetCurve],
    marks: Option<[f64; 2]>,
) -> anyhow::Result<()> {
    svg_and_png!(path, (1100, 650), plot_budget_on(rate_hz, curves, marks))
}

/// The laws' colours, in the order of the curves.
const COLORS: [RGBColor; 3] = [
    RGBColor(200, 30, 60),
    RGBColor(30, 110, 200),
    RGBColor(20, 140, 60),
];

/// The error axis's range: the finite, positive errors with a margin (1e-4..1 when
/// there are none).
fn error_range(curves: &[BudgetCurve]) -> (f64, f64) {
    let (y_lo, y_hi) = curves
        .iter()
        .flat_map(|c| c.1.iter())
        .map(|p| p.1)
        .filter(|y| *y > 0.0 && y.is_finite())
        .fold((f64::INFINITY, 0.0f64), |(a, b), y| (a.min(y), b.max(y)));
    if y_hi > 0.0 {
        (y_lo / 1.5, y_hi * 1.5)
    } else {
        (1e-4, 1.0)
    }
}

/// One line with its points per law.
fn draw_curves<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>,
    curves: &[BudgetCurve],
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("drawing: {e}");
    for (i, (name, points)) in curves.iter().enumerate() {
        let color = COLORS
            .get(i)
            .copied()
            .map_or(Palette99::pick(i).to_rgba(), |c| c.to_rgba());
        let line: Vec<(f64, f64)> = points.iter().map(|&(x, y)| (x.max(1.0), y)).collect();
        chart
            .draw_series(LineSeries::new(line.iter().copied(), color.stroke_width(2)))
            .map_err(e)?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        chart
            .draw_series(line.iter().map(|&p| Circle::new(p, 3, color.filled())))
            .map_err(e)?;
    }
    Ok(())
}

/// The measured p50 and p99 as dashed verticals over the error range `y`.
fn draw_marks<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>,
    [p50, p99]: [f64; 2],
    (y_lo, y_hi): (f64, f64),
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("drawing: {e}");
    for (name, x, style) in [
        ("measured p50", p50, BLACK.stroke_width(1)),
        ("measured p99", p99, RED.stroke_width(1)),
    ] {
        chart
            .draw_series(DashedLineSeries::new(
                [(x.max(1.0), y_lo), (x.max(1.0), y_hi)],
                6,
                4,
                style,
            ))
            .map_err(e)?
            .label(format!("{name} {x:.0} µs"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    Ok(())
}

/// [`plot_budget`] on one backend.
fn plot_budget_on<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    rate_hz: u32,
    curves: &[BudgetCurve],
    marks: Option<[f64; 2]>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("drawing: {e}");
    let x_hi = curves
        .iter()
        .flat_map(|c| c.1.iter())
        .map(|p| p.0)
        .fold(10.0, f64::max)
        * 1.5;
    let (y_lo, y_hi) = error_range(curves);
    root.fill(&WHITE).map_err(e)?;
    let caption = format!(
        "Tracking error against latency ({rate_hz} Hz, tracking with the chirp; a period is {:.0} µs)",
        1e6 / rate_hz as f64
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d((1.0f64..x_hi).log_scale(), (y_lo..y_hi).log_scale())
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("delay from the state to its command's action [µs] (log scale; 0 drawn at 1 µs)")
        .y_desc("RMS e, worse joint [rad] (log scale)")
        .draw()
        .map_err(e)?;
    draw_curves(&mut chart, curves)?;
    if let Some(marks) = marks {
        draw_marks(&mut chart, marks, (y_lo, y_hi))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}
