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
    fails_with(&["simulate", "--rate-hz", "3000"], "rate-hz = 3000");
}

#[test]
fn rms_window_beyond_the_run_is_refused_with_the_flag_to_change() {
    fails_with(&["run", "--duration", "3"], "--rms-from");
}

#[test]
fn nonpositive_voltage_limit_is_refused() {
    fails_with(&["simulate", "--v-max", "0"], "v-max = 0");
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
