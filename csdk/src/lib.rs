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

/// `edrm_law`. Its functions are declared as safe `extern "C"` functions: that they are
/// sound to call with the pointers the header names is [`edrm_run`]'s contract.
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
    pub create: Option<extern "C" fn(*const EdrmSetup) -> *mut c_void>,
    /// One period's voltage [V]
    pub step: Option<extern "C" fn(*mut c_void, *const EdrmInput) -> f64>,
    /// Writes four numbers
    pub export_state: Option<extern "C" fn(*const c_void, *mut f64)>,
    /// Takes four numbers; 0 on success
    pub import_state: Option<extern "C" fn(*mut c_void, *const f64) -> c_int>,
    /// Moves the output by `dv_v`
    pub shift_estimate: Option<extern "C" fn(*mut c_void, f64)>,
    /// Frees the state
    pub destroy: Option<extern "C" fn(*mut c_void)>,
}

/// The function pointers a law must give, checked once.
#[derive(Clone, Copy)]
struct Calls {
    step: extern "C" fn(*mut c_void, *const EdrmInput) -> f64,
    export_state: extern "C" fn(*const c_void, *mut f64),
    import_state: extern "C" fn(*mut c_void, *const f64) -> c_int,
    shift_estimate: extern "C" fn(*mut c_void, f64),
    destroy: Option<extern "C" fn(*mut c_void)>,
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
        (self.calls.step)(self.state, &input)
    }

    fn export_state(&self) -> LawState {
        let mut values = [0.0f64; 4];
        (self.calls.export_state)(self.state, values.as_mut_ptr());
        sdk::state_of(self, values)
    }

    fn import_state(&mut self, state: &LawState) -> Result<(), LawError> {
        if state.law != edrm_config::config::law_code_of(&self.name) {
            return Err(LawError::Refused(format!(
                "cannot import a state of law code {:#x} into a {} law",
                state.law, self.name
            )));
        }
        match (self.calls.import_state)(self.state, state.values.as_ptr()) {
            0 => Ok(()),
            r => Err(LawError::Refused(format!(
                "{}'s import_state refused the state ({r})",
                self.name
            ))),
        }
    }

    fn shift_estimate(&mut self, dv_v: f64) {
        (self.calls.shift_estimate)(self.state, dv_v)
    }
}

impl Drop for CLaw {
    fn drop(&mut self) {
        if let Some(destroy) = self.calls.destroy {
            destroy(self.state);
        }
    }
}

/// The C table, its strings and its gains borrowed as Rust values: what [`edrm_run`]
/// reads through raw pointers, read once, so that everything after is checked safe code.
struct Table<'a> {
    law: EdrmLaw,
    name: Option<&'a CStr>,
    equation: Option<&'a CStr>,
    /// None when `gains` is NULL
    gains: Option<Vec<GainText<'a>>>,
}

/// One gain of the table, its strings borrowed.
struct GainText<'a> {
    gain: EdrmGain,
    name: Option<&'a CStr>,
    unit: Option<&'a CStr>,
}

/// A string of the law's table; an error names `what`.
fn text(s: Option<&CStr>, what: &str) -> Result<String, String> {
    s.ok_or_else(|| format!("{what} is NULL"))?
        .to_str()
        .map(str::to_string)
        .map_err(|_| format!("{what} is not UTF-8"))
}

/// The law's description and its calls, read from the C table.
fn read_law(t: &Table) -> Result<(Description, Calls), String> {
    let law = &t.law;
    let name = text(t.name, "the law's name")?;
    let equation = text(t.equation, "the law's equation")?;
    let mut about = Description::new(&name, &equation);
    let gains = match &t.gains {
        Some(g) => g.as_slice(),
        None if law.n_gains > 0 => {
            return Err(format!(
                "{name}: n_gains is {} but gains is NULL",
                law.n_gains
            ))
        }
        None => &[],
    };
    for (i, g) in gains.iter().enumerate() {
        let gname = text(g.name, &format!("gain {i}'s name"))?;
        let unit = text(g.unit, &format!("gain {gname}'s unit"))?;
        let v = &g.gain;
        about = about.gain(Gain::new(&gname, &unit, v.default_value).range(v.min, v.max));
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
/// `law` is NULL or points to a table as `edrm.h` describes, whose strings and gains
/// live as long as the process, and whose functions are sound to call with the pointers
/// the header names (their own state, a valid input or setup, four doubles): the Rust
/// side calls them as safe functions.
#[no_mangle]
pub unsafe extern "C" fn edrm_run(law: *const EdrmLaw) -> c_int {
    // A Rust `main` ignores SIGPIPE before it starts; a C `main` does not, and a write
    // to a pipe the supervisor closed (a spare saying it is ready after the run ended)
    // would kill the process instead of returning EPIPE (seen: a spare "exited with
    // signal 13" failed a completed run).
    edrm_os::signals::catch_broken_pipe();
    // SAFETY: the caller's promise (`# Safety`): `law` is NULL or points to a table as
    // `edrm.h` describes, whose strings are NULL or NUL-terminated and whose `gains` is
    // NULL or holds `n_gains` entries, all living as long as the process. Every pointer
    // is checked for NULL before it is read.
    let table = unsafe {
        let cstr = |p: *const c_char| (!p.is_null()).then(|| CStr::from_ptr(p));
        law.as_ref().map(|t| Table {
            law: *t,
            name: cstr(t.name),
            equation: cstr(t.equation),
            gains: (!t.gains.is_null()).then(|| {
                std::slice::from_raw_parts(t.gains, t.n_gains)
                    .iter()
                    .map(|g| GainText {
                        gain: *g,
                        name: cstr(g.name),
                        unit: cstr(g.unit),
                    })
                    .collect()
            }),
        })
    };
    let Some(table) = table else {
        eprintln!("edrm_run: the law is NULL");
        return 2;
    };
    let (about, calls) = match read_law(&table) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("edrm_run: {e}");
            return 2;
        }
    };
    let name = about.name.clone();
    let order: Vec<String> = about.gains.iter().map(|g| g.name.clone()).collect();
    let create = table.law.create.expect("checked by read_law");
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
        let state = create(&setup);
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
/// `scenario` is NULL or a NUL-terminated string; each output is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn edrm_reference(
    scenario: *const c_char,
    t_s: f64,
    q_rad: *mut f64,
    qd_rad_s: *mut f64,
    qdd_rad_s2: *mut f64,
) -> c_int {
    // SAFETY: the caller's promise (`# Safety`): `scenario` is NULL or NUL-terminated,
    // each output NULL or writable; NULLs are checked here.
    let (scenario, outputs) = unsafe {
        (
            (!scenario.is_null()).then(|| CStr::from_ptr(scenario)),
            [q_rad.as_mut(), qd_rad_s.as_mut(), qdd_rad_s2.as_mut()],
        )
    };
    let Ok(name) = text(scenario, "the scenario") else {
        return -1;
    };
    let scenario = match name.as_str() {
        "tracking" => edrm_config::config::Scenario::Tracking,
        "regulation" => edrm_config::config::Scenario::Regulation,
        _ => return -1,
    };
    let r = laws::trajectory::reference(scenario, t_s);
    for (out, v) in outputs.into_iter().zip([r.q_rad, r.qd_rad_s, r.qdd_rad_s2]) {
        if let Some(out) = out {
            *out = v;
        }
    }
    0
}
