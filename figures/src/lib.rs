//! A run's figures, drawn from its files (plotters, SVG) into `DIR/figures/`: what a
//! controls engineer looks at before the tables.
//!
//! | file | what | paper |
//! |---|---|---|
//! | `angles.svg` | q_j and q_d,j per joint (swaps marked) | Figs. 5, 8, 11 |
//! | `errors.svg` | e_j = q_j − q_d,j per joint | Figs. 6, 9, 12 |
//! | `inputs.svg` | commanded and applied input with ±limit per joint | Figs. 7, 10 (13 for law (45)) |
//! | `currents.svg` | armature currents (voltage laws) | — |
//! | `disturbance.svg` | φ(t) (with a chirp) | Fig. 4 (missing from the paper: our chirp) |
//! | `latency.svg` | each hop's latency by percentile: 50 %, 90 %, 99 %, 99.9 %, 99.99 %, max against µs, both axes log (realtime) | — |
//! | `period.svg` | the plant's period, its wake-up lateness and the loop over time (realtime) | — |
//! | `misses.svg` | a raster: a mark per missed period at its time, a row per cause (named, with its count), swaps dashed (realtime) | — |
//!
//! `supervisor simulate --paper` adds `comparison-chirp.svg`: the tracking error of
//! laws (24), (33) and (45) under the same chirp, one panel per joint.
//!
//! Each figure is written twice: `NAME.svg` (vector, for the browser and the README) and
//! `NAME.png` (1000 px wide, for everything else); the text is set in DejaVu Sans, which
//! the binary carries (`assets/fonts/`), so no font needs to be installed.
//!
//! A series longer than [`MAX_POINTS`] is drawn from every k-th sample (k the smallest
//! stride that fits), so a 15 s run at 1 kHz draws 3 000 of its 15 000 points.
#![forbid(unsafe_code)]

/// Draws a figure twice, as `path` (SVG) and as `path` with `.png`, at `size`: the
/// fonts registered, then `draw_on(area, args…)` on each backend (`draw_on` generic over
/// the backend). The bench's figures are drawn with it too.
#[macro_export]
macro_rules! svg_and_png {
    ($path:expr, $size:expr, $draw_on:ident ( $($arg:expr),* $(,)? )) => {{
        $crate::fonts()?;
        let path: &std::path::Path = $path;
        $draw_on(
            ::plotters::prelude::IntoDrawingArea::into_drawing_area(
                ::plotters::prelude::SVGBackend::new(path, $size),
            ),
            $($arg),*
        )?;
        let png = path.with_extension("png");
        $draw_on(
            ::plotters::prelude::IntoDrawingArea::into_drawing_area(
                ::plotters::prelude::BitMapBackend::new(&png, $size),
            ),
            $($arg),*
        )
    }};
}

mod budget;
mod panel;
mod timing;
pub use budget::{plot_budget, BudgetCurve};
pub use timing::{plot_latency, plot_misses, HopCurve, MissRow, PERCENTILES};

use anyhow::{bail, Context};
use edrm_config::config::{ClockMode, Disturbance, RunConfig};
use panel::*;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The largest magnitude a value of a run's CSV file may have: a diverged plant state
/// ends a run long before (`plant::model::DIVERGED_*`), and no stamp is written in ns.
pub const MAX_MAGNITUDE: f64 = 1e12;

/// The most points a series is drawn with.
pub const MAX_POINTS: usize = 3000;

/// Registers the font every figure's text is set in (once per process): plotters lays
/// out text with it in SVG and PNG alike.
pub fn fonts() -> anyhow::Result<()> {
    static DONE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok()
    });
    if ok {
        Ok(())
    } else {
        bail!("the figures' font (DejaVu Sans) could not be loaded")
    }
}

/// A CSV file's columns by header name.
pub struct Columns {
    names: Vec<String>,
    values: Vec<Vec<f64>>,
}

impl Columns {
    /// Reads `path`: a header line, then rows of exactly as many fields, each a number
    /// or empty (no value: NaN, as `NaN` itself); a run's file and nothing else. A row
    /// of another length, a field that is not a number, a value beyond
    /// [`MAX_MAGNITUDE`] or a `t_s` that does not increase is refused with its line:
    /// a figure of such a file would mean nothing.
    pub fn read(path: &Path) -> anyhow::Result<Columns> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        Columns::parse(&text).with_context(|| format!("{}: not a run's file", path.display()))
    }

    /// [`Columns::read`] of text.
    pub fn parse(text: &str) -> anyhow::Result<Columns> {
        let mut lines = text.lines();
        let names: Vec<String> = lines
            .next()
            .context("empty")?
            .split(',')
            .map(str::to_string)
            .collect();
        let time = names.iter().position(|n| n == "t_s");
        let mut values = vec![Vec::new(); names.len()];
        for (i, line) in lines.enumerate() {
            let at = i + 2;
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != names.len() {
                bail!(
                    "line {at} has {} fields, the header {}",
                    fields.len(),
                    names.len()
                );
            }
            for (k, field) in fields.iter().enumerate() {
                let v = if field.is_empty() {
                    f64::NAN
                } else {
                    field.parse::<f64>().ok().with_context(|| {
                        format!("line {at}, column {}: {field:?} is not a number", names[k])
                    })?
                };
                if v.abs() > MAX_MAGNITUDE {
                    bail!(
                        "line {at}, column {}: {v:e} is beyond any value a run writes (|v| ≤ {MAX_MAGNITUDE:e})",
                        names[k]
                    );
                }
                if Some(k) == time {
                    if let Some(&prev) = values[k].last() {
                        if v.partial_cmp(&prev) != Some(std::cmp::Ordering::Greater) {
                            bail!("line {at}: t_s = {v} does not increase (the line before has {prev})");
                        }
                    }
                }
                values[k].push(v);
            }
        }
        Ok(Columns { names, values })
    }

    /// Column `name`, if the file has it.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|k| self.values[k].as_slice())
    }

    /// Column `name`, or an error naming the file's columns.
    fn need(&self, name: &str) -> anyhow::Result<&[f64]> {
        self.get(name)
            .with_context(|| format!("no column {name:?} (columns: {})", self.names.join(",")))
    }

    /// Rows.
    pub fn len(&self) -> usize {
        self.values.first().map_or(0, Vec::len)
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The stride that draws `n` samples in at most [`MAX_POINTS`] points.
pub fn stride(n: usize) -> usize {
    n.div_ceil(MAX_POINTS).max(1)
}

/// The completed swaps of a run's `counters.json` at `path` (none if it cannot be read):
/// joint, the state from which the new controller was in charge, and its law's name (an
/// external law's own). `replay` reads a recording's swaps from it too.
pub fn completed_swaps(path: &Path) -> Option<Vec<(usize, u64, String)>> {
    let text = std::fs::read_to_string(path).ok()?;
    let c: serde_json::Value = serde_json::from_str(&text).ok()?;
    Some(
        c["roles"]["swaps"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|s| {
                Some((
                    s["joint"].as_u64()? as usize,
                    s["active_from_seq"].as_u64()?,
                    s["to_law"].as_str().unwrap_or("?").to_string(),
                ))
            })
            .collect(),
    )
}

/// The run's completed swaps (from `counters.json`), if any: joint, the time the new
/// controller took charge [s], and its law's name.
fn swap_records(dir: &Path, rate_hz: f64) -> Vec<(usize, f64, String)> {
    completed_swaps(&dir.join("counters.json"))
        .unwrap_or_default()
        .into_iter()
        .map(|(joint, seq, law)| (joint, seq as f64 / rate_hz, law))
        .collect()
}

/// One figure, before it is drawn.
struct Figure {
    /// File name (`angles.svg`; the PNG takes the same stem)
    name: &'static str,
    caption: String,
    x_label: &'static str,
    panels: Vec<Panel>,
    /// Panels per row (the error figure: the whole run beside its zoom)
    columns: usize,
}

/// The run in `dir`'s clock in words, for the captions (issue 41: a lockstep run's
/// latency figure said "realtime"): `simulate` (one process, no clock of its own), or a
/// multi-process run in lockstep or realtime, with the rate. A multi-process run leaves
/// `counters.json` (killed, `progress.json`); `simulate` neither.
fn mode_words(cfg: &RunConfig, dir: &Path) -> String {
    let stack = dir.join("counters.json").exists() || dir.join("progress.json").exists();
    match (stack, cfg.mode) {
        (false, _) => format!("simulated in one process, {} Hz steps", cfg.rate_hz),
        (true, ClockMode::Realtime) => format!("realtime, {} Hz", cfg.rate_hz),
        (true, ClockMode::Lockstep) => format!("lockstep, {} Hz steps", cfg.rate_hz),
    }
}

/// Where the error figure's zoomed panels start [s]: the RMS window's start (the
/// paper's 5 s, after the start's transient) when the run reaches past it, else a
/// third into the run.
fn zoom_from_s(cfg: &RunConfig) -> f64 {
    let from = cfg.rms_window_s[0];
    if from > 0.0 && from < cfg.duration_s {
        from
    } else {
        cfg.duration_s / 3.0
    }
}

/// What the trace's figures are drawn from.
struct Source<'a> {
    cfg: &'a RunConfig,
    trace: &'a Columns,
    t: &'a [f64],
    /// Per swap: joint, time in charge [s], law
    swapped_to: &'a [(usize, f64, String)],
    /// The run's clock in words ([`mode_words`])
    mode: String,
}

impl Source<'_> {
    fn series(&self, name: &str, y: &[f64], kind: Kind) -> Series {
        curve(name, self.t, y, kind)
    }

    fn column(&self, name: &str, kind: Kind, column: &str) -> anyhow::Result<Series> {
        Ok(self.series(name, self.trace.need(column)?, kind))
    }

    /// `series` of joint `j`'s panel with that joint's swaps marked.
    fn with_swaps(&self, j: usize, series: Vec<Series>) -> Vec<Series> {
        let at: Vec<f64> = self
            .swapped_to
            .iter()
            .filter(|s| s.0 == j)
            .map(|s| s.1)
            .collect();
        with_swaps(series, &at)
    }

    fn title(&self, j: usize) -> String {
        let law = self.cfg.law_of(j);
        let eq = law.builtin().map_or("external", |k| k.equation());
        let mut title = format!("joint {j}: law {} ({})", eq, law.name());
        for (_, t, to) in self.swapped_to.iter().filter(|s| s.0 == j) {
            title.push_str(&format!(", {to} from {t:.2} s"));
        }
        title
    }

    /// One panel per joint, each from `series(j)`.
    fn per_joint(
        &self,
        y_label: &str,
        series: impl Fn(usize) -> anyhow::Result<Vec<Series>>,
    ) -> anyhow::Result<Vec<Panel>> {
        (0..self.cfg.joints())
            .map(|j| {
                Ok(Panel {
                    title: self.title(j),
                    y_label: y_label.to_string(),
                    series: series(j)?,
                })
            })
            .collect()
    }

    /// The input's unit and column names: voltage laws or law (45).
    fn input(&self) -> (&'static str, &'static str, &'static str, &'static str) {
        if self.cfg.voltage_input() {
            ("V", "v_cmd", "v_applied", "v")
        } else {
            ("N·m", "tau_cmd", "tau_applied", "nm")
        }
    }

    /// Figs. 7, 10 (13 for law (45)): each joint's commanded and applied input with
    /// its limit.
    fn inputs_figure(&self) -> anyhow::Result<Figure> {
        let laws = self.cfg.laws_name();
        let (unit, cmd, app, suffix) = self.input();
        Ok(Figure {
            name: "inputs.svg",
            caption: format!(
                "{}, {laws} ({}): commanded dashed over applied, limits dashed",
                if self.cfg.voltage_input() {
                    "Motor voltages"
                } else {
                    "Joint torques"
                },
                self.mode
            ),
            x_label: "t [s]",
            columns: 1,
            panels: self.per_joint(&format!("input [{unit}]"), |j| {
                let limit = self.cfg.input_limit(j);
                let ends = [self.t[0], self.t[self.t.len() - 1]];
                let flat = |v: f64| Series {
                    name: format!("{}limit", if v > 0.0 { "+" } else { "−" }),
                    points: ends.iter().map(|&x| (x, v)).collect(),
                    kind: Kind::Limit,
                };
                Ok(self.with_swaps(
                    j,
                    vec![
                        // Dashed, so it shows over the applied input it mostly equals.
                        self.column("commanded", Kind::Reference, &format!("{cmd}{j}_{suffix}"))?,
                        self.column("applied", Kind::Measured, &format!("{app}{j}_{suffix}"))?,
                        flat(limit),
                        flat(-limit),
                    ],
                ))
            })?,
        })
    }

    /// Figs. 6, 9, 12: per joint, e over the whole run (its scale set by the start's
    /// transient, about 0.2 rad) beside e from [`zoom_from_s`] on a scale of its own,
    /// where the steady-state error (about 1e-3 rad) shows (issue 41).
    fn error_panels(&self) -> anyhow::Result<Vec<Panel>> {
        let from = zoom_from_s(self.cfg);
        let k = self.t.partition_point(|&t| t < from);
        let mut panels = Vec::new();
        for j in 0..self.cfg.joints() {
            let e = self.trace.need(&format!("e{j}_rad"))?;
            panels.push(Panel {
                title: self.title(j),
                y_label: "e [rad]".into(),
                series: vec![self.series("e = q − q_d", e, Kind::Measured)],
            });
            panels.push(Panel {
                title: format!("joint {j}: e from {from:.1} s, its own scale"),
                y_label: "e [rad]".into(),
                series: vec![curve(
                    "e = q − q_d",
                    &self.t[k..],
                    &e[k.min(e.len())..],
                    Kind::Measured,
                )],
            });
        }
        Ok(panels)
    }

    /// Figs. 5, 8, 11: the joint angles against their references.
    fn angles_figure(&self) -> anyhow::Result<Figure> {
        let (laws, mode) = (self.cfg.laws_name(), &self.mode);
        Ok(Figure {
            name: "angles.svg",
            caption: format!(
                "Joint angles, {laws} ({}, {mode}): the reference dashed",
                self.cfg.scenario.name()
            ),
            x_label: "t [s]",
            columns: 1,
            panels: self.per_joint("angle [rad]", |j| {
                Ok(self.with_swaps(
                    j,
                    vec![
                        self.column("q_d (reference)", Kind::Reference, &format!("qd{j}_rad"))?,
                        self.column("q", Kind::Measured, &format!("q{j}_rad"))?,
                    ],
                ))
            })?,
        })
    }

    /// Fig. 4: the disturbance at every input, for the chirp (None otherwise).
    fn disturbance_figure(&self) -> Option<Figure> {
        let (unit, _, _, _) = self.input();
        if !matches!(self.cfg.disturbance, Disturbance::Chirp { .. }) {
            return None;
        }
        let phi: Vec<f64> = self
            .t
            .iter()
            .map(|&x| plant::disturbance::phi(&self.cfg.disturbance, x, self.cfg.duration_s))
            .collect();
        Some(Figure {
            name: "disturbance.svg",
            caption: "Disturbance φ(t) at every input (our chirp; the paper's Fig. 4 is missing)"
                .into(),
            x_label: "t [s]",
            columns: 1,
            panels: vec![Panel {
                title: "φ".into(),
                y_label: format!("φ [{unit}]"),
                series: vec![self.series("φ", &phi, Kind::Measured)],
            }],
        })
    }

    /// Figs. 5, 8, 11; 6, 9, 12; 7, 10 (13 for law (45)); the currents; Fig. 4.
    fn figures(&self) -> anyhow::Result<Vec<Figure>> {
        let laws = self.cfg.laws_name();
        let mode = &self.mode;
        let mut out = vec![
            self.angles_figure()?,
            Figure {
                name: "errors.svg",
                caption: format!(
                    "Tracking errors, {laws} ({mode}): the whole run, and from {:.1} s on a scale of its own",
                    zoom_from_s(self.cfg)
                ),
                x_label: "t [s]",
                columns: 2,
                panels: self.error_panels()?,
            },
            self.inputs_figure()?,
        ];
        if self.cfg.voltage_input() {
            out.push(Figure {
                name: "currents.svg",
                caption: format!("Armature currents, {laws} ({mode})"),
                x_label: "t [s]",
                columns: 1,
                panels: self.per_joint("I_a [A]", |j| {
                    Ok(vec![self.column(
                        "I_a",
                        Kind::Measured,
                        &format!("ia{j}_a"),
                    )?])
                })?,
            });
        }
        out.extend(self.disturbance_figure());
        Ok(out)
    }
}

/// Draws every figure of the run in `dir` into `dir/figures/`; returns the SVG files
/// (each has its PNG beside it).
pub fn plot_run(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let cfg = RunConfig::load(&dir.join("config.json")).map_err(anyhow::Error::from)?;
    let trace = Columns::read(&dir.join("trace.csv"))?;
    if trace.is_empty() {
        bail!(
            "{}: no periods recorded, nothing to draw",
            dir.join("trace.csv").display()
        );
    }
    let swapped_to = swap_records(dir, cfg.rate_hz as f64);
    let swaps: Vec<f64> = swapped_to.iter().map(|s| s.1).collect();
    let source = Source {
        cfg: &cfg,
        trace: &trace,
        t: trace.need("t_s")?,
        swapped_to: &swapped_to,
        mode: mode_words(&cfg, dir),
    };
    let mut figures = source.figures()?;
    let mode = &source.mode;
    if let Some(panels) = period_panels(dir, &swaps)? {
        figures.push(Figure {
            name: "period.svg",
            caption: format!("The plant's period over time ({mode}): every period, swaps marked"),
            x_label: "t [s]",
            panels,
            columns: 1,
        });
    }
    let out = dir.join("figures");
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut written = Vec::new();
    if let Some(hops) = latency_curves(dir)? {
        let path = out.join("latency.svg");
        plot_latency(
            &path,
            &format!("Latency of each hop of the loop, by percentile ({mode})"),
            &hops,
        )
        .with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    if let Some(rows) = miss_rows(dir, &cfg)? {
        let path = out.join("misses.svg");
        let caption = format!(
            "Deadline misses ({mode}): a mark per missed period, a row per cause (swaps dashed)"
        );
        plot_misses(&path, &caption, &rows, &swaps, cfg.duration_s)
            .with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    for f in figures {
        let path = out.join(f.name);
        draw(&path, &f.caption, f.x_label, &f.panels, f.columns)
            .with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

/// Each hop of `latency.json` by percentile (realtime runs): (nines, µs) per hop that
/// recorded anything.
fn latency_curves(dir: &Path) -> anyhow::Result<Option<Vec<HopCurve>>> {
    let Ok(text) = std::fs::read_to_string(dir.join("latency.json")) else {
        return Ok(None);
    };
    let hops: Vec<serde_json::Value> = serde_json::from_str(&text).context("latency.json")?;
    let curves: Vec<HopCurve> = hops
        .iter()
        .filter(|h| h["count"].as_u64().unwrap_or(0) > 0)
        .map(|h| {
            let points = PERCENTILES
                .iter()
                .filter_map(|(k, x, _)| h[*k].as_f64().map(|v| (*x, v.max(0.01))))
                .collect();
            (h["hop"].as_str().unwrap_or("?").to_string(), points)
        })
        .collect();
    Ok((!curves.is_empty()).then_some(curves))
}

/// From `periods.csv` (realtime): the plant's period, and its wake-up lateness with the
/// loop's latency, over time.
fn period_panels(dir: &Path, swaps: &[f64]) -> anyhow::Result<Option<Vec<Panel>>> {
    let path = dir.join("periods.csv");
    if !path.exists() {
        return Ok(None);
    }
    let c = Columns::read(&path)?;
    let t = c.need("t_s")?;
    let line = |name: &str, col: &str| -> anyhow::Result<Series> {
        Ok(curve(name, t, c.need(col)?, Kind::Measured))
    };
    Ok(Some(vec![
        Panel {
            title: "plant period (wake-up to wake-up)".into(),
            y_label: "period [µs]".into(),
            series: with_swaps(vec![line("period", "period_us")?], swaps),
        },
        Panel {
            title: "wake-up lateness and loop (state published → plant command)".into(),
            y_label: "[µs]".into(),
            series: with_swaps(
                vec![
                    line("wake-up lateness", "wake_late_us")?,
                    line("loop", "loop_us")?,
                ],
                swaps,
            ),
        },
    ]))
}

/// Missed periods (from `misses.csv`) at their time [s], by cause.
fn miss_rows(dir: &Path, cfg: &RunConfig) -> anyhow::Result<Option<Vec<MissRow>>> {
    let path = dir.join("misses.csv");
    if !path.exists() {
        return Ok(None);
    }
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let missed = ipc_types::run_files::read_misses_csv(&text)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let mut by_cause: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (period, cause) in missed {
        by_cause
            .entry(cause)
            .or_default()
            .push(period as f64 / cfg.rate_hz as f64);
    }
    Ok(Some(by_cause.into_iter().collect()))
}

/// `comparison-chirp.svg` in `out`: the tracking error of each `case` directory (a law
/// under the same chirp), one panel per joint.
pub fn plot_comparison(out: &Path, cases: &[(String, PathBuf)]) -> anyhow::Result<PathBuf> {
    let traces: Vec<(String, Columns)> = cases
        .iter()
        .map(|(name, dir)| Ok((name.clone(), Columns::read(&dir.join("trace.csv"))?)))
        .collect::<anyhow::Result<_>>()?;
    let joints = (0..)
        .take_while(|j| {
            traces
                .iter()
                .all(|(_, c)| c.get(&format!("e{j}_rad")).is_some())
        })
        .count();
    let mut panels = Vec::new();
    for j in 0..joints {
        let mut series = Vec::new();
        for (name, c) in &traces {
            series.push(curve(
                name,
                c.need("t_s")?,
                c.need(&format!("e{j}_rad"))?,
                Kind::Measured,
            ));
        }
        panels.push(Panel {
            title: format!("joint {j}"),
            y_label: "e [rad]".into(),
            series,
        });
    }
    let path = out.join("comparison-chirp.svg");
    draw(
        &path,
        "Tracking error under the same chirp: laws (24), (33), (45)",
        "t [s]",
        &panels,
        1,
    )?;
    Ok(path)
}

/// `replay.svg`/`.png` in `out`: a joint's recorded and replayed commands over time,
/// and their difference.
pub fn plot_replay(
    out: &Path,
    joint: usize,
    what: &str,
    unit: &str,
    t_s: &[f64],
    recorded: &[f64],
    replayed: &[f64],
) -> anyhow::Result<PathBuf> {
    let diff: Vec<f64> = recorded.iter().zip(replayed).map(|(a, b)| b - a).collect();
    let panels = [
        Panel {
            title: format!("joint {joint}: commands, recorded and replayed ({what})"),
            y_label: format!("command [{unit}]"),
            series: vec![
                curve("recorded", t_s, recorded, Kind::Measured),
                curve("replayed", t_s, replayed, Kind::Reference),
            ],
        },
        Panel {
            title: "replayed − recorded".into(),
            y_label: format!("difference [{unit}]"),
            series: vec![curve("difference", t_s, &diff, Kind::Measured)],
        },
    ];
    let path = out.join("replay.svg");
    draw(&path, "Replay against the recording", "t [s]", &panels, 1)?;
    Ok(path)
}

#[cfg(test)]
mod tests;
