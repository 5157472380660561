//! The command line: bad input is refused with advice, never silently adjusted.

use tests::*;

fn fails_with(args: &[&str], needle: &str) {
    let o = supervisor(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(
        err.contains(needle),
        "{args:?}: expected {needle:?} in\n{err}"
    );
}

#[test]
fn chirp_flags_without_a_chirp_are_refused() {
    fails_with(&["simulate", "--chirp-f0", "1"], "add --disturbance chirp");
}

#[test]
fn rate_whose_period_is_not_whole_nanoseconds_is_refused() {
    fails_with(
        &["simulate", "--rate-hz", "3000"],
        "rate_hz (--rate-hz) = 3000",
    );
}

#[test]
fn a_short_run_measures_rms_over_what_it_has_and_a_typed_window_beyond_it_is_refused() {
    let dir = scratch("short");
    let o = supervisor(&[
        "simulate",
        "--duration",
        "3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_ok(&o);
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(
        said.contains("over 0–3 s (not the paper's 5–15 s)"),
        "{said}"
    );
    let m = json(&dir.join("metrics.json"));
    assert_eq!(m["rms_window_s"], serde_json::json!([0.0, 3.0]));
    fails_with(&["run", "--duration", "3", "--rms-from", "5"], "--rms-from");
}

#[test]
fn nonpositive_voltage_limit_is_refused() {
    fails_with(&["simulate", "--v-max", "0"], "v_max_v (--v-max) = 0");
}

#[test]
fn help_explains_the_laws_and_the_modes() {
    let o = supervisor(&["run", "--help"]);
    assert_ok(&o);
    let help = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "(24)/(25)",
        "(33)/(34)",
        "(45)",
        "lockstep",
        "realtime",
        "--v-max",
    ] {
        assert!(help.contains(needle), "missing {needle:?} in\n{help}");
    }
}

/// The repository's `examples/` directory.
fn examples() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples")
}

#[test]
fn a_stack_file_with_each_kind_of_error_is_refused_naming_the_field() {
    let dir = scratch("badfiles");
    for (text, says) in [
        // A bad type
        (
            "[[joints]]\ngains.pbvc1.k = \"high\"\n",
            "joints[0].gains.pbvc1.k: invalid type: string \"high\", expected f64",
        ),
        // An unknown key, also deep in a joint
        ("rate = 1000\n", "unknown field `rate`, expected one of"),
        (
            "[[joints]]\n[[joints]]\nmotor.resistance = 2.0\n",
            "joints[1].motor.resistance: unknown field `resistance`",
        ),
        // A value that breaks validation, with what the paper uses
        (
            "[[joints]]\n[[joints]]\ngains.pbvc1.k = -3\n",
            "joints[1].gains.pbvc1.k = -3 is invalid: it must be a finite number greater than 0; the default run uses 150.0",
        ),
        // Gains that break the paper's stability condition (Remark 2)
        (
            "law = \"pbvc2\"\n[[joints]]\ngains.pbvc2 = { k1 = 1.0, k2 = 1.0, k3 = 2.0, k = 0.5, psi = 0.001 }\n[[joints]]\n",
            "joints[0]: law (33)",
        ),
        // Laws that cannot be mixed
        (
            "[[joints]]\nlaw = \"torque\"\n[[joints]]\n",
            "joints[1].law = pbvc1 is invalid",
        ),
        // Not TOML at all
        ("rate_hz = [1\n", "not a valid TOML file"),
    ] {
        let file = dir.join("stack.toml");
        std::fs::write(&file, text).unwrap();
        for verb in ["simulate", "run"] {
            let out = dir.join(verb);
            let o = supervisor(&[
                verb,
                "--config",
                file.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ]);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{verb} {text:?}: {err}");
            assert!(err.contains(says), "{verb} {text:?}: expected {says:?} in\n{err}");
            assert!(!out.join("trace.csv").exists(), "{verb} {text:?} ran");
        }
    }
}

#[test]
fn every_example_loads_prints_and_runs_briefly() {
    let files: Vec<std::path::PathBuf> = std::fs::read_dir(examples())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    assert!(files.len() >= 10, "{} examples", files.len());
    // Two at a time (each a CPU-bound `simulate`; this machine has two cores): 3.3 s
    // instead of 6.5 s.
    std::thread::scope(|s| {
        for half in files.chunks(files.len().div_ceil(2)) {
            s.spawn(move || half.iter().for_each(|p| example_loads_prints_and_runs(p)));
        }
    });
}

/// One example: `config --print` shows it, a 9-s `simulate` runs it, and the printed
/// configuration gives the same trace.
fn example_loads_prints_and_runs(path: &std::path::Path) {
    let name = path.file_stem().unwrap().to_string_lossy().into_owned();
    let printed = supervisor(&["config", "--print", "--config", path.to_str().unwrap()]);
    assert_ok(&printed);
    let text = String::from_utf8_lossy(&printed.stdout);
    assert!(
        text.contains("[[joints]]") && text.contains("rate_hz = "),
        "{name}: {text}"
    );
    let dir = scratch(&format!("example-{name}"));
    let o = supervisor(&[
        "simulate",
        "--config",
        path.to_str().unwrap(),
        "--duration",
        "9",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_ok(&o);
    let m = json(&dir.join("metrics.json"));
    assert_eq!(m["periods"], 9000, "{name}");
    // The printed configuration runs the same experiment: its trace is the file's.
    let again = scratch(&format!("example-{name}-printed"));
    let printed_file = again.join("stack.toml");
    std::fs::create_dir_all(&again).unwrap();
    std::fs::write(&printed_file, text.as_bytes()).unwrap();
    assert_ok(&supervisor(&[
        "simulate",
        "--config",
        printed_file.to_str().unwrap(),
        "--duration",
        "9",
        "--out",
        again.join("run").to_str().unwrap(),
    ]));
    assert!(
        std::fs::read(dir.join("trace.csv")).unwrap()
            == std::fs::read(again.join("run/trace.csv")).unwrap(),
        "{name}: the printed configuration differs"
    );
}

#[test]
fn a_run_draws_the_papers_figures_with_every_series_whole() {
    let dir = scratch("figures");
    let o = supervisor(&[
        "simulate",
        "--disturbance",
        "chirp",
        "--plot",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_ok(&o);
    // 15 000 periods drawn from every 5th: 3 000 points per measured series, one
    // polyline each; a reference is drawn dashed over them (issue 41), a polyline per
    // dash of a few points each.
    let polylines = |name: &str| svg_polylines(&dir.join("figures").join(name));
    // The error figure (issue 41): per joint the whole run beside e from 5 s (the RMS
    // window's start) on a scale of its own, 10 000 periods from every 4th: 2 500
    // points; two panels a row, 1 400 px wide.
    for (name, long_lines, dashed, width) in [
        ("angles.svg", vec![3000; 2], true, 1000), // q per joint, and q_d dashed over it
        ("errors.svg", vec![3000, 2500, 3000, 2500], false, 1400), // e, and e from 5 s
        ("inputs.svg", vec![3000; 2], true, 1000), // applied per joint, commanded dashed
        ("currents.svg", vec![3000; 2], false, 1000), // I_a per joint
        ("disturbance.svg", vec![3000], false, 1000), // φ
    ] {
        let lines = polylines(name);
        let long: Vec<usize> = lines.iter().copied().filter(|&n| n > 100).collect();
        assert_eq!(long, long_lines, "{name}");
        // A reference's dashes (q_d's, the commanded input's; 7-px dashes, 5-px
        // gaps: dozens along each joint's 15 s) of a few points each: drawn whole, not
        // one polyline cut short.
        let dashes = lines.iter().filter(|&&n| (4..=100).contains(&n)).count();
        assert_eq!(dashes >= 2 * 50, dashed, "{name}: {dashes} dashes");
        // The same figure as a PNG: the signature, then IHDR with the width (1000 px).
        let png = std::fs::read(dir.join("figures").join(name).with_extension("png")).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{name}");
        assert_eq!(&png[12..16], b"IHDR", "{name}");
        assert_eq!(
            u32::from_be_bytes(png[16..20].try_into().unwrap()),
            width,
            "{name}"
        );
    }
    // `plot` draws the same from the files alone.
    let again = supervisor(&["plot", dir.to_str().unwrap()]);
    assert_ok(&again);
    assert!(String::from_utf8_lossy(&again.stdout).contains("drew 5 figures"));
    // A directory without a run is refused, saying why.
    let o = supervisor(&["plot", scratch("noplot").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("config.json"));
}

/// The pure cores — the configuration, the wire, the arm, the laws, the plant's
/// numerics and the supervisor's decisions — build without iceoryx2, libc or the
/// stack's OS layer (`cargo tree`, as each builds alone; the plant without its process,
/// its feature `process`).
#[test]
fn the_pure_cores_link_no_ipc_and_no_os() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let cores: [(&str, &[&str]); 6] = [
        ("edrm-config", &[]),
        ("wire", &[]),
        ("model", &[]),
        ("laws", &[]),
        ("supervision", &[]),
        ("plant", &["--no-default-features"]),
    ];
    for (krate, flags) in cores {
        let o = std::process::Command::new(&cargo)
            .args(["tree", "--offline", "-e", "normal", "--prefix", "none"])
            .args(["-p", krate])
            .args(flags)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap();
        let tree = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success() && tree.starts_with(krate),
            "{krate}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        for banned in [
            "iceoryx2",
            "libc ",
            "ipc-types",
            "edrm-os",
            "nix ",
            "rustix ",
        ] {
            assert!(
                !tree.lines().any(|l| l.starts_with(banned)),
                "{krate} links {banned}:\n{tree}"
            );
        }
    }
}
