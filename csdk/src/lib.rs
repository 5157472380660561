//! The C SDK (`include/edrm.h`): a controller process of the stack around a law written
//! in C or C++. The law is a table of function pointers ([`EdrmLaw`]); [`edrm_run`]
//! wraps it in a [`JointLaw`] and hands it to the Rust SDK ([`controller::sdk::run`]),
//! so a C controller speaks the same protocol — command line, key, tags, roster, shadow
//! following, warm spares, counters — as a Rust or a Python one, by the same code.

use controller::sdk::{self, Description, Gain, Setup};
use controller::{JointInput, JointLaw, LawError, LawState};
use std::ffi::{c_char, c_int, c_void, CStr};

/// Counts the loop's heap allocations for `controller.ID.json` (`loop_allocations`).
#[global_allocator]
static ALLOC: sdk::CountingAlloc = sdk::CountingAlloc;

/// `edrm_input`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct EdrmInput {
    /// Time of the sample [s]
    pub t_s: f64,
    /// Joint position q [rad]
    pub q_rad: f64,
    /// Joint velocity q̇ [rad/s]
    pub qd_rad_s: f64,
    /// The voltage the plant applied over the previous period [V]
    pub applied_v: f64,
}

/// `edrm_gain`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct EdrmGain {
    /// Name (NUL-terminated)
    pub name: *const c_char,
    /// Unit (NUL-terminated)
    pub unit: *const c_char,
    /// Default
    pub default_value: f64,
    /// Least value
    pub min: f64,
    /// Largest value
    pub max: f64,
}

/// `edrm_setup`.
#[repr(C)]
#[derive(Debug)]
pub struct EdrmSetup {
    /// The joint
    pub joint: usize,
    /// The control period [s]
    pub period_s: f64,
    /// "tracking" or "regulation" (NUL-terminated)
    pub scenario: *const c_char,
    /// The gains in the law's described order
    pub gains: *const f64,
    /// How many
    pub n_gains: usize,
}

/// `edrm_law`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct EdrmLaw {
    /// The law's name (NUL-terminated)
    pub name: *const c_char,
    /// Its equation (NUL-terminated)
    pub equation: *const c_char,
    /// Its gains
    pub gains: *const EdrmGain,
    /// How many
    pub n_gains: usize,
    /// Builds the law's state; NULL: it cannot be built
    pub create: Option<unsafe extern "C" fn(*const EdrmSetup) -> *mut c_void>,
    /// One period's voltage [V]
    pub step: Option<unsafe extern "C" fn(*mut c_void, *const EdrmInput) -> f64>,
    /// Writes four numbers
    pub export_state: Option<unsafe extern "C" fn(*const c_void, *mut f64)>,
    /// Takes four numbers; 0 on success
    pub import_state: Option<unsafe extern "C" fn(*mut c_void, *const f64) -> c_int>,
    /// Moves the output by `dv_v`
    pub shift_estimate: Option<unsafe extern "C" fn(*mut c_void, f64)>,
    /// Frees the state
    pub destroy: Option<unsafe extern "C" fn(*mut c_void)>,
}

/// The function pointers a law must give, checked once.
#[derive(Clone, Copy)]
struct Calls {
    step: unsafe extern "C" fn(*mut c_void, *const EdrmInput) -> f64,
    export_state: unsafe extern "C" fn(*const c_void, *mut f64),
    import_state: unsafe extern "C" fn(*mut c_void, *const f64) -> c_int,
    shift_estimate: unsafe extern "C" fn(*mut c_void, f64),
    destroy: Option<unsafe extern "C" fn(*mut c_void)>,
}

/// A C law as the stack's [`JointLaw`].
struct CLaw {
    calls: Calls,
    state: *mut c_void,
    name: String,
}

// SAFETY: the state is only touched by this value's methods, on the one thread that
// owns it at a time (the header says every call comes from one thread).
unsafe impl Send for CLaw {}

impl JointLaw for CLaw {
    fn name(&self) -> &str {
        &self.name
    }

    fn step(&mut self, x: &JointInput) -> f64 {
        let input = EdrmInput {
            t_s: x.t_s,
            q_rad: x.q_rad,
            qd_rad_s: x.qd_rad_s,
            applied_v: x.applied_v,
        };
        // SAFETY: the law's own state and a valid input, as the header promises.
        unsafe { (self.calls.step)(self.state, &input) }
    }

    fn export_state(&self) -> LawState {
        let mut values = [0.0f64; 4];
        // SAFETY: four writable doubles.
        unsafe { (self.calls.export_state)(self.state, values.as_mut_ptr()) };
        sdk::state_of(self, values)
    }

    fn import_state(&mut self, state: &LawState) -> Result<(), LawError> {
        if state.law != edrm_config::config::law_code_of(&self.name) {
            return Err(LawError::Refused(format!(
                "cannot import a state of law code {:#x} into a {} law",
                state.law, self.name
            )));
        }
        // SAFETY: four readable doubles.
        match unsafe { (self.calls.import_state)(self.state, state.values.as_ptr()) } {
            0 => Ok(()),
            r => Err(LawError::Refused(format!(
                "{}'s import_state refused the state ({r})",
                self.name
            ))),
        }
    }

    fn shift_estimate(&mut self, dv_v: f64) {
        // SAFETY: the law's own state.
        unsafe { (self.calls.shift_estimate)(self.state, dv_v) }
    }
}

impl Drop for CLaw {
    fn drop(&mut self) {
        if let Some(destroy) = self.calls.destroy {
            // SAFETY: the state `create` returned, freed once.
            unsafe { destroy(self.state) };
        }
    }
}

/// A NUL-terminated string of the law's table; an error names `what`.
///
/// # Safety
/// `p` is NULL or points to a NUL-terminated string that outlives the process's run.
unsafe fn text(p: *const c_char, what: &str) -> Result<String, String> {
    if p.is_null() {
        return Err(format!("{what} is NULL"));
    }
    // SAFETY: as the caller promises.
    unsafe { CStr::from_ptr(p) }
        .to_str()
        .map(str::to_string)
        .map_err(|_| format!("{what} is not UTF-8"))
}

/// The law's description and its calls, read from the C table.
///
/// # Safety
/// `law` points to a table as `edrm.h` describes, whose strings and gains outlive the
/// process's run.
unsafe fn read_law(law: &EdrmLaw) -> Result<(Description, Calls), String> {
    // SAFETY: as the caller promises, for every pointer below.
    let name = unsafe { text(law.name, "the law's name") }?;
    // SAFETY: as the caller promises: a NUL-terminated string that outlives the run.
    let equation = unsafe { text(law.equation, "the law's equation") }?;
    let mut about = Description::new(&name, &equation);
    if law.n_gains > 0 && law.gains.is_null() {
        return Err(format!(
            "{name}: n_gains is {} but gains is NULL",
            law.n_gains
        ));
    }
    for i in 0..law.n_gains {
        // SAFETY: `gains` holds `n_gains` entries.
        let g = unsafe { &*law.gains.add(i) };
        // SAFETY: each gain's strings are NUL-terminated and outlive the run (the caller).
        let gname = unsafe { text(g.name, &format!("gain {i}'s name")) }?;
        // SAFETY: as for its name.
        let unit = unsafe { text(g.unit, &format!("gain {gname}'s unit")) }?;
        about = about.gain(Gain::new(&gname, &unit, g.default_value).range(g.min, g.max));
    }
    let missing = |f: &str| format!("{name}: {f} is NULL");
    let calls = Calls {
        step: law.step.ok_or_else(|| missing("step"))?,
        export_state: law.export_state.ok_or_else(|| missing("export_state"))?,
        import_state: law.import_state.ok_or_else(|| missing("import_state"))?,
        shift_estimate: law
            .shift_estimate
            .ok_or_else(|| missing("shift_estimate"))?,
        destroy: law.destroy,
    };
    if law.create.is_none() {
        return Err(missing("create"));
    }
    Ok((about, calls))
}

/// Runs the controller process for `law` with the process's command line; the exit
/// status (0 after the run's end, 2 on an error, 3 when stopped before the end).
///
/// # Safety
/// `law` points to a table as `edrm.h` describes, whose strings and gains live as long
/// as the process.
#[no_mangle]
pub unsafe extern "C" fn edrm_run(law: *const EdrmLaw) -> c_int {
    // A Rust `main` ignores SIGPIPE before it starts; a C `main` does not, and a write
    // to a pipe the supervisor closed (a spare saying it is ready after the run ended)
    // would kill the process instead of returning EPIPE (seen: a spare "exited with
    // signal 13" failed a completed run).
    // SAFETY: setting a signal's disposition to ignore; no handler runs.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_IGN) };
    if law.is_null() {
        eprintln!("edrm_run: the law is NULL");
        return 2;
    }
    // SAFETY: as the caller promises.
    let table = unsafe { *law };
    // SAFETY: the table is as `edrm.h` describes (the caller's promise).
    let (about, calls) = match unsafe { read_law(&table) } {
        Ok(x) => x,
        Err(e) => {
            eprintln!("edrm_run: {e}");
            return 2;
        }
    };
    let name = about.name.clone();
    let order: Vec<String> = about.gains.iter().map(|g| g.name.clone()).collect();
    let create = table.create.expect("checked by read_law");
    let build = move |s: &Setup| -> anyhow::Result<Box<dyn JointLaw>> {
        let gains: Vec<f64> = order.iter().map(|g| s.gain(g)).collect();
        let scenario = match s.cfg.scenario {
            edrm_config::config::Scenario::Tracking => c"tracking",
            edrm_config::config::Scenario::Regulation => c"regulation",
        };
        let setup = EdrmSetup {
            joint: s.joint,
            period_s: s.period_s(),
            scenario: scenario.as_ptr(),
            gains: gains.as_ptr(),
            n_gains: gains.len(),
        };
        // SAFETY: a valid setup that outlives the call.
        let state = unsafe { create(&setup) };
        if state.is_null() {
            anyhow::bail!("{name}'s create returned NULL for joint {}", s.joint);
        }
        Ok(Box::new(CLaw {
            calls,
            state,
            name: name.clone(),
        }))
    };
    match sdk::run(about, build) {
        c if c == std::process::ExitCode::SUCCESS => 0,
        c if c == std::process::ExitCode::from(3) => 3,
        _ => 2,
    }
}

/// The paper's reference of `scenario` at `t_s` (NULL outputs are skipped); 0, or -1
/// for an unknown scenario.
///
/// # Safety
/// `scenario` is a NUL-terminated string; each output is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn edrm_reference(
    scenario: *const c_char,
    t_s: f64,
    q_rad: *mut f64,
    qd_rad_s: *mut f64,
    qdd_rad_s2: *mut f64,
) -> c_int {
    // SAFETY: as the caller promises.
    let Ok(name) = (unsafe { text(scenario, "the scenario") }) else {
        return -1;
    };
    let scenario = match name.as_str() {
        "tracking" => edrm_config::config::Scenario::Tracking,
        "regulation" => edrm_config::config::Scenario::Regulation,
        _ => return -1,
    };
    let r = laws::trajectory::reference(scenario, t_s);
    for (p, v) in [
        (q_rad, r.q_rad),
        (qd_rad_s, r.qd_rad_s),
        (qdd_rad_s2, r.qdd_rad_s2),
    ] {
        if !p.is_null() {
            // SAFETY: writable, as the caller promises.
            unsafe { *p = v };
        }
    }
    0
}
