//! The example's own test: what it tells the stack about itself. Its being here also
//! makes `cargo test --workspace` build the `custom-law` binary (cargo builds a
//! package's binaries for its integration tests), which the stack's tests swap in
//! (`tests/tests/stack/external.rs`).

use std::process::Command;

#[test]
fn describe_names_the_law_its_equation_and_its_three_gains_with_units_and_ranges() {
    let out = Command::new(env!("CARGO_BIN_EXE_custom-law"))
        .arg("--describe")
        .output()
        .expect("custom-law runs");
    assert!(out.status.success(), "{out:?}");
    let d: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(d["protocol"], 1);
    assert_eq!(d["name"], "pid-bemf");
    assert!(d["equation"].as_str().unwrap().contains("ki e"), "{d}");
    let gains: Vec<(&str, &str, f64, f64, f64)> = d["gains"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| {
            (
                g["name"].as_str().unwrap(),
                g["unit"].as_str().unwrap(),
                g["default"].as_f64().unwrap(),
                g["min"].as_f64().unwrap(),
                g["max"].as_f64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        gains,
        [
            ("kp", "V/rad", 200.0, 0.0, 1e4),
            ("kd", "V·s/rad", 5.0, 0.0, 1e3),
            ("ki", "V/(rad·s)", 500.0, 0.0, 1e5),
        ]
    );
}

#[test]
fn a_run_without_its_configuration_is_refused_with_exit_2_naming_what_is_missing() {
    let out = Command::new(env!("CARGO_BIN_EXE_custom-law"))
        .args(["--joint", "0"])
        .output()
        .expect("custom-law runs");
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--config"), "{err}");
}
