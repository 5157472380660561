use super::*;

#[test]
fn swap_specs_parse_with_units_and_refuse_nonsense() {
    let s = parse_swap("8s:0:pbvc2").unwrap();
    assert_eq!((s.at_s, s.joint, s.law), (8.0, 0, LawKind::Pbvc2.into()));
    assert_eq!(parse_swap("250ms:1:pbvc1").unwrap().at_s, 0.25);
    assert_eq!(parse_swap("3:1:pbvc1").unwrap().at_s, 3.0);
    assert!(parse_swap("3:1:torque").unwrap_err().contains("per-joint"));
    assert!(parse_swap("3:x:pbvc1").is_err());
    assert!(parse_swap("3:1").is_err());
}

mod properties {
    //! Whatever flags a user types, parsing and validation never panic, and a
    //! configuration that passes is bounded: the run fits in memory and time, every
    //! limit trips, every swap names a joint within the run.
    use super::*;
    use clap::Parser;
    use edrm_config::config::{MAX_PERIODS, MAX_WATCHDOG_PERIODS};
    use proptest::prelude::*;

    #[derive(Parser)]
    struct Flags {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        stack: StackArgs,
    }

    const FLAGS: &[&str] = &[
        "--rate-hz",
        "--duration",
        "--v-max",
        "--substeps",
        "--joints",
        "--rms-from",
        "--rms-to",
        "--miss-limit",
        "--max-miss-fraction",
        "--hold-periods",
        "--damping",
        "--swap",
        "--swap-bump-v",
        "--chirp-amplitude",
        "--chirp-f0",
        "--chirp-f1",
        "--spin-budget-us",
        "--timer-slack-ns",
        "--controller-cpu-quota",
        "--run-id",
        "--scenario",
        "--law",
        "--disturbance",
        "--fallback",
        "--wake",
        "--mode",
    ];

    fn value() -> impl Strategy<Value = String> {
        prop_oneof![
            any::<f64>().prop_map(|v| v.to_string()),
            any::<i64>().prop_map(|v| v.to_string()),
            (0u32..2_000_000).prop_map(|v| v.to_string()),
            (0.0f64..100.0).prop_map(|v| v.to_string()),
            Just("nan".to_string()),
            Just("inf".to_string()),
            Just("1e300".to_string()),
            Just("".to_string()),
            "[a-z0-9:._-]{0,40}",
            (
                0.0f64..40.0,
                0usize..4,
                prop_oneof![Just("pbvc1"), Just("pbvc2"), Just("torque")]
            )
                .prop_map(|(t, j, l)| format!("{t}s:{j}:{l}")),
            prop_oneof![
                Just("chirp"),
                Just("regulation"),
                Just("pbvc2"),
                Just("torque"),
                Just("lockstep"),
                Just("damping")
            ]
            .prop_map(str::to_string),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(supervision::fuzz_cases(256)))]
        #[test]
        fn any_flags_are_refused_or_give_a_bounded_configuration(
            flags in proptest::collection::vec((proptest::sample::select(FLAGS), value()), 0..8)
        ) {
            let mut argv = vec!["supervisor".to_string(), "--run-id".into(), "fuzz".into()];
            for (f, v) in &flags {
                argv.push(format!("{f}={v}"));
            }
            let Ok(parsed) = Flags::try_parse_from(&argv) else { return Ok(()) };
            let Ok(mut cfg) = parsed.run.to_config(&Given::all()) else { return Ok(()) };
            parsed.stack.apply(&mut cfg, &Given::all());
            let Ok(valid) = validate(cfg) else { return Ok(()) };
            prop_assert!((1..=MAX_PERIODS).contains(&valid.periods()), "{argv:?}");
            prop_assert!(valid.duration_s.is_finite() && valid.v_max_v.is_finite() && valid.v_max_v > 0.0);
            prop_assert!(valid.rate_hz > 0 && 1_000_000_000 % valid.rate_hz == 0);
            prop_assert!(valid.miss_limit_periods() <= MAX_WATCHDOG_PERIODS);
            prop_assert!(valid.hold_periods() <= MAX_WATCHDOG_PERIODS);
            prop_assert!(valid.rms_window_s.iter().all(|t| t.is_finite()));
            for s in &valid.swaps {
                prop_assert!(s.joint < valid.joints() && s.at_s >= 0.0 && s.at_s <= valid.duration_s, "{argv:?}");
            }
            if let Some(b) = valid.failover.swap_bump_v {
                prop_assert!(b.is_finite() && b > 0.0);
            }
        }
    }
}
