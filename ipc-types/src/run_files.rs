//! The text files of a run that crates other than their writer read: their columns and
//! their one reader each. `runtime` writes them; the soak's checker, the bench and the
//! figures read them (`figures` knows no stack, so the format lives here, below both).

use std::collections::BTreeMap;

/// The header of `misses.csv`: a row per missed period — its number, its stamps on
/// CLOCK_MONOTONIC [ns], whether it was forwarded with a hold, and its cause
/// (`runtime::misses::MissCause::name`).
pub const MISSES_CSV_HEADER: &str =
    "period,deadline_ns,wake_ns,publish_ns,ctrl_recv_ns,ctrl_publish_ns,sup_recv_ns,forward_ns,held,cause";

/// Reads a `misses.csv`: each missed period and its cause. A line that is not
/// `period,…,cause` is an error naming it.
pub fn read_misses_csv(text: &str) -> Result<BTreeMap<u64, String>, String> {
    let mut out = BTreeMap::new();
    for line in text.lines().skip(1) {
        let cols: Vec<&str> = line.split(',').collect();
        let period = cols.first().and_then(|p| p.parse::<u64>().ok());
        let (Some(period), Some(cause)) = (period, cols.last()) else {
            return Err(format!("a line that is not `period,…,cause`: {line:?}"));
        };
        out.insert(period, cause.to_string());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_without_a_period_is_an_error_naming_it() {
        let e = read_misses_csv("period,cause\nx,plant_wake\n").unwrap_err();
        assert!(e.contains("\"x,plant_wake\""), "{e}");
        let ok = read_misses_csv(&format!(
            "{MISSES_CSV_HEADER}\n7,1,2,3,4,5,6,7,0,plant_wake\n"
        ));
        assert_eq!(
            ok.unwrap().into_iter().collect::<Vec<_>>(),
            vec![(7, "plant_wake".to_string())]
        );
    }
}
