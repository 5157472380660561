use super::*;

#[test]
fn a_reference_within_a_milliradian_of_the_measurement_is_still_drawn_over_it() {
    // Issue 41: q_d under the thick q was hidden wherever they agreed. A 15-s
    // run whose reference and measurement differ by 1e-3 rad, drawn as the angle
    // figure draws them; both colours must show along the run.
    crate::fonts().unwrap();
    let t: Vec<f64> = (0..15_000).map(|k| k as f64 * 1e-3).collect();
    let q: Vec<f64> = t.iter().map(|t| (0.5 * t).sin()).collect();
    let qd: Vec<f64> = q.iter().map(|q| q + 1e-3).collect();
    let panel = Panel {
        title: "joint 0".into(),
        y_label: "angle [rad]".into(),
        series: vec![
            curve("q_d (reference)", &t, &qd, Kind::Reference),
            curve("q", &t, &q, Kind::Measured),
        ],
    };
    let (w, h) = (1000u32, 320u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    draw_on(
        BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area(),
        "angles",
        "t [s]",
        std::slice::from_ref(&panel),
        1,
    )
    .unwrap();
    let count = |c: RGBColor| buf.chunks(3).filter(|p| p == &[c.0, c.1, c.2]).count();
    let (reference, measured) = (count(REFERENCE), count(MEASURED[0]));
    // The plot is about 900 px wide and the curve a little longer: each colour must
    // cover a good part of that length (a hidden one counts only its legend's 20 px).
    assert!(reference > 600, "the reference shows in {reference} px");
    assert!(measured > 300, "the measured angle shows in {measured} px");
}

#[test]
fn the_error_figure_shows_the_steady_state_error_on_a_scale_of_its_own() {
    // Issue 41: a 0.2 rad start set the error plot's scale, and the 1e-3 rad
    // steady-state error could not be seen. A 15-s trace whose error decays from
    // 0.2 rad to a 1e-3 rad oscillation: the zoomed panel starts at the RMS
    // window's 5 s and its range is that of the oscillation.
    let mut text = String::from("t_s,e0_rad,e1_rad\n");
    for k in 0..15_000 {
        let t = k as f64 * 1e-3;
        let e = 0.2 * (-2.0 * t).exp() + 1e-3 * (3.0 * t).sin();
        text.push_str(&format!("{t},{e},{}\n", -e));
    }
    let trace = Columns::parse(&text).unwrap();
    let cfg = RunConfig::paper(
        edrm_config::config::Scenario::Tracking,
        edrm_config::config::LawKind::Pbvc1,
    );
    let source = Source {
        cfg: &cfg,
        trace: &trace,
        t: trace.get("t_s").unwrap(),
        swapped_to: &[],
        mode: "realtime, 1000 Hz".into(),
    };
    let panels = source.error_panels().unwrap();
    assert_eq!(panels.len(), 4, "the whole run and the zoom, per joint");
    let span = |p: &Panel| {
        let ys = || p.series[0].points.iter().map(|q| q.1);
        (
            ys().fold(f64::INFINITY, f64::min),
            ys().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    for j in 0..2 {
        let (whole, zoom) = (&panels[2 * j], &panels[2 * j + 1]);
        let (lo, hi) = span(whole);
        assert!(hi - lo > 0.19, "joint {j}: the whole run spans {lo}..{hi}");
        let (lo, hi) = span(zoom);
        assert!(
            hi - lo < 2.1e-3 && hi - lo > 1.9e-3,
            "joint {j}: the zoom spans {lo}..{hi}"
        );
        assert!(zoom.series[0].points[0].0 >= 5.0 - 1e-9);
        assert!(zoom.title.contains("from 5.0 s"), "{}", zoom.title);
    }
}

#[test]
fn a_caption_names_a_simulated_run_apart_from_a_stacks_lockstep_or_realtime_one() {
    let dir = std::env::temp_dir().join(format!("edrm-figures-mode-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut cfg = RunConfig::paper(
        edrm_config::config::Scenario::Tracking,
        edrm_config::config::LawKind::Pbvc1,
    );
    // `simulate` writes a configuration in the CLI's default (realtime) mode, and
    // no counters.
    cfg.mode = ClockMode::Realtime;
    assert_eq!(
        mode_words(&cfg, &dir),
        "simulated in one process, 1000 Hz steps"
    );
    std::fs::write(dir.join("counters.json"), "{}").unwrap();
    assert_eq!(mode_words(&cfg, &dir), "realtime, 1000 Hz");
    cfg.mode = ClockMode::Lockstep;
    assert_eq!(mode_words(&cfg, &dir), "lockstep, 1000 Hz steps");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_long_series_is_drawn_from_every_kth_sample_within_the_budget() {
    assert_eq!(stride(15_000), 5);
    assert_eq!(stride(3000), 1);
    assert_eq!(stride(3001), 2);
    let x: Vec<f64> = (0..15_000).map(f64::from).collect();
    let p = decimate(&x, &x);
    assert_eq!(p.len(), 3000);
    assert_eq!(p[1], (5.0, 5.0));
}

#[test]
fn only_a_runs_file_is_read_and_every_other_is_refused_with_its_line() {
    let c = Columns::parse("t_s,a,b\n0,1,\n0.001,NaN,2\n").unwrap();
    assert_eq!(c.len(), 2);
    assert!(c.get("b").unwrap()[0].is_nan() && c.get("a").unwrap()[1].is_nan());
    for (text, want) in [
        ("t_s,a\n0,1,9\n", "line 2 has 3 fields, the header 2"),
        ("t_s,a\n0,1\n0.001\n", "line 3 has 1 fields"),
        (
            "t_s,a\n0,one\n",
            "line 2, column a: \"one\" is not a number",
        ),
        ("t_s,a\n0,1e308\n", "line 2, column a: 1e308 is beyond"),
        (
            "t_s,a\n0.002,1\n0.001,1\n",
            "line 3: t_s = 0.001 does not increase",
        ),
        ("t_s,a\n0,1\n0,1\n", "line 3: t_s = 0 does not increase"),
        ("", "empty"),
    ] {
        let e = format!("{:#}", Columns::parse(text).err().unwrap());
        assert!(e.contains(want), "{text:?}: {e}");
    }
}
