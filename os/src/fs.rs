//! What the stack asks of the file system.

/// Whether `path` is a regular file some execute bit is set on.
pub fn is_executable(path: &std::path::Path) -> bool {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// The files cargo's dep-info for `artifact` lists that are newer than `artifact`, in
/// its order: the artifact is stale, built from what is no longer the source. The
/// dep-info is `dep_info` (cargo writes `target/<profile>/NAME.d` beside each binary it
/// builds: `OUT: SRC SRC …`, a space in a path escaped as `\ `); it lists the `.rs`
/// files and what they embed (`include_str!`). Empty when the artifact is as new as
/// every source, or when either file is missing or unreadable (an installed binary has
/// no dep-info: nothing to compare).
pub fn newer_sources(
    artifact: &std::path::Path,
    dep_info: &std::path::Path,
) -> Vec<std::path::PathBuf> {
    let Ok(made) = std::fs::metadata(artifact).and_then(|m| m.modified()) else {
        return Vec::new();
    };
    let Ok(text) = std::fs::read_to_string(dep_info) else {
        return Vec::new();
    };
    dep_info_sources(&text)
        .into_iter()
        .filter(|src| {
            std::fs::metadata(src)
                .and_then(|m| m.modified())
                .is_ok_and(|t| t > made)
        })
        .collect()
}

/// The source files a dep-info file's first line lists for its artifact.
fn dep_info_sources(dep_info: &str) -> Vec<std::path::PathBuf> {
    let Some((_, deps)) = dep_info.lines().next().and_then(|l| l.split_once(": ")) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut chars = deps.chars();
    while let Some(c) = chars.next() {
        match c {
            '\\' => cur.extend(chars.next()),
            ' ' => {
                if !cur.is_empty() {
                    out.push(std::path::PathBuf::from(std::mem::take(&mut cur)));
                }
            }
            c => cur.push(c),
        }
    }
    if !cur.is_empty() {
        out.push(std::path::PathBuf::from(cur));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dep_info_line_lists_its_sources_with_escaped_spaces() {
        let d = "/t/plant: /w/a.rs /w/my\\ dir/b.rs /w/c.rs\n\n/w/a.rs:\n";
        let got = dep_info_sources(d);
        let want: Vec<std::path::PathBuf> = ["/w/a.rs", "/w/my dir/b.rs", "/w/c.rs"]
            .iter()
            .map(Into::into)
            .collect();
        assert_eq!(got, want);
        assert!(dep_info_sources("").is_empty());
        assert!(dep_info_sources("no colon here").is_empty());
    }

    #[test]
    fn an_artifact_older_than_a_source_it_lists_is_stale_and_names_it() {
        let dir = std::env::temp_dir().join(format!("edrm-os-fs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (exe, src, d) = (dir.join("plant"), dir.join("a.rs"), dir.join("plant.d"));
        std::fs::write(&exe, "").unwrap();
        std::fs::write(&src, "").unwrap();
        std::fs::write(&d, format!("{}: {}\n", exe.display(), src.display())).unwrap();
        let at = |secs: u64| std::time::UNIX_EPOCH + std::time::Duration::from_secs(secs);
        let touch = |p: &std::path::Path, secs: u64| {
            let f = std::fs::File::options().write(true).open(p).unwrap();
            f.set_modified(at(secs)).unwrap();
        };
        let urdf = dir.join("arm.urdf");
        std::fs::write(&urdf, "").unwrap();
        let listed = format!("{}: {} {}\n", exe.display(), src.display(), urdf.display());
        std::fs::write(&d, listed).unwrap();
        touch(&exe, 2_000_000_000);
        touch(&src, 1_000_000_000);
        touch(&urdf, 1_000_000_000);
        assert!(newer_sources(&exe, &d).is_empty());
        touch(&urdf, 2_000_000_001);
        assert_eq!(newer_sources(&exe, &d), vec![urdf.clone()]);
        touch(&src, 2_000_000_002);
        assert_eq!(newer_sources(&exe, &d), vec![src.clone(), urdf.clone()]);
        // No dep-info (an installed binary): nothing to compare.
        assert!(newer_sources(&exe, &dir.join("missing.d")).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
