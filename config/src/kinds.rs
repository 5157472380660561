//! The run's vocabulary that both the configuration and the paper's parameters use:
//! which reference ([`Scenario`]) and which law ([`LawKind`]). Re-exported by
//! [`crate::config`].

use serde::{Deserialize, Serialize};

/// Which reference the joints follow (paper, Sections C and D).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Scenario {
    /// q_d = 1 − e^(−2t): settle at 1 rad (Table 3 gains, Table 4 results).
    Regulation,
    /// q_d = 1 − cos(πt/10) (Table 5 gains, Table 6 results).
    Tracking,
}

/// Which control law drives the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum LawKind {
    /// First-order PBVC, laws (24)/(25): one voltage controller per joint.
    Pbvc1,
    /// Second-order PBVC, laws (33)/(34): one voltage controller per joint.
    Pbvc2,
    /// Passivity-based torque controller (45)–(47): one centralised controller, the
    /// plant driven by joint torques (ideal actuators).
    Torque,
}

impl Scenario {
    /// The flag spelling (`regulation`, `tracking`).
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Regulation => "regulation",
            Scenario::Tracking => "tracking",
        }
    }
}

/// How a gain's magnitude is bounded (see `config::checks`): a feedback gain may not
/// turn a small error into more than the voltage limit; every other gain lies within
/// a fixed range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GainBound {
    /// K, K₁, K₂, K₃: at most v_max / `GAIN_SATURATING_ERROR`
    Feedback,
    /// Γ, Ψ, the passivating K, k_p, k_d, τ̄: within `GAIN_RANGE`
    Range,
}

/// A gain's value in the paper's runs (the defaults of a run).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GainDefault {
    /// One value per scenario, every joint alike (Tables 3 and 5)
    Scenario {
        /// Table 3 (regulation)
        regulation: f64,
        /// Table 5 (tracking)
        tracking: f64,
    },
    /// One value per joint, every scenario alike (Section E); joints beyond the second
    /// (not in the paper) take the second's
    Joint {
        /// Joint 1's
        first: f64,
        /// Joint 2's, and every later joint's
        others: f64,
    },
}

impl GainDefault {
    /// The value for joint `j` of a run of `scenario`.
    pub const fn value(self, scenario: Scenario, j: usize) -> f64 {
        match (self, scenario) {
            (GainDefault::Scenario { regulation, .. }, Scenario::Regulation) => regulation,
            (GainDefault::Scenario { tracking, .. }, Scenario::Tracking) => tracking,
            (GainDefault::Joint { first, .. }, _) if j == 0 => first,
            (GainDefault::Joint { others, .. }, _) => others,
        }
    }
}

/// One gain of a built-in law: the one place its name, unit, bound and paper value are
/// written. `--gains NAME=VALUE`, the stack file (`joints[i].gains.<law>.<name>`), the
/// checks, the defaults and the law itself ([`gain_index`]) read it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GainSpec {
    /// Its name in `--gains` and in the stack file
    pub name: &'static str,
    /// Its unit
    pub unit: &'static str,
    /// How its magnitude is bounded
    pub bound: GainBound,
    /// Its value in the paper's runs
    pub default: GainDefault,
}

/// The most gains one built-in law has (the size of a law's row in `JointGains`).
pub const MAX_LAW_GAINS: usize = 8;

/// One built-in law, as the stack names, codes and configures it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuiltinLaw {
    /// The law
    pub kind: LawKind,
    /// Its flag and file spelling (the serde name)
    pub name: &'static str,
    /// The paper's equation number
    pub equation: &'static str,
    /// Its code on the wire
    pub code: u32,
    /// A per-joint voltage law (else the centralised torque law, whose plant input is
    /// the joint torque)
    pub per_joint_voltage: bool,
    /// Its gains, in the order the checks report them (at most [`MAX_LAW_GAINS`])
    pub gains: &'static [GainSpec],
}

/// The law registry: every built-in law, once, in the order of [`LawKind`]'s variants.
/// Its name, equation, wire code and gains (names, units, bounds, the paper's values)
/// are read from here and nowhere else. A new built-in law is its file in `laws/`
/// (the law, its typed gains read through [`gain_index`]) plus its registration: a
/// variant of [`LawKind`], its row here, and its constructor's arm in
/// `laws::build_joint_law`.
pub const BUILTIN_LAWS: &[BuiltinLaw] = {
    use GainBound::{Feedback, Range};
    const fn per_scenario(
        name: &'static str,
        unit: &'static str,
        bound: GainBound,
        regulation: f64,
        tracking: f64,
    ) -> GainSpec {
        let default = GainDefault::Scenario {
            regulation,
            tracking,
        };
        GainSpec {
            name,
            unit,
            bound,
            default,
        }
    }
    const fn per_joint(
        name: &'static str,
        unit: &'static str,
        first: f64,
        others: f64,
    ) -> GainSpec {
        let default = GainDefault::Joint { first, others };
        GainSpec {
            name,
            unit,
            bound: Range,
            default,
        }
    }
    &[
        // Law (24)/(25); one scalar per joint, the paper's diagonal matrices having
        // equal entries. Table 3: K = 100, Γ = 0.005; Table 5: K = 150, Γ = 0.0013.
        BuiltinLaw {
            kind: LawKind::Pbvc1,
            name: "pbvc1",
            equation: "(24)",
            code: 1,
            per_joint_voltage: true,
            gains: &[
                // Error feedback gain K of (24)
                per_scenario("k", "V/rad", Feedback, 100.0, 150.0),
                // Adaptation weight Γ of (25): the estimate moves at rate −Γ⁻¹ e
                per_scenario("gamma", "rad·s/V", Range, 0.005, 0.0013),
            ],
        },
        // Law (33)/(34). Table 3: K₁ = 250, K₂ = 40, K₃ = 300, K = 250, Ψ = 1000;
        // Table 5: K₁ = 180, K₂ = 40, K₃ = 550, K = 0.5, Ψ = 0.001.
        BuiltinLaw {
            kind: LawKind::Pbvc2,
            name: "pbvc2",
            equation: "(33)",
            code: 2,
            per_joint_voltage: true,
            gains: &[
                // Position, velocity and integral error gains K₁, K₂, K₃ of (33)
                per_scenario("k1", "V/rad", Feedback, 250.0, 180.0),
                per_scenario("k2", "V·s/rad", Feedback, 40.0, 40.0),
                per_scenario("k3", "V/(rad·s)", Feedback, 300.0, 550.0),
                // Passivating output-feedback gain K of (18)/(33)
                per_scenario("k", "-", Range, 250.0, 0.5),
                // Adaptation weight Ψ of (34): the estimate moves at rate −Ψ⁻¹ Bᵀ P* X
                per_scenario("psi", "-", Range, 1000.0, 0.001),
            ],
        },
        // Law (45)–(47), Section E: k_p = diag(13.2, 20), k_d = diag(6, 10),
        // τ̄ = [45, 12] N·m.
        BuiltinLaw {
            kind: LawKind::Torque,
            name: "torque",
            equation: "(45)",
            code: 3,
            per_joint_voltage: false,
            gains: &[
                // Proportional and derivative gains k_p, k_d of (45)
                per_joint("kp", "1/s²", 13.2, 20.0),
                per_joint("kd", "1/s", 6.0, 10.0),
                // Torque bound τ̄ of the limiter (46)–(47)
                per_joint("tau_max_nm", "N·m", 45.0, 12.0),
            ],
        },
    ]
};

/// The position of `law`'s gain `name` in its row of [`BUILTIN_LAWS`] (and of
/// `JointGains`). Meant for constants (`const K: usize = gain_index(LawKind::Pbvc1,
/// "k")`): a name the registry lacks stops the build there, not the run.
pub const fn gain_index(law: LawKind, name: &str) -> usize {
    let gains = BUILTIN_LAWS[law as usize].gains;
    let mut i = 0;
    while i < gains.len() {
        if str_eq(gains[i].name, name) {
            return i;
        }
        i += 1;
    }
    panic!("no such gain in the law registry")
}

const fn str_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

impl LawKind {
    /// Its row of [`BUILTIN_LAWS`].
    pub const fn info(self) -> &'static BuiltinLaw {
        &BUILTIN_LAWS[self as usize]
    }

    /// True for the voltage laws, whose plant input is the motor voltage.
    pub fn is_voltage_law(self) -> bool {
        self.info().per_joint_voltage
    }

    /// The flag spelling (`pbvc1`, `pbvc2`, `torque`).
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// The paper's equation number of the law: `(24)`, `(33)`, `(45)`.
    pub fn equation(self) -> &'static str {
        self.info().equation
    }

    /// Its gains ([`BuiltinLaw::gains`]).
    pub fn gains(self) -> &'static [GainSpec] {
        self.info().gains
    }

    /// Its gains' names, as `name, name, …` (for messages).
    pub fn gain_names(self) -> String {
        let names: Vec<&str> = self.gains().iter().map(|g| g.name).collect();
        names.join(", ")
    }
}

/// Which law a controller process runs: one of this tree's ([`LawKind`]) or a law
/// written outside it, known by the name its controller reports (`EXE --describe`).
/// Serialised as its name, so a run's files read `pbvc1` or `pd-ff` alike.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum LawId {
    /// A law of this tree
    Builtin(LawKind),
    /// A law of an external controller, by its reported name ([`LawId::parse`]'s rules)
    External(String),
}

/// The longest name of an external law (bytes).
pub const MAX_LAW_NAME: usize = 32;

/// The top bit of an external law's wire code: the 31 bits below are the FNV-1a hash of
/// its name, so a code can never be a built-in law's (1–3).
pub const EXTERNAL_CODE_BIT: u32 = 0x8000_0000;

impl LawId {
    /// The law named `name`: a built-in one (`pbvc1`, `pbvc2`, `torque`) or an external
    /// one, whose name is 1 to [`MAX_LAW_NAME`] characters of `a-z`, `0-9`, `-` and `_`
    /// starting with a letter (it appears in file names, tables and events as it is).
    pub fn parse(name: &str) -> Result<LawId, String> {
        if let Some(b) = BUILTIN_LAWS.iter().find(|b| b.name == name) {
            return Ok(LawId::Builtin(b.kind));
        }
        let ok_char =
            |c: char| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_';
        if name.is_empty()
            || name.len() > MAX_LAW_NAME
            || !name.starts_with(|c: char| c.is_ascii_lowercase())
            || !name.chars().all(ok_char)
        {
            return Err(format!(
                "law name {name:?}: a law's name is 1 to {MAX_LAW_NAME} characters of a-z, 0-9, '-' and '_', starting with a letter"
            ));
        }
        Ok(LawId::External(name.to_string()))
    }

    /// Its name: the flag spelling of a built-in law, the reported name of an external one.
    pub fn name(&self) -> &str {
        match self {
            LawId::Builtin(k) => k.name(),
            LawId::External(n) => n,
        }
    }

    /// The built-in law, if it is one.
    pub fn builtin(&self) -> Option<LawKind> {
        match self {
            LawId::Builtin(k) => Some(*k),
            LawId::External(_) => None,
        }
    }

    /// True for the voltage laws: every external law is a per-joint voltage law.
    pub fn is_voltage_law(&self) -> bool {
        self.builtin().is_none_or(LawKind::is_voltage_law)
    }

    /// Its code on the wire (`JointCommand::law`, the telemetry): 1–3 for the
    /// built-in laws, [`EXTERNAL_CODE_BIT`] | FNV-1a-32(name) for an external one.
    pub fn code(&self) -> u32 {
        match self {
            LawId::Builtin(k) => k.code(),
            LawId::External(n) => external_code(n),
        }
    }
}

/// The wire code of the law named `name`, built-in or external ([`LawId::code`]),
/// without building a [`LawId`] (no allocation: a controller's loop may ask it).
pub fn law_code_of(name: &str) -> u32 {
    match BUILTIN_LAWS.iter().find(|b| b.name == name) {
        Some(b) => b.code,
        None => external_code(name),
    }
}

/// The wire code of an external law named `name` (see [`LawId::code`]): the 32-bit
/// FNV-1a hash of its UTF-8 bytes with the top bit set. The Python SDK computes the same.
pub const fn external_code(name: &str) -> u32 {
    let bytes = name.as_bytes();
    let mut h: u32 = 0x811c_9dc5;
    let mut i = 0;
    while i < bytes.len() {
        h ^= bytes[i] as u32;
        h = h.wrapping_mul(0x0100_0193);
        i += 1;
    }
    h | EXTERNAL_CODE_BIT
}

impl LawKind {
    /// Its code on the wire.
    pub const fn code(self) -> u32 {
        self.info().code
    }

    /// The built-in law of a wire code (none for an external or unknown one).
    pub const fn from_code(code: u32) -> Option<LawKind> {
        let mut i = 0;
        while i < BUILTIN_LAWS.len() {
            if BUILTIN_LAWS[i].code == code {
                return Some(BUILTIN_LAWS[i].kind);
            }
            i += 1;
        }
        None
    }
}

impl From<LawKind> for LawId {
    fn from(k: LawKind) -> Self {
        LawId::Builtin(k)
    }
}

impl TryFrom<String> for LawId {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        LawId::parse(&s)
    }
}

impl From<LawId> for String {
    fn from(l: LawId) -> String {
        l.name().to_string()
    }
}

impl std::fmt::Display for LawId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_built_in_table_follows_the_variants_and_their_serde_names() {
        for (i, b) in BUILTIN_LAWS.iter().enumerate() {
            assert_eq!(b.kind as usize, i, "{} out of order", b.name);
            assert_eq!(b.kind.info(), b);
            assert_eq!(
                serde_json::to_string(&b.kind).unwrap(),
                format!("{:?}", b.name)
            );
            assert_eq!(b.code & EXTERNAL_CODE_BIT, 0);
            assert!(b.gains.len() <= MAX_LAW_GAINS, "{}", b.name);
            for (i, g) in b.gains.iter().enumerate() {
                assert!(
                    b.gains[..i].iter().all(|o| o.name != g.name),
                    "{}.{} named twice",
                    b.name,
                    g.name
                );
                assert_eq!(gain_index(b.kind, g.name), i);
            }
        }
        assert_eq!(LawKind::Pbvc2.gain_names(), "k1, k2, k3, k, psi");
    }

    #[test]
    fn law_names_and_codes_go_both_ways() {
        for k in [LawKind::Pbvc1, LawKind::Pbvc2, LawKind::Torque] {
            let id = LawId::parse(k.name()).unwrap();
            assert_eq!(id, LawId::Builtin(k));
            assert_eq!(LawKind::from_code(id.code()), Some(k));
        }
        let pd = LawId::parse("pd-ff").unwrap();
        assert_eq!(pd, LawId::External("pd-ff".into()));
        assert!(pd.is_voltage_law() && pd.builtin().is_none());
        // The top bit: never a built-in code. FNV-1a-32 of "" is its offset basis, of
        // "a" the published test vector 0xe40c292c.
        assert_eq!(pd.code() & EXTERNAL_CODE_BIT, EXTERNAL_CODE_BIT);
        assert_eq!(LawKind::from_code(pd.code()), None);
        // The same codes without building a LawId.
        assert_eq!(law_code_of("pd-ff"), pd.code());
        assert_eq!(law_code_of("pbvc2"), LawKind::Pbvc2.code());
        assert_eq!(external_code(""), 0x811c_9dc5 | EXTERNAL_CODE_BIT);
        assert_eq!(external_code("a"), 0xe40c_292c | EXTERNAL_CODE_BIT);
        for bad in ["", "Pd", "1pd", "pd ff", "pd/ff", &"x".repeat(33)] {
            assert!(LawId::parse(bad).is_err(), "{bad:?}");
        }
        let json = serde_json::to_string(&pd).unwrap();
        assert_eq!(json, "\"pd-ff\"");
        assert_eq!(serde_json::from_str::<LawId>(&json).unwrap(), pd);
        assert!(serde_json::from_str::<LawId>("\"Bad Name\"").is_err());
    }
}
