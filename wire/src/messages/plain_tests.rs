use super::*;
use edrm_config::MAX_JOINTS;
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;
use std::mem::size_of;

#[test]
fn a_telemetry_law_name_reads_back_and_falls_back_to_the_code() {
    let mut f = [0xffu8; edrm_config::config::MAX_LAW_NAME];
    set_law_name(&mut f, "pid-bemf");
    assert_eq!(
        law_name_of(&f, edrm_config::config::external_code("pid-bemf")),
        "pid-bemf"
    );
    // A shorter name clears what a longer one left.
    set_law_name(&mut f, "pd");
    assert_eq!(law_name_of(&f, 0), "pd");
    // An empty field: the built-in law of the code, else "-".
    let empty = [0u8; edrm_config::config::MAX_LAW_NAME];
    assert_eq!(law_name_of(&empty, 2), "pbvc2");
    assert_eq!(law_name_of(&empty, 0), "-");
    // A full-length name has no NUL and still reads back whole.
    let long = "a".repeat(edrm_config::config::MAX_LAW_NAME);
    set_law_name(&mut f, &long);
    assert_eq!(law_name_of(&f, 0), long);
}

#[cfg(feature = "iceoryx2")]
#[test]
fn a_plain_message_is_named_as_its_iceoryx2_type() {
    use iceoryx2::service::static_config::message_type_details::{TypeDetail, TypeVariant};
    fn iox<T: ZeroCopySend>() -> String {
        TypeDetail::new::<T>(TypeVariant::FixedSize)
            .type_name()
            .to_string()
    }
    assert_eq!(Telemetry::NAME, iox::<Telemetry>());
    assert_eq!(EventMessage::NAME, iox::<EventMessage>());
    assert_eq!(Roster::NAME, iox::<Roster>());
    assert_eq!(JointState::NAME, iox::<JointState>());
    let mut e = EventMessage::new(3, 1.5, Severity::Info, "x");
    e.len = 1;
    let back: EventMessage = from_bytes(as_bytes(&e)).unwrap();
    assert_eq!((back.seq, back.t_s, back.text()), (3, 1.5, "x"));
    assert!(from_bytes::<EventMessage>(&as_bytes(&e)[1..]).is_none());
}

#[test]
fn wire_codes_go_both_ways_and_zero_is_none() {
    use edrm_config::config::{ClockMode, LawKind};
    for k in [ShadowKind::Standby, ShadowKind::Replacement] {
        assert_eq!(ShadowKind::from_code(k.code()), Some(k));
        assert_ne!(k.code(), 0, "0 means no shadow");
    }
    for m in [ClockMode::Realtime, ClockMode::Lockstep] {
        assert_eq!(mode_from_code(mode_code(m)), Some(m));
    }
    for l in [LawKind::Pbvc1, LawKind::Pbvc2, LawKind::Torque] {
        assert_eq!(law_from_code(law_code(l)), Some(l));
    }
    assert_eq!(ShadowKind::from_code(0), None);
    assert_eq!(mode_from_code(0), None);
    assert_eq!(ShadowKind::from_code(3), None);
    assert_eq!(mode_from_code(u32::MAX), None);
}

#[test]
fn plain_messages_have_no_padding() {
    assert_eq!(size_of::<HopStats>(), 4 * 8);
    let name = edrm_config::config::MAX_LAW_NAME;
    assert_eq!(
        size_of::<JointTelemetry>(),
        8 + 4 + 4 + 8 + 4 * 4 + 7 * 8 + 2 * name
    );
    assert_eq!(size_of::<SwapTelemetry>(), 6 * 4 + 2 * 8 + 4 * 8 + 2 * name);
    assert_eq!(
        size_of::<Telemetry>(),
        2 * 8
            + 4 * 4
            + 8
            + 14 * 8
            + 2 * TELEMETRY_HOPS * size_of::<HopStats>()
            + MAX_JOINTS * size_of::<JointTelemetry>()
            + size_of::<SwapTelemetry>()
    );
    assert_eq!(size_of::<EventMessage>(), 8 + 8 + 4 + 4 + 496);
    assert_eq!(size_of::<Roster>(), 2 * 8 + 4 * MAX_JOINTS * 8);
    assert_eq!(
        size_of::<JointState>(),
        8 + 8 + 4 + 4 + 4 * MAX_JOINTS * 8 + 9 * 8
    );
}

#[test]
fn a_message_survives_its_bytes() {
    let e = EventMessage::new(3, 1.5, Severity::Fault, "joint 0: swap done");
    let back: EventMessage = from_bytes(as_bytes(&e)).unwrap();
    assert_eq!(
        (back.seq, back.t_s, back.severity(), back.text()),
        (3, 1.5, Severity::Fault, "joint 0: swap done")
    );
    assert!(from_bytes::<EventMessage>(&as_bytes(&e)[1..]).is_none());
}

#[test]
fn severities_cross_the_wire_and_an_unknown_code_reads_as_a_fault() {
    for s in Severity::ALL {
        assert_eq!(Severity::from_code(s.code()), Some(s));
        assert_eq!(EventMessage::new(0, 0.0, s, "x").severity(), s);
    }
    let mut e = EventMessage::new(0, 0.0, Severity::Info, "x");
    e.severity = 99;
    assert_eq!(e.severity(), Severity::Fault);
    assert!(Severity::Fault.is_fault() && Severity::Security.is_fault());
    assert!(!Severity::Warning.is_fault() && !Severity::Info.is_fault());
}
