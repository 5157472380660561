//! The one validation of a configuration: its fields, this machine, the law's own
//! conditions, the executables and the URDF it names.

use super::*;

/// The one validation of a configuration, and the only way the supervisor makes a
/// [`ValidConfig`]: its fields ([`edrm_config::config::CHECKS`]), this machine
/// ([`edrm_os::rt::check_host`]), then the law's own conditions.
pub fn validate(mut cfg: RunConfig) -> anyhow::Result<ValidConfig> {
    resolve_executables(&mut cfg)?;
    resolve_urdf(&mut cfg)?;
    laws_from_executables(&mut cfg);
    let sched = edrm_os::rt::resolve_scheduler(&mut cfg);
    if sched.not_permitted {
        edrm_os::alarm!("supervisor: warning: scheduler {}", sched.words);
    } else if cfg.mode == edrm_config::config::ClockMode::Realtime {
        edrm_os::detail!("supervisor: scheduler {}", sched.words);
    }
    let idle = edrm_os::idle::resolve(&mut cfg);
    if idle.not_permitted {
        edrm_os::alarm!("supervisor: warning: idle states {}", idle.words);
    } else if cfg.mode == edrm_config::config::ClockMode::Realtime {
        edrm_os::detail!("supervisor: idle states {}", idle.words);
    }
    edrm_os::rt::check_host(&cfg).context("invalid run configuration")?;
    let valid = match cfg.clone().into_valid() {
        Ok(valid) => valid,
        Err(e) => {
            let mut said = runtime::stackfile::explain(&e, &cfg);
            if let ConfigError::OutOfRange { field, .. } = &e {
                if let Some((_, flag)) = FLAG_OF.iter().find(|(path, _)| path == field) {
                    said = said.replacen(field.as_str(), &format!("{field} ({flag})"), 1);
                }
            }
            bail!("invalid run configuration: {said}");
        }
    };
    check_urdf(&valid)?;
    controller::law::check(&valid).context("invalid gains")?;
    runtime::simulate::check_emulation(&valid)
        .map_err(|e| anyhow::anyhow!("invalid run configuration: {e}"))?;
    Ok(valid)
}

/// `joints[j].exec` alone is enough (issue 41): a joint left on a built-in voltage law
/// (the run's `--law`, pbvc1 by default) whose executable describes another law
/// (`EXE --describe`) takes that law, and says so. Such a pair could not run anyway
/// (the SDK refuses a law it does not run, at its start: "started for law pbvc1, but
/// this controller runs law pid-bemf"). An executable that does not describe itself
/// (the stack's own `controller`, rebuilt) keeps the joint's law and is started with
/// it; a law named in full (an external one) is checked against the description at the
/// launch.
fn laws_from_executables(cfg: &mut RunConfig) {
    for (j, jc) in cfg.joints.iter_mut().enumerate() {
        let Some(exe) = &jc.exec else { continue };
        if !jc.law.builtin().is_some_and(|k| k.is_voltage_law()) {
            continue;
        }
        let Ok((law, _)) = controller::sdk::describe(exe) else {
            continue;
        };
        if law != jc.law {
            edrm_os::tell!(
                "supervisor: joints[{j}].law = \"{law}\", the law joints[{j}].exec runs (its --describe), in place of {}",
                jc.law
            );
            jc.law = law;
        }
    }
}

/// Every `joints[j].exec` made one absolute path, the one that is checked, written into
/// `config.toml` and run (issue 36 #6: `exec = "myctl"` was checked as `./myctl` and run
/// from PATH; a relative path in `OUT/config.toml` broke a rerun from elsewhere). A
/// relative path is taken from the current directory and PATH is never searched; a
/// path that names no file is refused here, naming the directory it was looked for in.
fn resolve_executables(cfg: &mut RunConfig) -> anyhow::Result<()> {
    for (j, jc) in cfg.joints.iter_mut().enumerate() {
        let Some(exe) = &jc.exec else { continue };
        let abs = existing_file(&format!("joints[{j}].exec"), exe, |cwd| {
            format!(
                "a relative path is taken from the current directory {}, PATH is not searched: give a path such as ./{} or an absolute one",
                cwd.display(),
                exe.display()
            )
        })?;
        jc.exec = Some(abs);
    }
    for (k, exe) in cfg.failover.spares_exec.iter_mut().enumerate() {
        *exe = existing_file(&format!("failover.spares_exec[{k}]"), exe, |_| {
            "a relative path is taken from the current directory, PATH is not searched".into()
        })?;
    }
    Ok(())
}

/// `arm.urdf` made absolute (as `exec` is: from the current directory) and found.
/// (A stack file's relative `arm.urdf` is already its directory's: `stackfile::load`.)
fn resolve_urdf(cfg: &mut RunConfig) -> anyhow::Result<()> {
    if let Some(path) = &cfg.arm.urdf {
        let abs = existing_file("arm.urdf", path, |cwd| {
            format!(
                "a relative path in a stack file is taken from its directory, on the command line from the current directory {}; give an absolute path if in doubt",
                cwd.display()
            )
        })?;
        cfg.arm.urdf = Some(abs);
    }
    Ok(())
}

/// Field `field`'s `path` made absolute (from the current directory), refused when no
/// file is there: the message names the path as given, as made absolute, and `how`
/// relative paths are taken (given the current directory).
fn existing_file(
    field: &str,
    path: &std::path::Path,
    how: impl FnOnce(&std::path::Path) -> String,
) -> anyhow::Result<std::path::PathBuf> {
    let abs = std::path::absolute(path)
        .with_context(|| format!("{field} = {}: no such path", path.display()))?;
    if std::fs::metadata(&abs).is_err() {
        let cwd = std::env::current_dir().unwrap_or_default();
        bail!(
            "invalid run configuration: {field} = {}: no such file ({}; {})",
            path.display(),
            abs.display(),
            how(&cwd)
        );
    }
    Ok(abs)
}

/// The URDF read and matched against the joints (issue 42): one `[[joints]]` per
/// moving joint, and the scenario's reference, from `initial_q_rad` to its target and
/// from each joint's home, inside every joint's position limits. Every process reads
/// the same file; this is where it is refused. Under law (45), each joint's τ̄ stays
/// within the URDF's effort limit.
fn check_urdf(cfg: &RunConfig) -> anyhow::Result<()> {
    let Some(path) = &cfg.arm.urdf else {
        return Ok(());
    };
    let arm = model::robot::load_urdf(cfg, path)
        .map_err(|e| anyhow::anyhow!("invalid run configuration: arm.urdf: {e}"))?;
    let (lo, hi) = reference_span_rad(cfg);
    for (j, joint) in arm.joints.iter().enumerate() {
        let home = cfg.arm.home_of(j);
        let (from, to) = (home + lo, home + hi);
        if let Some((min, max)) = joint.limits_rad {
            if from < min || to > max {
                bail!(
                    "invalid run configuration: joint {j} ({}) moves from {from} to {to} rad in the {:?} scenario (home {home} rad, initial_q_rad = {}), outside its URDF limits [{min}, {max}] rad: set arm.home_rad (the URDF position the stack's 0 stands for) so that home + [{lo}, {hi}] rad fits",
                    joint.name,
                    cfg.scenario,
                    cfg.initial_q_rad
                );
            }
        }
        // Law (45)'s limiter (46) bounds the torque at τ̄: not above what the joint is
        // rated for (an effort of 0 is "not given").
        let tau_max = cfg.input_limit(j);
        if !cfg.voltage_input() && joint.effort_nm > 0.0 && tau_max > joint.effort_nm {
            bail!(
                "invalid run configuration: joints[{j}].gains.torque.tau_max_nm = {tau_max} exceeds joint {j} ({})'s effort limit of {} N·m in the URDF: law (45) would command more torque than the joint is rated for; set tau_max_nm to at most {1}",
                joint.name,
                joint.effort_nm
            );
        }
    }
    Ok(())
}

/// What a configuration's `arm.urdf` holds, as comment lines of a stack file (for
/// `config --print`): the robot, each moving joint with its limits and the mass it
/// moves, the joints locked; none for the planar arm.
pub fn urdf_summary(cfg: &RunConfig) -> anyhow::Result<Option<String>> {
    let Some(path) = &cfg.arm.urdf else {
        return Ok(None);
    };
    let arm = model::robot::load_urdf(cfg, path)?;
    let mut out = format!(
        "# arm.urdf read: robot {:?}, {} moving joints, base first\n",
        arm.robot,
        arm.joints.len()
    );
    for (j, (joint, link)) in arm.joints.iter().zip(arm.arm.links()).enumerate() {
        let limits = match joint.limits_rad {
            Some((lo, hi)) => format!("[{lo}, {hi}] rad"),
            None => "continuous".to_string(),
        };
        out += &format!(
            "#   joints[{j}] = {}: axis ({}, {}, {}), {limits}, home {} rad, effort {} N·m, velocity {} rad/s; its body {:.4} kg\n",
            joint.name, link.axis.x, link.axis.y, link.axis.z, cfg.arm.home_of(j), joint.effort_nm, joint.velocity_rad_s, link.mass_kg
        );
    }
    if !arm.locked.is_empty() {
        out += &format!("#   locked at 0: {}\n", arm.locked.join(", "));
    }
    Ok(Some(out))
}

/// The positions a joint passes through [rad]: from `initial_q_rad` through the
/// scenario's reference (every joint's).
fn reference_span_rad(cfg: &RunConfig) -> (f64, f64) {
    let (lo, hi) = controller::trajectory::span_rad(cfg.scenario);
    (cfg.initial_q_rad.min(lo), cfg.initial_q_rad.max(hi))
}
