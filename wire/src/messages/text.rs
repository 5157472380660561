//! Text in fixed byte fields: how every message carries a name, a path or a sentence.

use super::law_from_code;

/// Copies `s` into a fixed byte field, returning the length used (truncated at a
/// character boundary if it does not fit).
pub fn write_text(field: &mut [u8], s: &str) -> u32 {
    let mut n = s.len().min(field.len());
    while !s.is_char_boundary(n) {
        n -= 1;
    }
    field[..n].copy_from_slice(&s.as_bytes()[..n]);
    n as u32
}

/// Copies `s` into a fixed byte field whole, returning the length used; an error (never a
/// truncation) when it does not fit, naming `what` and the limit.
pub fn write_text_exact(field: &mut [u8], s: &str, what: &str) -> Result<u32, String> {
    if s.len() > field.len() {
        return Err(format!(
            "{what} is {} bytes long; at most {} fit in a control request",
            s.len(),
            field.len()
        ));
    }
    field[..s.len()].copy_from_slice(s.as_bytes());
    Ok(s.len() as u32)
}

/// The text of a fixed byte field of length `len`, if the length fits the field and the
/// bytes are UTF-8 (a request that does not is refused, not guessed at).
pub fn read_text_exact(field: &[u8], len: u32) -> Option<String> {
    let bytes = field.get(..len as usize)?;
    String::from_utf8(bytes.to_vec()).ok()
}

/// The text of a fixed byte field of length `len`.
pub fn read_text(field: &[u8], len: u32) -> String {
    String::from_utf8_lossy(&field[..(len as usize).min(field.len())]).into_owned()
}

/// Writes law name `name` into a [`JointTelemetry`] name field, NUL-padded (no
/// allocation: the loop's snapshot uses it).
pub fn set_law_name(field: &mut [u8; edrm_config::config::MAX_LAW_NAME], name: &str) {
    let n = name.len().min(field.len());
    field[..n].copy_from_slice(&name.as_bytes()[..n]);
    field[n..].fill(0);
}

/// The law name in a [`JointTelemetry`] name field; for a field left empty, the name
/// of the built-in law of `code`, or `-`.
pub fn law_name_of(field: &[u8; edrm_config::config::MAX_LAW_NAME], code: u32) -> String {
    let n = field.iter().position(|&b| b == 0).unwrap_or(field.len());
    match std::str::from_utf8(&field[..n]) {
        Ok(s) if !s.is_empty() => s.to_string(),
        _ => law_from_code(code).map_or("-", |l| l.name()).to_string(),
    }
}
