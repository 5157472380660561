//! The controller executable refuses what it cannot run, saying why. (These tests also
//! make `cargo test --workspace` build the `controller` executable the stack tests
//! launch.)

use std::process::Command;

#[test]
fn joint_outside_the_arm_is_refused() {
    let dir = std::env::temp_dir().join(format!("edrm-controller-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = edrm_config::config::RunConfig::paper(
        edrm_config::config::Scenario::Tracking,
        edrm_config::config::LawKind::Pbvc1,
    );
    let path = dir.join("config.json");
    std::fs::write(&path, serde_json::to_string(&cfg).unwrap()).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_controller"))
        .arg("--config")
        .arg(&path)
        .args(["--joint", "5", "--instance-id", "1"])
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--joint 5 is out of range: the arm has 2 joints"),
        "{err}"
    );
}
