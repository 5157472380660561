//! Real arms from their URDF (issue 42): the UR5 and Panda examples run by the whole
//! stack in lockstep (a controller process per joint, laws (24), (33), (45), a swap of
//! every joint), and
//! the stack files and URDFs it refuses, each naming what is wrong.

use super::*;

fn example(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

fn ur5_example() -> String {
    example("ur5-pbvc1.toml")
}

fn ur5_urdf() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/robots/ur5.urdf")
        .canonicalize()
        .unwrap()
        .to_string_lossy()
        .into_owned()
}

/// The largest |e_j| of every joint from period `from` on.
fn worst_error_rad(trace: &str, joints: usize, from: usize) -> Vec<f64> {
    (0..joints)
        .map(|j| {
            column(trace, &format!("e{j}_rad"))[from..]
                .iter()
                .fold(0.0, |m: f64, e| m.max(e.abs()))
        })
        .collect()
}

#[test]
fn the_ur5_and_the_panda_run_in_lockstep_exactly_as_in_process_under_laws_24_33_and_45() {
    // (example, law, joints, bound on every |e| after 2 s [rad]; measured 3.7 mrad for
    // the UR5 under law (24), 1.5 under (45), 7.5 for the Panda under (33)).
    for (file, law, n, bound) in [
        ("ur5-pbvc1.toml", "pbvc1", 6, 5e-3),
        ("ur5-pbvc1.toml", "torque", 6, 5e-3),
        ("panda-pbvc2.toml", "pbvc2", 7, 1e-2),
    ] {
        let config = example(file);
        let tag = format!("{}{law}", &file[..4]);
        let dir = scratch(&tag);
        let reference = simulate_trace(
            &dir.join("sim"),
            &["--config", &config, "--law", law, "--duration", "3"],
        );
        let run = StackRun::new(&tag)
            .out(dir.join("stack"))
            .lockstep()
            .args(&["--config", &config, "--law", law, "--duration", "3"]);
        assert_ok(&run.output());
        let trace = run.trace();
        assert!(
            trace.as_bytes() == reference,
            "{tag}: the stack's trace differs from the in-process run"
        );
        // One controller process per joint under the voltage laws; law (45) is
        // centralised, one process for every joint.
        let children = json(&run.path("processes.json"))["children"].clone();
        let mut controllers: Vec<String> = children
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|c| c["name"].as_str())
            .filter(|n| n.starts_with("controller-") && !n.contains("spare"))
            .map(str::to_string)
            .collect();
        controllers.sort();
        let want: Vec<String> = match law {
            "torque" => vec!["controller-all".into()],
            _ => (0..n).map(|j| format!("controller-{j}")).collect(),
        };
        assert_eq!(controllers, want, "{tag}");
        // Tracking, from the paper's 0.2 rad start (from the home, on the Panda).
        let worst = worst_error_rad(&trace, n, 2000);
        assert!(worst.iter().all(|e| *e < bound), "{tag}: {worst:?}");
        assert_no_leftovers(&run.id);
    }
}

#[test]
fn every_joint_of_the_ur5_swaps_from_pbvc1_to_pbvc2_in_one_run_each_within_its_bump_bound() {
    let swaps: Vec<String> = (0..6)
        .map(|j| format!("{}ms:{j}:pbvc2", 500 + 400 * j))
        .collect();
    let mut run =
        StackRun::new("ur5swaps")
            .lockstep()
            .args(&["--config", &ur5_example(), "--duration", "4"]);
    for s in &swaps {
        run = run.args(&["--swap", s]);
    }
    assert_ok(&run.output());
    let c = json(&run.path("counters.json"));
    let done = c["roles"]["swaps"].as_array().unwrap().clone();
    let mut joints: Vec<u64> = done.iter().map(|s| s["joint"].as_u64().unwrap()).collect();
    joints.sort_unstable();
    assert_eq!(joints, [0, 1, 2, 3, 4, 5], "{c}");
    let trace = run.trace();
    for s in &done {
        let (j, k) = (
            s["joint"].as_u64().unwrap() as usize,
            s["active_from_seq"].as_u64().unwrap() as usize,
        );
        let bound = s["bump_bound_v"].as_f64().unwrap();
        assert!(
            s["warm_up_max_bump_v"].as_f64().unwrap() <= bound,
            "joint {j}: {s}"
        );
        let v = column(&trace, &format!("v_applied{j}_v"));
        let jump = (v[k] - v[k - 1]).abs();
        assert!(
            jump <= bound,
            "joint {j}: a jump of {jump} V at the hand-over > its bound {bound} V"
        );
        assert_eq!(s["to_law"], "pbvc2", "{s}");
    }
    // Still tracking at the end, every joint on law (33).
    let worst = worst_error_rad(&trace, 6, 3500);
    assert!(worst.iter().all(|e| *e < 5e-3), "{worst:?}");
    assert_no_leftovers(&run.id);
}

/// A one-joint URDF: a link of `mass` kg and inertia diag(`inertia`) on a revolute
/// joint about y with limits `limits` [rad].
fn one_joint_urdf(mass: f64, inertia: [f64; 3], limits: (f64, f64)) -> String {
    format!(
        r#"<robot name="pendulum">
  <link name="base"/>
  <joint name="swing" type="revolute">
    <parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="{}" upper="{}" effort="100" velocity="5"/>
  </joint>
  <link name="arm">
    <inertial><mass value="{mass}"/><origin xyz="0.2 0 0" rpy="0 0 0"/>
      <inertia ixx="{}" ixy="0" ixz="0" iyy="{}" iyz="0" izz="{}"/></inertial>
  </link>
</robot>
"#,
        limits.0, limits.1, inertia[0], inertia[1], inertia[2]
    )
}

#[test]
fn a_stack_file_and_urdf_that_do_not_fit_are_refused_naming_the_joint_the_file_or_the_link() {
    let dir = scratch("urdf-refusals");
    let ur5 = ur5_urdf();
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_string_lossy().into_owned()
    };
    write(
        "pendulum.urdf",
        &one_joint_urdf(1.0, [0.01; 3], (-3.0, 3.0)),
    );
    write("narrow.urdf", &one_joint_urdf(1.0, [0.01; 3], (-0.5, 0.5)));
    write(
        "flat.urdf",
        &one_joint_urdf(1.0, [0.01, -0.01, 0.01], (-3.0, 3.0)),
    );
    for (text, says) in [
        (
            format!("[arm]\nurdf = \"{ur5}\"\n[[joints]]\n[[joints]]\n"),
            "moves 6 joints (shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint), the stack file has 2 [[joints]]",
        ),
        (
            "[arm]\nurdf = \"pendulum.urdf\"\n[[joints]]\nlink = { length_m = 1.0, com_m = 0.5, mass_kg = 1.0, inertia_kgm2 = 0.1 }\n".into(),
            "joints[0].link: the arm's links come from arm.urdf; drop the link",
        ),
        (
            "[arm]\nurdf = \"nowhere.urdf\"\n[[joints]]\n".into(),
            "nowhere.urdf: no such file",
        ),
        (
            "[arm]\nurdf = \"narrow.urdf\"\n[[joints]]\n".into(),
            "joint 0 (swing) moves from 0 to 2 rad in the Tracking scenario (home 0 rad, initial_q_rad = 0.2), outside its URDF limits [-0.5, 0.5] rad: set arm.home_rad",
        ),
        (
            "[arm]\nurdf = \"narrow.urdf\"\nhome_rad = [-0.3, 0.1]\n[[joints]]\n".into(),
            "arm.home_rad = [-0.3, 0.1] is invalid: give one finite position [rad] per joint (1 joints), or none",
        ),
        (
            "law = \"torque\"\n[arm]\nurdf = \"pendulum.urdf\"\n[[joints]]\ngains.torque.tau_max_nm = 150.0\n".into(),
            "joints[0].gains.torque.tau_max_nm = 150 exceeds joint 0 (swing)'s effort limit of 100 N·m in the URDF",
        ),
        (
            "[arm]\nhome_rad = [-0.3, 0.1]\n".into(),
            "arm.home_rad = [-0.3, 0.1] is invalid: a home applies to a URDF's arm (arm.urdf)",
        ),
        (
            "[arm]\nurdf = \"flat.urdf\"\n[[joints]]\n".into(),
            "flat.urdf: link arm: its inertia tensor (ixx 0.01, iyy -0.01, izz 0.01, ixy 0, ixz 0, iyz 0) is not positive definite",
        ),
    ] {
        let file = write("stack.toml", &text);
        for verb in ["simulate", "run"] {
            let out = dir.join(verb);
            refused(
                &[verb, "--config", &file, "--out", out.to_str().unwrap()],
                says,
                Some(&out),
            );
        }
    }
    // With a home, a joint whose limits exclude 0 runs the paper's reference too.
    write("offset.urdf", &one_joint_urdf(1.0, [0.01; 3], (-3.0, -0.5)));
    let homed = write(
        "homed.toml",
        "[arm]\nurdf = \"offset.urdf\"\nhome_rad = [-2.7]\n[[joints]]\n",
    );
    assert_ok(&supervisor(&[
        "simulate",
        "--config",
        &homed,
        "--duration",
        "1",
        "--out",
        dir.join("homed").to_str().unwrap(),
    ]));
    // The one that fits runs, its URDF found beside its stack file from any directory,
    // and the configuration written names the URDF by its absolute path.
    let file = write(
        "stack.toml",
        "[arm]\nurdf = \"pendulum.urdf\"\n[[joints]]\n",
    );
    let out = dir.join("ok");
    let o = Command::new(bin("supervisor"))
        .args(["simulate", "--config", &file, "--duration", "1", "--out"])
        .arg(&out)
        .current_dir(std::env::temp_dir())
        .output()
        .unwrap();
    assert_ok(&o);
    let written = std::fs::read_to_string(out.join("config.toml")).unwrap();
    let abs = dir.join("pendulum.urdf").to_string_lossy().into_owned();
    assert!(written.contains(&format!("urdf = \"{abs}\"")), "{written}");
}
