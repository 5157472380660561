//! What a run leaves behind: the per-period trace, the metrics of equation (44), and the
//! files they are written to. Rows are stored in a buffer reserved before the loop starts,
//! so recording allocates nothing while the loop runs.

use edrm_config::config::RunConfig;
use edrm_config::MAX_JOINTS;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// One control period as the plant saw it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Row {
    /// Sample time [s]
    pub t_s: f64,
    /// Desired position per joint [rad]
    pub qd_rad: [f64; MAX_JOINTS],
    /// Position per joint [rad]
    pub q_rad: [f64; MAX_JOINTS],
    /// Command per joint as the controller sent it [V] or [N·m]
    pub cmd: [f64; MAX_JOINTS],
    /// Command per joint as applied over the period, after limits [V] or [N·m]
    pub applied: [f64; MAX_JOINTS],
    /// Armature current per joint at the sample [A]
    pub ia_a: [f64; MAX_JOINTS],
}

/// The trace of a run.
#[derive(Debug, Clone)]
pub struct Trace {
    /// Number of joints
    pub joints: usize,
    /// True when the plant input is voltage (false: torque)
    pub voltage: bool,
    /// One row per period, in order
    pub rows: Vec<Row>,
}

/// The figures of a run (equation (44) and the counters).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Plant input unit: "V" (voltage laws) or "N·m" (torque law)
    pub input_unit: &'static str,
    /// Window of the RMS figures [s] (the configured window clipped to the run)
    pub rms_window_s: [f64; 2],
    /// RMS of e per joint over the window, equation (44) [rad]
    pub rms_error_rad: Vec<f64>,
    /// RMS of the applied input per joint over the window, without the disturbance,
    /// equation (44) [V] (torque law: [N·m])
    pub rms_voltage_v: Vec<f64>,
    /// Largest |e| per joint over the whole run [rad]
    pub max_abs_error_rad: Vec<f64>,
    /// Largest |applied input| per joint over the whole run [V] (torque law: [N·m])
    pub max_abs_voltage_v: Vec<f64>,
    /// Samples clamped by the supervisor's limit, per joint
    pub clamped_samples: Vec<u64>,
    /// Number of periods recorded
    pub periods: u64,
}

impl Trace {
    /// An empty trace with room for every period of the run.
    pub fn for_run(cfg: &RunConfig) -> Self {
        Trace {
            joints: cfg.joints(),
            voltage: cfg.voltage_input(),
            rows: Vec::with_capacity(cfg.periods() as usize),
        }
    }

    /// Appends a row; never reallocates within the reserved capacity.
    pub fn push(&mut self, row: Row) {
        debug_assert!(
            self.rows.len() < self.rows.capacity(),
            "trace capacity exceeded"
        );
        self.rows.push(row);
    }

    /// The CSV text: a header, then one line per period. Numbers use Rust's shortest
    /// round-trip formatting, so equal runs give byte-identical files.
    pub fn to_csv(&self) -> String {
        let mut s = String::with_capacity(self.rows.len() * 40 * (self.joints + 1));
        s.push_str(&csv_header(self.joints, self.voltage));
        for r in &self.rows {
            push_csv_row(&mut s, r, self.joints);
        }
        s
    }

    /// Equation (44) per joint over the window, plus maxima and the clamp counts.
    pub fn metrics(&self, cfg: &RunConfig, clamped: &[u64]) -> Metrics {
        let n = self.joints;
        let [from, to] = cfg.rms_window_s;
        let to = to.min(cfg.duration_s);
        let mut sum_e2 = vec![0.0; n];
        let mut sum_v2 = vec![0.0; n];
        let mut max_e = vec![0.0f64; n];
        let mut max_v = vec![0.0f64; n];
        let mut count = 0u64;
        for r in &self.rows {
            let inside = r.t_s >= from && r.t_s < to;
            count += inside as u64;
            for j in 0..n {
                let e = r.q_rad[j] - r.qd_rad[j];
                max_e[j] = max_e[j].max(e.abs());
                max_v[j] = max_v[j].max(r.applied[j].abs());
                if inside {
                    sum_e2[j] += e * e;
                    sum_v2[j] += r.applied[j] * r.applied[j];
                }
            }
        }
        // Rectangle rule: (1/T) ∫ x² dt ≈ mean of the held samples.
        let rms = |s: &[f64]| s.iter().map(|x| (x / count.max(1) as f64).sqrt()).collect();
        Metrics {
            input_unit: if self.voltage { "V" } else { "N·m" },
            rms_window_s: [from, to],
            rms_error_rad: rms(&sum_e2),
            rms_voltage_v: rms(&sum_v2),
            max_abs_error_rad: max_e,
            max_abs_voltage_v: max_v,
            clamped_samples: clamped.to_vec(),
            periods: self.rows.len() as u64,
        }
    }
}

/// The header line of `trace.csv` (with its newline) for `joints` joints; `voltage`:
/// the plant input is a voltage (else a torque).
pub fn csv_header(joints: usize, voltage: bool) -> String {
    let (cmd, app) = if voltage {
        ("v_cmd", "v_applied")
    } else {
        ("tau_cmd", "tau_applied")
    };
    let unit = if voltage { "v" } else { "nm" };
    let mut s = String::from("t_s");
    for j in 0..joints {
        let _ = write!(
            s,
            ",qd{j}_rad,q{j}_rad,e{j}_rad,{cmd}{j}_{unit},{app}{j}_{unit},ia{j}_a"
        );
    }
    s.push('\n');
    s
}

/// Appends one `trace.csv` line (with its newline) for `row`: the one formatting of a
/// row, used by the file written at the end and by the one streamed during a run, so
/// both are byte-identical.
pub fn push_csv_row(s: &mut String, r: &Row, joints: usize) {
    let _ = write!(s, "{}", r.t_s);
    for j in 0..joints {
        let e = r.q_rad[j] - r.qd_rad[j];
        let _ = write!(
            s,
            ",{},{},{},{},{},{}",
            r.qd_rad[j], r.q_rad[j], e, r.cmd[j], r.applied[j], r.ia_a[j]
        );
    }
    s.push('\n');
}

impl Metrics {
    /// The one-line summary every run command prints: RMS (44) per joint and clamps.
    pub fn summary(&self) -> String {
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.4e}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let [from, to] = self.rms_window_s;
        let window = if self.rms_window_s == edrm_config::presets::RMS_WINDOW_S {
            String::new()
        } else {
            format!(" over {from}–{to} s (not the paper's 5–15 s)")
        };
        format!(
            "RMS e [rad]{window} = {}; RMS input [{}] = {}; clamped samples = {:?}",
            list(&self.rms_error_rad),
            self.input_unit,
            list(&self.rms_voltage_v),
            self.clamped_samples
        )
    }
}

/// The last non-empty line of a child's log, read from its last 64 KiB at most (a log
/// may be large); none if there is no such line or the file cannot be read.
pub fn last_line(path: &Path) -> Option<String> {
    use std::io::{Read as _, Seek as _};
    const TAIL_BYTES: u64 = 64 * 1024;
    let mut f = std::fs::File::open(path).ok()?;
    let len = f.metadata().ok()?.len();
    f.seek(std::io::SeekFrom::Start(len.saturating_sub(TAIL_BYTES)))
        .ok()?;
    let mut bytes = Vec::new();
    f.read_to_end(&mut bytes).ok()?;
    String::from_utf8_lossy(&bytes)
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .map(str::to_string)
}

/// Writes `bytes` to `path` whole or not at all: into a temporary file beside it, then
/// renamed over it, so a reader that finds the file (a test, a tool, `supervisor
/// status` of another run) never reads half of it, even if the writer dies meanwhile.
pub fn write_whole(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    std::fs::write(&tmp, bytes)
        .and_then(|_| std::fs::rename(&tmp, path))
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp);
        })
}

/// Pretty JSON of plain data, newline-terminated.
pub fn to_json<T: Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).expect("plain data serialises") + "\n"
}

/// Writes the run's configuration into `dir`: `config.json`, the file every child reads,
/// and `config.toml`, the same as a stack file (`--config DIR/config.toml` reproduces
/// the run). Returns the path of `config.json`.
pub fn write_config(dir: &Path, cfg: &RunConfig) -> std::io::Result<std::path::PathBuf> {
    let json = dir.join("config.json");
    std::fs::write(&json, to_json(cfg))?;
    let toml = crate::stackfile::to_toml(cfg).map_err(std::io::Error::other)?;
    let head = "# The effective configuration of this run, as a stack file:\n# `supervisor run --config THIS_FILE` (or simulate) runs it again.\n\n";
    std::fs::write(dir.join("config.toml"), format!("{head}{toml}"))?;
    Ok(json)
}

/// Writes `trace.csv`, `metrics.json`, `config.json` and `config.toml` into `dir`
/// (created if needed), plus each `extra` (file name, JSON value).
pub fn write_run(
    dir: &Path,
    cfg: &RunConfig,
    trace: &Trace,
    metrics: &Metrics,
    extra: &[(&str, serde_json::Value)],
) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join("trace.csv"), trace.to_csv())?;
    std::fs::write(dir.join("metrics.json"), to_json(metrics))?;
    write_config(dir, cfg)?;
    for (name, v) in extra {
        std::fs::write(dir.join(name), to_json(v))?;
    }
    Ok(())
}
