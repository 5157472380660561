//! `bench.svg`: loop and hop latencies per case against the floors (plotters).

use super::*;

/// Percentile-distribution plot: latency [µs, log] against percentile (as "nines").
pub(super) fn plot(r: &BenchReport, path: &Path) -> anyhow::Result<()> {
    figures::fonts()?;
    draw(&series(r), path)
}

/// The curves: each floor, and the 1 kHz 2-joint blocking stack's hops; (nines, µs).
type Series = Vec<(String, Vec<(f64, f64)>)>;

fn series(r: &BenchReport) -> Series {
    let quantiles = [
        0.0, 0.5, 0.75, 0.9, 0.95, 0.99, 0.995, 0.999, 0.9995, 0.9999,
    ];
    let nines = |q: f64| -(1.0 - q).log10();
    let curve = |h: &Hop| -> Vec<(f64, f64)> {
        if h.hist.is_empty() {
            return Vec::new();
        }
        quantiles
            .iter()
            .map(|&q| {
                (
                    nines(q),
                    (h.hist.value_at_quantile(q) as f64 / 1000.0).max(0.1),
                )
            })
            .collect()
    };
    let mut series: Series = r
        .floors
        .iter()
        .map(|f| (format!("floor: {}", f.name), curve(&f.hop)))
        .collect();
    if let Some(c) = r
        .cases
        .iter()
        .find(|c| c.rate_hz == 1000 && c.joints == 2 && c.wake == WakeMode::Blocking)
    {
        if let Some(l) = &c.latency {
            for h in [
                &l.wake_late,
                &l.state_to_controller[0],
                &l.controller_to_supervisor[0],
                &l.supervisor_to_plant,
                &l.loop_,
            ] {
                series.push((format!("stack 1 kHz blocking: {}", h.name), curve(h)));
            }
        }
    }
    series
}

fn draw(series: &Series, path: &Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let ymax = series
        .iter()
        .flat_map(|(_, v)| v.iter().map(|p| p.1))
        .fold(10.0, f64::max)
        * 2.0;
    let root = SVGBackend::new(path, (1100, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Latency by percentile (log scale) — stack hops and this machine's floors",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0f64..4.2, (0.1f64..ymax).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("percentile")
        .y_desc("latency [µs]")
        .x_labels(5)
        .x_label_formatter(&|x| {
            let p = format!("{:.4}", 100.0 * (1.0 - 10f64.powf(-*x)));
            format!("{}%", p.trim_end_matches('0').trim_end_matches('.'))
        })
        .draw()?;
    for (i, (name, pts)) in series.iter().enumerate() {
        if pts.is_empty() {
            continue;
        }
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
