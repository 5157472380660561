//! Properties of the workspace's source (issue 40): the raw `unsafe` blocks are few and
//! each says why it is sound. Clippy's `undocumented_unsafe_blocks` checks the comment
//! where it compiles the code; this counts them across every crate, tests included.

use std::path::{Path, PathBuf};

/// The most raw `unsafe { … }` blocks the workspace may hold (issue 40: ≤ 10). Each one
/// is an argument a reader must check by hand: a new one replaces an old one, or this
/// bound and its reason change in review.
const MAX_UNSAFE_BLOCKS: usize = 10;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let name = e.file_name();
        if p.is_dir() {
            if name != "target" && !name.to_string_lossy().starts_with('.') {
                rust_files(&p, out);
            }
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Each raw `unsafe {` block (outside line comments) with where it is and whether a
/// `// SAFETY:` comment sits in the comment lines right above its statement.
fn unsafe_blocks(root: &Path) -> Vec<(String, bool)> {
    let mut files = Vec::new();
    rust_files(root, &mut files);
    // Spelt in two so that this file's own pattern is not a match.
    let pattern = format!("{} {{", "unsafe");
    let mut found = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        for (i, line) in lines.iter().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            if !code.contains(&pattern) {
                continue;
            }
            let above = lines[..i]
                .iter()
                .rev()
                .take_while(|l| l.trim_start().starts_with("//"))
                .any(|l| l.contains("SAFETY:"));
            let at = format!("{}:{}", f.strip_prefix(root).unwrap().display(), i + 1);
            found.push((at, above));
        }
    }
    found.sort();
    found
}

#[test]
fn the_workspace_holds_at_most_ten_unsafe_blocks_each_with_its_safety_argument() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let blocks = unsafe_blocks(root);
    let listed: Vec<&str> = blocks.iter().map(|(at, _)| at.as_str()).collect();
    assert!(
        !blocks.is_empty(),
        "the scan found no unsafe block at all: is {} the workspace?",
        root.display()
    );
    assert!(
        blocks.len() <= MAX_UNSAFE_BLOCKS,
        "{} raw unsafe blocks, at most {MAX_UNSAFE_BLOCKS}: {listed:#?}",
        blocks.len()
    );
    let bare: Vec<&str> = blocks
        .iter()
        .filter(|(_, ok)| !ok)
        .map(|(at, _)| at.as_str())
        .collect();
    assert!(
        bare.is_empty(),
        "unsafe blocks without a SAFETY comment: {bare:#?}"
    );
}
