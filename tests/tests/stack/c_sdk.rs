//! Controllers in C (the C SDK, `csdk/include/edrm.h`): `examples/c/pbvc1.c` compiled
//! by the system's C compiler against the workspace's `libedrm.a`, run in lockstep on a
//! joint, replayed against a Rust recording, swapped in from a warm spare; a law whose
//! table is broken refused with the reason (issue 38).

use super::*;
use std::path::PathBuf;

fn pbvc1_c() -> PathBuf {
    c_law_bin(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/c/pbvc1.c"
    )))
}

#[test]
fn the_c_law_24_gives_the_rust_trace_replays_a_rust_recording_and_swaps_from_a_spare() {
    let exe = pbvc1_c();
    let exec = format!("joints[0].exec={:?}", exe.to_str().unwrap());
    // 3 s of lockstep: enough periods for the adaptive estimate to matter (δ̂₁ grows
    // from 0), short enough for a quick run.
    let rust = StackRun::new("c-rust").lockstep().duration(3.0);
    let file = rust.path("run.mcap");
    let rust = rust.args(&["--record", file.to_str().unwrap()]);
    assert_ok(&rust.output());
    // Joint 0 in C: the same arithmetic in the same order, so the same bytes.
    let c = StackRun::new("c-joint")
        .lockstep()
        .duration(3.0)
        .args(&["--set", &exec]);
    assert_ok(&c.output());
    assert_eq!(
        c.trace(),
        rust.trace(),
        "the C law's trace is not the Rust law's"
    );
    let ctl = c.controller(1);
    assert_eq!(ctl.u64("answered"), 3000);
    // Replayed against the Rust recording: no difference at all.
    let out_dir = c.path("replay");
    let exe_s = exe.to_str().unwrap();
    let (_, j) = replay(&file, 0, &["--exec", exe_s, "--tolerance", "0"], &out_dir);
    assert_eq!(j.u64("comparison.compared"), 3000);
    assert!(
        j.f64("comparison.max_abs_diff") <= 1e-9,
        "{}",
        j.get("comparison")
    );
    // Joint 1 starts in C, so the run keeps a warm spare of it; joint 0's scripted
    // swap to it at 1 s takes that spare, and imports the Rust law's state (the same
    // law): the trace stays within 1e-12 rad of the all-Rust one.
    let exec1 = format!("joints[1].exec={:?}", exe.to_str().unwrap());
    let swaps = format!(
        "swaps=[{{at_s=1.0, joint=0, law=\"pbvc1\", exec={:?}}}]",
        exe.to_str().unwrap()
    );
    let sw = StackRun::new("c-swap")
        .lockstep()
        .duration(3.0)
        .args(&["--set", &exec1, "--set", &swaps]);
    assert_ok(&sw.output());
    let counters = json(&sw.path("counters.json"));
    let done = counters["roles"]["swaps"].as_array().unwrap();
    assert_eq!(done.len(), 1, "{done:?}");
    assert_eq!(done[0]["from_spare"], true, "{done:?}");
    let took = Json::read(&sw.path(&format!(
        "controller.{}.json",
        done[0]["to_instance"].as_u64().unwrap()
    )));
    assert!(took.u64("imported") > 0);
    let q = |t: &str| -> Vec<f64> {
        let mut lines = t.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let cols: Vec<usize> = (0..head.len())
            .filter(|&i| head[i].starts_with('q'))
            .collect();
        lines
            .flat_map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                cols.iter()
                    .map(|&i| f[i].parse::<f64>().unwrap())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let (a, b) = (q(&sw.trace()), q(&rust.trace()));
    assert_eq!(a.len(), b.len());
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-12, "swapped trace differs by {worst} rad");
}

#[test]
fn a_c_law_whose_table_is_broken_is_refused_with_the_reason_and_moves_nothing() {
    let dir = scratch("c-broken");
    let src = dir.join("broken.c");
    std::fs::write(
        &src,
        r#"#include "edrm.h"
static void *create(const edrm_setup *s) { (void)s; return (void *)1; }
static const edrm_law LAW = {.name = "broken", .equation = "none", .create = create};
int main(void) { return edrm_run(&LAW); }
"#,
    )
    .unwrap();
    let exe = c_law_bin(&src);
    let out = Command::new(&exe).arg("--describe").output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("edrm_run: broken: step is NULL"),
        "{}",
        stderr(&out)
    );
    // Named as a joint's executable: refused before anything starts, with its reason.
    let d = dir.join("run");
    let exec = format!("joints[0].exec={:?}", exe.to_str().unwrap());
    refused(
        &[
            "run",
            "--mode",
            "lockstep",
            "--out",
            d.to_str().unwrap(),
            "--set",
            "joints[0].law=\"broken\"",
            "--set",
            &exec,
        ],
        "step is NULL",
        Some(&d),
    );
}
