//! The stack's diagnostics on stderr, which must never take a process down: `eprintln!`
//! panics when stderr cannot be written (a full disk, `2>/dev/full`, a closed pipe),
//! and a panic in the supervisor's loop would abandon the arm. [`say!`] writes the line
//! and ignores a failure; the same facts are kept in the run's files.

/// Writes one line to stderr; a failure to write is ignored (never a panic).
pub fn line(args: std::fmt::Arguments<'_>) {
    use std::io::Write as _;
    let mut e = std::io::stderr().lock();
    let _ = e.write_fmt(args);
    let _ = e.write_all(b"\n");
}

/// `eprintln!` that never panics: see [`line`].
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::os::log::line(format_args!($($arg)*))
    };
}

/// Writes text to stdout (no newline added); a failure to write (a closed pipe: `| head`)
/// is ignored, so a run that is over never dies printing its result.
pub fn out(args: std::fmt::Arguments<'_>) {
    use std::io::Write as _;
    let mut o = std::io::stdout().lock();
    let _ = o.write_fmt(args);
    let _ = o.flush();
}

/// `println!` that never panics: see [`out`].
#[macro_export]
macro_rules! tell {
    () => {
        $crate::os::log::out(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::os::log::out(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` that never panics: see [`out`].
#[macro_export]
macro_rules! tell_raw {
    ($($arg:tt)*) => {
        $crate::os::log::out(format_args!($($arg)*))
    };
}
