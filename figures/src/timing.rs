//! The realtime run's timing figures that must read at a glance: each hop's latency by
//! percentile (log axes, labelled as HdrHistogram plots them), and the deadline misses
//! as a raster (one mark per missed period, one named row per cause).

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

/// The percentiles drawn, as "nines" (x = −log₁₀(1 − p)), and their labels; the
/// maximum is drawn one step past the last.
pub const PERCENTILES: [(&str, f64, &str); 6] = [
    ("p50_us", std::f64::consts::LOG10_2, "50 %"),
    ("p90_us", 1.0, "90 %"),
    ("p99_us", 2.0, "99 %"),
    ("p999_us", 3.0, "99.9 %"),
    ("p9999_us", 4.0, "99.99 %"),
    ("max_us", 5.0, "max"),
];

/// One hop's curve: its name and (nines, latency [µs]) points.
pub type HopCurve = (String, Vec<(f64, f64)>);

/// Each hop by percentile into `path` (`.svg`, and `.png` beside it).
pub fn plot_latency(path: &Path, caption: &str, hops: &[HopCurve]) -> anyhow::Result<()> {
    svg_and_png!(path, (1100, 650), latency_on(caption, hops))
}

fn latency_on<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    hops: &[HopCurve],
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("drawing: {e}");
    let ys = || {
        hops.iter()
            .flat_map(|h| h.1.iter().map(|p| p.1))
            .filter(|y| *y > 0.0)
    };
    let y_lo = ys().fold(1.0, f64::min).max(0.01) / 1.5;
    let y_hi = ys().fold(10.0, f64::max) * 2.0;
    root.fill(&WHITE).map_err(e)?;
    // The legend goes in its own column, off the data.
    let (plot, legend) = root.split_horizontally(800);
    let mut chart = ChartBuilder::on(&plot)
        .caption(caption, ("sans-serif", 18))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0f64..5.3, (y_lo..y_hi).log_scale())
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("percentile")
        .y_desc("latency [µs] (log scale)")
        .x_labels(0)
        .y_label_formatter(&|y| format!("{y}"))
        .draw()
        .map_err(e)?;
    draw_percentile_ticks(&mut chart, (y_lo, y_hi))?;
    let mut names = Vec::new();
    for (i, (name, pts)) in hops.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
            .map_err(e)?;
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
            .map_err(e)?;
        names.push((name.clone(), color));
    }
    draw_legend(&legend, &names)?;
    root.present().map_err(e)?;
    Ok(())
}

/// One cause's row of the raster: its name and the times of its missed periods [s].
pub type MissRow = (String, Vec<f64>);

/// The deadline misses as a raster into `path` (`.svg`, `.png` beside it): a row per
/// cause (named on the axis, with its count), a mark per missed period at its time,
/// swaps as dashed verticals, over the run's `duration_s`.
pub fn plot_misses(
    path: &Path,
    caption: &str,
    rows: &[MissRow],
    swaps: &[f64],
    duration_s: f64,
) -> anyhow::Result<()> {
    let size = (1100, 140 + 40 * rows.len().max(1) as u32);
    svg_and_png!(path, size, misses_on(caption, rows, swaps, duration_s))
}

fn misses_on<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    rows: &[MissRow],
    swaps: &[f64],
    duration_s: f64,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("drawing: {e}");
    let n = rows.len().max(1);
    let labels: Vec<String> = rows
        .iter()
        .map(|(c, at)| format!("{c} ({})", at.len()))
        .collect();
    let widest = labels.iter().map(|l| l.chars().count()).max().unwrap_or(4) as u32;
    root.fill(&WHITE).map_err(e)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 18))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(20 + 8 * widest)
        .build_cartesian_2d(0.0f64..duration_s.max(1e-3), -0.5f64..n as f64 - 0.5)
        .map_err(e)?;
    let names = labels.clone();
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_labels(n)
        .y_label_formatter(&move |y| {
            let k = y.round();
            if (y - k).abs() < 1e-6 && k >= 0.0 {
                names.get(k as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .disable_y_mesh()
        .draw()
        .map_err(e)?;
    draw_swaps(&mut chart, swaps, n)?;
    for (i, (_, at)) in rows.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let y = i as f64;
        chart
            .draw_series(at.iter().map(|&t| {
                PathElement::new(vec![(t, y - 0.3), (t, y + 0.3)], color.stroke_width(2))
            }))
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// The percentile ticks, labelled, over the latency range `y`.
fn draw_percentile_ticks<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, LogCoord<f64>>>,
    (y_lo, y_hi): (f64, f64),
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("drawing: {e}");
    for (_, x, label) in PERCENTILES {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(x, y_lo), (x, y_hi)],
                BLACK.mix(0.15).stroke_width(1),
            )))
            .map_err(e)?;
        chart
            .draw_series(std::iter::once(Text::new(
                label.to_string(),
                (x - 0.12, y_lo * 1.12),
                ("sans-serif", 13).into_font(),
            )))
            .map_err(e)?;
    }
    Ok(())
}

/// Each hop's name beside its colour, in the legend's column.
fn draw_legend<DB: DrawingBackend>(
    legend: &DrawingArea<DB, plotters::coord::Shift>,
    names: &[(String, RGBAColor)],
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("drawing: {e}");
    for (i, (name, color)) in names.iter().enumerate() {
        let y = 60 + 22 * i as i32;
        legend
            .draw(&PathElement::new(
                vec![(10, y), (35, y)],
                color.stroke_width(3),
            ))
            .map_err(e)?;
        legend
            .draw(&Text::new(
                name.clone(),
                (42, y - 7),
                ("sans-serif", 14).into_font(),
            ))
            .map_err(e)?;
    }
    Ok(())
}

/// The swaps as dashed verticals across the `n` rows.
fn draw_swaps<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    swaps: &[f64],
    n: usize,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("drawing: {e}");
    for &t in swaps {
        chart
            .draw_series(DashedLineSeries::new(
                [(t, -0.5), (t, n as f64 - 0.5)],
                5,
                4,
                crate::SWAP.stroke_width(1),
            ))
            .map_err(e)?;
    }
    Ok(())
}
