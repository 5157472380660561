//! The supervisor: the command-line front end of the stack, one function per verb over
//! the crates that do the work.
//!
//! - [`commands`]: one function per verb; [`paper`]: the reproduction of Tables 4 and 6.
//! - The stack's runtime (the loop and the run's records) is the `runtime` crate, its
//!   flags `flags`, the control clients `client`, the figures `figures`, the terminal
//!   view `top`, replay `replay`, the benchmark `bench`, and the zenoh bridge `remote`
//!   (feature `zenoh`), each imported from where it lives.
#![forbid(unsafe_code)]

pub mod commands;
pub mod paper;
