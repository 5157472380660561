//! Parameter types of the arm, the motors and the control laws.
//!
//! Plain `Copy`/serde structs with units in their docs; the values of the paper are in
//! [`crate::presets`].

use serde::{Deserialize, Serialize};

/// One link of a planar serial arm moving in a vertical plane (paper, Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkParams {
    /// Link length, joint axis to next joint axis [m]
    pub length_m: f64,
    /// Distance from the link's joint axis to its centre of mass [m]
    pub com_m: f64,
    /// Link mass [kg]
    pub mass_kg: f64,
    /// Link inertia about its centre of mass, normal to the plane [kg·m²]
    pub inertia_kgm2: f64,
}

/// A permanent-magnet DC motor with its gear (paper, Table 2, equations (6)–(9)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorParams {
    /// Armature resistance R [Ω]
    pub resistance_ohm: f64,
    /// Armature inductance L [H]
    pub inductance_h: f64,
    /// Rotor inertia J_m [N·m·s²/rad]
    pub rotor_inertia: f64,
    /// Rotor viscous damping B_m [N·m·s/rad]
    pub rotor_damping: f64,
    /// Back-EMF constant K_b, equal to the torque constant K_m (8) [V·s/rad]
    pub back_emf_vs: f64,
    /// Gear ratio r, q = r θ_m (9) [-]
    pub gear_ratio: f64,
}

pub use crate::kinds::{GainBound, GainSpec};
use crate::kinds::{LawKind, Scenario, BUILTIN_LAWS, MAX_LAW_GAINS};

/// One joint's gains of every built-in law, so that a run (or a later hot swap) can
/// pick any of them for that joint: per law, the values of its gains in the order of
/// the law registry ([`crate::kinds::BUILTIN_LAWS`]), which names them. Serialised as
/// `{ <law> = { <gain> = value, … }, … }` (`joints[i].gains.pbvc1.k`), every gain of
/// every law present, nothing else.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointGains {
    values: [[f64; MAX_LAW_GAINS]; BUILTIN_LAWS.len()],
}

impl JointGains {
    /// Joint `j`'s gains in the paper's runs of `scenario` (the registry's defaults).
    pub fn paper(scenario: Scenario, j: usize) -> JointGains {
        let mut values = [[0.0; MAX_LAW_GAINS]; BUILTIN_LAWS.len()];
        for (row, law) in values.iter_mut().zip(BUILTIN_LAWS) {
            for (v, g) in row.iter_mut().zip(law.gains) {
                *v = g.default.value(scenario, j);
            }
        }
        JointGains { values }
    }

    /// `law`'s gains, in its registry order (index them with
    /// [`crate::kinds::gain_index`]).
    pub fn law(&self, law: LawKind) -> &[f64] {
        &self.values[law as usize][..law.gains().len()]
    }

    /// `law`'s gains with their specs, in registry order.
    pub fn of(&self, law: LawKind) -> impl Iterator<Item = (&'static GainSpec, f64)> + '_ {
        law.gains().iter().zip(self.law(law).iter().copied())
    }

    /// `law`'s gain `name`, if it has one.
    pub fn get(&self, law: LawKind, name: &str) -> Option<f64> {
        let i = law.gains().iter().position(|g| g.name == name)?;
        Some(self.values[law as usize][i])
    }

    /// Sets `law`'s gain `name`; an error names the law's gains. (The caller
    /// validates the value: `RunConfig::into_valid`.)
    pub fn set(&mut self, law: LawKind, name: &str, value: f64) -> Result<(), String> {
        let Some(i) = law.gains().iter().position(|g| g.name == name) else {
            return Err(format!(
                "gain {name:?} does not exist for law {} (its gains: {})",
                law.name(),
                law.gain_names()
            ));
        };
        self.values[law as usize][i] = value;
        Ok(())
    }
}

impl Serialize for JointGains {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        struct Row<'a>(&'a JointGains, LawKind);
        impl Serialize for Row<'_> {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                let mut m = s.serialize_map(Some(self.1.gains().len()))?;
                for (g, v) in self.0.of(self.1) {
                    m.serialize_entry(g.name, &v)?;
                }
                m.end()
            }
        }
        let mut m = s.serialize_map(Some(BUILTIN_LAWS.len()))?;
        for law in BUILTIN_LAWS {
            m.serialize_entry(law.name, &Row(self, law.kind))?;
        }
        m.end()
    }
}

impl<'de> Deserialize<'de> for JointGains {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_map(Laws)
    }
}

/// One law's gains, in its described order.
type GainRow = [f64; MAX_LAW_GAINS];
/// One law's table of [`JointGains`]: every gain once, nothing else.
struct LawRow(LawKind);
impl<'de> serde::de::DeserializeSeed<'de> for LawRow {
    type Value = GainRow;
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<GainRow, D::Error> {
        d.deserialize_map(self)
    }
}
impl<'de> serde::de::Visitor<'de> for LawRow {
    type Value = GainRow;
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "the gains of law {} ({})",
            self.0.name(),
            self.0.gain_names()
        )
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<GainRow, A::Error> {
        let specs = self.0.gains();
        let mut row = [0.0; MAX_LAW_GAINS];
        let mut seen = [false; MAX_LAW_GAINS];
        while let Some(name) = map.next_key::<String>()? {
            let Some(i) = specs.iter().position(|g| g.name == name) else {
                return Err(serde::de::Error::custom(format!(
                    "unknown field `{name}`, expected one of {}",
                    self.0.gain_names()
                )));
            };
            if seen[i] {
                return Err(serde::de::Error::duplicate_field(specs[i].name));
            }
            row[i] = map.next_value()?;
            seen[i] = true;
        }
        match specs.iter().zip(seen).find(|(_, s)| !s) {
            Some((g, _)) => Err(serde::de::Error::missing_field(g.name)),
            None => Ok(row),
        }
    }
}
/// [`JointGains`]: a table per built-in law, each once.
struct Laws;
impl<'de> serde::de::Visitor<'de> for Laws {
    type Value = JointGains;
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a table of gains per law")
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<JointGains, A::Error> {
        let mut values = [[0.0; MAX_LAW_GAINS]; BUILTIN_LAWS.len()];
        let mut seen = [false; BUILTIN_LAWS.len()];
        while let Some(name) = map.next_key::<String>()? {
            let Some(law) = BUILTIN_LAWS.iter().find(|l| l.name == name) else {
                let names: Vec<&str> = BUILTIN_LAWS.iter().map(|l| l.name).collect();
                return Err(serde::de::Error::custom(format!(
                    "unknown field `{name}`, expected one of {} (an external law's gains are joints[i].exec_gains)",
                    names.join(", ")
                )));
            };
            let i = law.kind as usize;
            if seen[i] {
                return Err(serde::de::Error::duplicate_field(law.name));
            }
            values[i] = map.next_value_seed(LawRow(law.kind))?;
            seen[i] = true;
        }
        match BUILTIN_LAWS.iter().zip(seen).find(|(_, s)| !s) {
            Some((law, _)) => Err(serde::de::Error::missing_field(law.name)),
            None => Ok(JointGains { values }),
        }
    }
}

impl MotorParams {
    /// The electrical time constant L/R [s] of (7).
    pub fn electrical_time_constant_s(&self) -> f64 {
        self.inductance_h / self.resistance_ohm
    }

    /// The effective back-EMF constant at the joint, K_b / r [V·s/rad]: the voltage a
    /// joint velocity of 1 rad/s induces (7), and the damping the shorted winding gives.
    pub fn joint_back_emf_v_s_per_rad(&self) -> f64 {
        self.back_emf_vs / self.gear_ratio
    }

    /// An upper bound on the fastest rate of the motor's own dynamics [1/s]: the
    /// spectral radius of (6)–(7) linearised about rest with the rotor alone
    /// (`(J_m/r²) q̈ = (K_b/r) I_a − (B_m/r²) q̇`, `L İ_a = −R I_a − (K_b/r) q̇`). A link
    /// only adds inertia, which slows the mechanical mode, so no arm this motor drives
    /// has a faster one. For the paper's motor: 1 348 /s (L/R alone: 1 600 /s).
    pub fn fastest_rate_per_s(&self) -> f64 {
        let r = self.gear_ratio;
        let j = self.rotor_inertia / (r * r);
        let kq = self.back_emf_vs / r;
        // A = [[−B/(r² J), K/(r J)], [−K/(r L), −R/L]] with J = J_m/r² (joint space).
        let (a11, a12) = (-self.rotor_damping / (r * r) / j, kq / j);
        let (a21, a22) = (
            -kq / self.inductance_h,
            -self.resistance_ohm / self.inductance_h,
        );
        let trace = a11 + a22;
        let det = a11 * a22 - a12 * a21;
        let disc = trace * trace - 4.0 * det;
        if disc >= 0.0 {
            (trace.abs() + disc.sqrt()) / 2.0
        } else {
            det.abs().sqrt()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::MOTOR;

    #[test]
    fn gains_read_back_by_name_and_keep_their_shape_on_the_wire() {
        let mut g = JointGains::paper(Scenario::Tracking, 1);
        assert_eq!(g.get(LawKind::Pbvc1, "k"), Some(150.0));
        assert_eq!(
            g.get(LawKind::Torque, "tau_max_nm"),
            Some(12.0),
            "joint 2's"
        );
        assert_eq!(
            JointGains::paper(Scenario::Regulation, 0).get(LawKind::Pbvc2, "psi"),
            Some(1000.0)
        );
        assert_eq!(g.get(LawKind::Pbvc1, "k1"), None);
        let e = g.set(LawKind::Pbvc1, "k1", 1.0).unwrap_err();
        assert!(e.contains("its gains: k, gamma"), "{e}");
        // Each write lands in its own slot.
        let mut n = 0.0;
        for law in BUILTIN_LAWS {
            for spec in law.gains {
                n += 1.0;
                g.set(law.kind, spec.name, n).unwrap();
            }
        }
        let mut m = 0.0;
        for law in BUILTIN_LAWS {
            for (spec, v) in g.of(law.kind) {
                m += 1.0;
                assert_eq!(v, m, "{}.{}", law.name, spec.name);
            }
        }
        assert_eq!(m, 10.0, "2 + 5 + 3 gains");
        // The wire shape: law → gain → value, and back.
        let json = serde_json::to_string(&JointGains::paper(Scenario::Tracking, 0)).unwrap();
        assert!(
            json.starts_with(r#"{"pbvc1":{"k":150.0,"gamma":0.0013},"pbvc2":{"k1":180.0"#),
            "{json}"
        );
        let back: JointGains = serde_json::from_str(&json).unwrap();
        assert_eq!(back, JointGains::paper(Scenario::Tracking, 0));
        let json = serde_json::to_string(&g).unwrap();
        assert_eq!(serde_json::from_str::<JointGains>(&json).unwrap(), g);
        // Unknown, missing and repeated gains or laws are refused, with the names.
        let bad = [
            (
                json.replace(r#""gamma""#, r#""gama""#),
                "unknown field `gama`, expected one of k, gamma",
            ),
            (json.replace(r#","gamma":2.0"#, ""), "missing field `gamma`"),
            (
                json.replace(r#""pbvc1""#, r#""pd""#),
                "unknown field `pd`, expected one of pbvc1, pbvc2, torque",
            ),
            (
                json.replace(r#""gamma":2.0"#, r#""k":2.0"#),
                "duplicate field `k`",
            ),
            (
                json.replace(r#""gamma":2.0"#, r#""gamma":"x""#),
                "invalid type: string",
            ),
        ];
        for (text, want) in bad {
            let e = serde_json::from_str::<JointGains>(&text)
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{text}: {e}");
        }
        let no_torque = json.split(r#","torque""#).next().unwrap().to_string() + "}";
        let e = serde_json::from_str::<JointGains>(&no_torque)
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing field `torque`"), "{e}");
    }

    #[test]
    fn the_paper_motors_fastest_mode_is_its_electrical_one() {
        // Real eigenvalues (−1348, −256 /s): the electrical mode, a little slowed by
        // the back-EMF coupling, sets the pace.
        let rate = MOTOR.fastest_rate_per_s();
        assert!((rate - 1348.0).abs() < 1.0, "{rate}");
        assert!(rate < 1.0 / MOTOR.electrical_time_constant_s());
        assert!((MOTOR.joint_back_emf_v_s_per_rad() - 26.0).abs() < 1e-12);
        // A light rotor on a stiff winding: complex modes faster than R/L.
        let mut light = MOTOR;
        light.rotor_inertia = 1e-7;
        let rate = light.fastest_rate_per_s();
        assert!(rate > 1.0 / light.electrical_time_constant_s(), "{rate}");
    }
}
