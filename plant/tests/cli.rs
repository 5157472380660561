//! The plant executable refuses what it cannot run, saying why. (These tests also make
//! `cargo test --workspace` build the `plant` executable the stack tests launch.)

use std::process::Command;

#[test]
fn missing_config_is_reported_with_its_path() {
    let o = Command::new(env!("CARGO_BIN_EXE_plant"))
        .args(["--config", "/nonexistent/edrm-config.json"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("cannot load the run configuration /nonexistent/edrm-config.json"),
        "{err}"
    );
}

#[test]
fn invalid_config_is_refused_by_the_shared_validation() {
    let dir = std::env::temp_dir().join(format!("edrm-plant-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut cfg = edrm_config::config::RunConfig::paper(
        edrm_config::config::Scenario::Tracking,
        edrm_config::config::LawKind::Pbvc1,
    );
    cfg.rate_hz = 3000;
    let path = dir.join("config.json");
    std::fs::write(&path, serde_json::to_string(&cfg).unwrap()).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_plant"))
        .arg("--config")
        .arg(&path)
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("rate_hz = 3000"));
}
