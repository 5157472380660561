//! The header and the library agree on every struct a C law shares with them: a C
//! program built against `include/edrm.h` prints each struct's size and each field's
//! offset, and they must equal the `#[repr(C)]` structs' in `src/lib.rs`. A field added,
//! moved or retyped on one side only fails here, not as a law reading garbage.
//!
//! Its being here also makes `cargo test --workspace` build `libedrm.a` (cargo builds a
//! package's library, with all its crate types, for its integration tests), which the
//! stack's tests link the example C laws against (`tests/tests/stack/c_sdk.rs`).

use edrm::{EdrmGain, EdrmInput, EdrmLaw, EdrmSetup};
use std::mem::{offset_of, size_of};
use std::process::Command;

/// `(struct, field or "" for the size, bytes)` as Rust lays them out.
fn rust_layout() -> Vec<(String, String, usize)> {
    let mut v = Vec::new();
    macro_rules! layout {
        ($c:literal, $t:ty, [$($f:ident),*]) => {
            v.push(($c.to_string(), String::new(), size_of::<$t>()));
            $(v.push(($c.to_string(), stringify!($f).to_string(), offset_of!($t, $f)));)*
        };
    }
    layout!("edrm_input", EdrmInput, [t_s, q_rad, qd_rad_s, applied_v]);
    layout!("edrm_gain", EdrmGain, [name, unit, default_value, min, max]);
    layout!(
        "edrm_setup",
        EdrmSetup,
        [joint, period_s, scenario, gains, n_gains]
    );
    layout!(
        "edrm_law",
        EdrmLaw,
        [
            name,
            equation,
            gains,
            n_gains,
            create,
            step,
            export_state,
            import_state,
            shift_estimate,
            destroy
        ]
    );
    v
}

/// The C program that prints the same rows as the C compiler lays them out.
fn c_program(rows: &[(String, String, usize)]) -> String {
    let mut s = String::from(
        "#include <stddef.h>\n#include <stdio.h>\n#include \"edrm.h\"\nint main(void) {\n",
    );
    for (t, f, _) in rows {
        if f.is_empty() {
            s += &format!("    printf(\"{t}  %zu\\n\", sizeof({t}));\n");
        } else {
            s += &format!("    printf(\"{t} {f} %zu\\n\", offsetof({t}, {f}));\n");
        }
    }
    s + "    return 0;\n}\n"
}

#[test]
fn every_shared_struct_has_the_same_size_and_field_offsets_in_c_and_in_rust() {
    let rows = rust_layout();
    let dir = std::env::temp_dir().join(format!("edrm-abi-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let src = dir.join("abi.c");
    let exe = dir.join("abi");
    std::fs::write(&src, c_program(&rows)).unwrap();
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let built = Command::new(&cc)
        .args(["-std=c99", "-Wall", "-Werror", "-I"])
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/include"))
        .arg(&src)
        .arg("-o")
        .arg(&exe)
        .output()
        .unwrap_or_else(|e| panic!("running the C compiler {cc}: {e}"));
    assert!(
        built.status.success(),
        "{}",
        String::from_utf8_lossy(&built.stderr)
    );
    let out = Command::new(&exe).output().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let printed = String::from_utf8(out.stdout).unwrap();
    let expected: String = rows
        .iter()
        .map(|(t, f, n)| format!("{t} {f} {n}\n"))
        .collect();
    assert_eq!(printed, expected);
}
