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

/// One built-in law, as the stack names and codes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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
}

/// Every built-in law, once, in the order of [`LawKind`]'s variants: its name, equation
/// and wire code are read from here.
pub const BUILTIN_LAWS: [BuiltinLaw; 3] = [
    BuiltinLaw {
        kind: LawKind::Pbvc1,
        name: "pbvc1",
        equation: "(24)",
        code: 1,
        per_joint_voltage: true,
    },
    BuiltinLaw {
        kind: LawKind::Pbvc2,
        name: "pbvc2",
        equation: "(33)",
        code: 2,
        per_joint_voltage: true,
    },
    BuiltinLaw {
        kind: LawKind::Torque,
        name: "torque",
        equation: "(45)",
        code: 3,
        per_joint_voltage: false,
    },
];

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

    /// Its code on the wire (`VoltageCommand::law`, the telemetry): 1–3 for the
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
        }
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
