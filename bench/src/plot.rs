//! `bench.svg`: loop and hop latencies per case against the floors (plotters).

use super::*;

/// `bench.svg` and `bench.png`, a percentile-distribution plot: each floor's and the
/// stack's hops' latency [µs, log] against percentile (as "nines").
pub(super) fn plot(r: &BenchReport, path: &Path) -> anyhow::Result<()> {
    let series = series(r);
    figures::svg_and_png!(path, (1100, 700), draw_on(&series))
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

fn draw_on<DB: plotters::prelude::DrawingBackend>(
    root: plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    series: &Series,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    use plotters::prelude::*;
    let ymax = series
        .iter()
        .flat_map(|(_, v)| v.iter().map(|p| p.1))
        .fold(10.0, f64::max)
        * 2.0;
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

/// The lowest miss fraction the rate figure shows [%]: a layer that missed nothing is
/// drawn on this line (a log axis has no 0), and the caption says so.
const RATES_FLOOR_PCT: f64 = 1e-3;

/// `bench-rates.svg` (issue 37): pooled deadline misses [%] against the rate, log
/// axes, one line per layer (the timer floor, the topology, the stack) and the bound
/// the stack is judged by (2 × the floor + 2 periods, pooled). Nothing is drawn with
/// fewer than two rates compared.
pub(super) fn plot_rates(r: &BenchReport, path: &Path) -> anyhow::Result<bool> {
    let mut cs: Vec<&compare::Comparison> = r.comparisons.iter().collect();
    cs.sort_by_key(|c| c.rate_hz);
    if cs.len() < 2 {
        return Ok(false);
    }
    figures::svg_and_png!(path, (900, 600), rates_on(&cs))?;
    Ok(true)
}

/// One line of [`plot_rates`]: its name, colour and miss fraction of a comparison.
type RateLayer = (
    &'static str,
    plotters::style::RGBColor,
    fn(&compare::Comparison) -> f64,
);

/// The lines of [`plot_rates`]: the timer floor, the topology, the stack, the bound.
fn rate_layers() -> [RateLayer; 4] {
    use plotters::style::RGBColor;
    [
        (
            "timer floor (the plant's timer alone)",
            RGBColor(120, 120, 120),
            |c| c.verdict.miss_floor,
        ),
        (
            "topology (the processes and wake-ups, no model, no law)",
            RGBColor(31, 119, 180),
            |c| c.verdict.topology_miss,
        ),
        ("stack", RGBColor(214, 39, 40), |c| c.verdict.stack_miss),
        (
            "bound: 2 × floor + 2 periods",
            RGBColor(44, 160, 44),
            |c| c.verdict.bound_fraction(),
        ),
    ]
}

/// [`plot_rates`] on one backend.
fn rates_on<DB: plotters::prelude::DrawingBackend>(
    root: plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    cs: &[&compare::Comparison],
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    use plotters::prelude::*;
    let pct = |f: f64| (100.0 * f).max(RATES_FLOOR_PCT);
    let layers = rate_layers();
    let (lo, hi) = (
        cs[0].rate_hz as f64 / 1.5,
        cs[cs.len() - 1].rate_hz as f64 * 1.5,
    );
    let ymax = cs
        .iter()
        .flat_map(|c| layers.iter().map(move |(_, _, f)| pct(f(c))))
        .fold(1.0, f64::max)
        * 3.0;
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "Deadline misses against rate, pooled over the rounds (2 joints; 0 drawn at {RATES_FLOOR_PCT} %)"
            ),
            ("sans-serif", 18),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((lo..hi).log_scale(), (RATES_FLOOR_PCT / 2.0..ymax).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("rate [Hz]")
        .y_desc("deadline misses [%]")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y}"))
        .draw()?;
    for (name, color, f) in layers {
        let pts: Vec<(f64, f64)> = cs.iter().map(|c| (c.rate_hz as f64, pct(f(c)))).collect();
        let style = color.stroke_width(if name == "stack" { 3 } else { 2 });
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), style))?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
