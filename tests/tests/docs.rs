//! Every command of README.md and docs/GUIDE.md that the suite can run, run as the text
//! gives it (issue 41; as doc tests do for code): the lines of their `sh` blocks and the
//! `$ `-prompted lines of their output blocks, in the order written, each document in a
//! scratch directory of its own that has the tree's `examples/`, `sdk/`, `csdk/` and a
//! `target/release/` that holds the binaries this test command built. A command the
//! suite cannot run is left out by a rule that names why (a Python controller without
//! the SDK's venv, root, zenoh, minutes of benchmark, a file or a run the text does not
//! make), and the test prints each; every other command runs and must end as the text
//! says (its shown error, or success and the first words of its shown output).
//!
//! A test binary of its own, as the soak is: cargo runs test binaries one after another,
//! so its CPU-bound lockstep runs and replays never run beside the `stack` binary's
//! idle-class standbys (beside them a standby test held 75 of 202 periods in a fresh
//! clone's suite).
//!
//! What the test changes, and why: a realtime run lasts 1 s (5 s when it runs in the
//! background for the commands that talk to it) and takes the suite's miss bound
//! ([`MAX_MISS_FRACTION`]: the suite runs beside other stacks); run ids get a suffix of
//! this test process (another stack on this machine may be called `demo`); a command that
//! talks to a run first waits until that run answers (a person types it seconds later).
//! A realtime run whose output the text does not show may end `degraded` (exit 3) as
//! well as `healthy`: under the suite's load a debug build's swap to a new process has
//! stalled a loop past the plant's watchdog (found: 158 periods), which is the machine,
//! not the command; refused or failed (exit 2) is never accepted.

use std::collections::HashMap;
use std::io::Read as _;
use std::path::Path;
use std::path::PathBuf;
use std::process::Command;
use tests::*;

/// One command of a document.
#[derive(Debug, Clone)]
struct DocCommand {
    /// Where: `README.md:65`
    at: String,
    /// Its words, as the shell splits them
    words: Vec<String>,
    /// Ended with `&`
    background: bool,
    /// The output the text shows after it (`$ ` lines only)
    shown: Vec<String>,
}

/// `line` split into words as the shell would: quotes removed, a backslash escaping the
/// next character, a `#` comment ended.
fn shell_words(line: &str) -> Vec<String> {
    let (mut words, mut w, mut in_word) = (Vec::new(), String::new(), false);
    let (mut single, mut double) = (false, false);
    let mut chars = line.chars();
    while let Some(c) = chars.next() {
        match c {
            '\'' if !double => (single, in_word) = (!single, true),
            '"' if !single => (double, in_word) = (!double, true),
            '\\' if !single => {
                if let Some(n) = chars.next() {
                    w.push(n);
                    in_word = true;
                }
            }
            '#' if !single && !double && !in_word => break,
            c if c.is_whitespace() && !single && !double => {
                if in_word {
                    words.push(std::mem::take(&mut w));
                    in_word = false;
                }
            }
            c => {
                w.push(c);
                in_word = true;
            }
        }
    }
    if in_word {
        words.push(w);
    }
    words
}

/// The commands of document `name` (its text `text`), in order; `S=VALUE` lines are
/// expanded where `$S` is used.
fn doc_commands(name: &str, text: &str) -> Vec<DocCommand> {
    let mut out = Vec::new();
    let mut vars: HashMap<String, String> = HashMap::new();
    let (mut fence, mut sh) = (false, false);
    let lines: Vec<&str> = text.lines().collect();
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        let at = format!("{name}:{}", i + 1);
        i += 1;
        if let Some(info) = line.trim_start().strip_prefix("```") {
            (fence, sh) = (!fence, !fence && matches!(info.trim(), "sh" | "bash"));
            continue;
        }
        if !fence {
            continue;
        }
        let (mut logical, prompted) = match line.strip_prefix("$ ") {
            Some(rest) => (rest.to_string(), true),
            None if sh => (line.to_string(), false),
            None => continue,
        };
        while logical.trim_end().ends_with('\\') && i < lines.len() {
            logical = format!("{} {}", logical.trim_end().trim_end_matches('\\'), lines[i]);
            i += 1;
        }
        let mut shown = Vec::new();
        if prompted {
            while i < lines.len() && !lines[i].starts_with("$ ") && !lines[i].starts_with("```") {
                shown.push(lines[i].to_string());
                i += 1;
            }
        }
        let words: Vec<String> = shell_words(&logical)
            .into_iter()
            .map(|w| match w.strip_prefix('$') {
                Some(v) if vars.contains_key(v) => vars[v].clone(),
                _ => w,
            })
            .collect();
        if let [one] = words.as_slice() {
            if let Some((k, v)) = one.split_once('=') {
                vars.insert(k.to_string(), v.to_string());
                continue;
            }
        }
        for part in words.split(|w| w == "&&") {
            let mut part = part.to_vec();
            let background = part.last().is_some_and(|w| w == "&");
            if background {
                part.pop();
            }
            if !part.is_empty() {
                out.push(DocCommand {
                    at: at.clone(),
                    words: part,
                    background,
                    shown: shown.clone(),
                });
            }
        }
    }
    out
}

/// The supervisor's verb of `words` (none: not a supervisor command).
fn verb(words: &[String]) -> Option<&str> {
    let first = words.first()?;
    (first == "supervisor" || first.ends_with("/supervisor"))
        .then(|| words.get(1).map(String::as_str))?
}

/// The value after `flag` in `words`.
fn value_of<'a>(words: &'a [String], flag: &str) -> Option<&'a str> {
    words
        .iter()
        .position(|w| w == flag)
        .and_then(|k| words.get(k + 1))
        .map(String::as_str)
}

/// Why `c` is not run here, if it is not (`dir`: the document's directory as it is now;
/// `live`: the run ids the text started in the background; `earlier`: commands run by
/// an earlier document).
fn why_not(
    c: &DocCommand,
    dir: &Path,
    live: &HashMap<String, String>,
    earlier: &[Vec<String>],
) -> Option<String> {
    let w = &c.words;
    let has = |s: &str| w.iter().any(|x| x.contains(s));
    let first = w[0].as_str();
    if first == "cargo" {
        return Some("a cargo build or the test command itself (.ci/run runs it)".into());
    }
    if first == "cc" {
        return Some("a C compile (c_sdk's test compiles and runs this example)".into());
    }
    if has(".venv") || has(".py") || first.starts_with("python") {
        return Some("a Python controller or the SDK's venv (.ci/run makes the venv; sdk/python/tests run these)".into());
    }
    if has("<") || has("…") {
        return Some("a placeholder or an elided path in the text".into());
    }
    if has("--zenoh") {
        return Some("zenoh (the zenoh build's remote tests)".into());
    }
    if ["setpriv", "sudo", "systemctl", "mkdir", "kill"].contains(&first) || has("--rt-priority") {
        return Some("root, the system's set-up or another user's configuration".into());
    }
    if earlier.iter().any(|e| e[1..] == w[1..]) {
        return Some("the same command as README.md's, run by its test".into());
    }
    let v = verb(w);
    match v {
        None => return Some(format!("not a supervisor command ({first})")),
        Some("bench") if !has("--help") => {
            return Some(
                "a benchmark: minutes of measurement (realtime's bench test runs a short one)"
                    .into(),
            )
        }
        Some("soak") => return Some("the chaos soak (the soak binary's test)".into()),
        Some("simulate") if has("--paper") => {
            return Some("every case of the paper, CPU-bound for seconds: lockstep::simulate_paper_prints_… runs `simulate --paper --out DIR` and checks each case".into())
        }
        Some("doctor") => {
            return Some("measures this box for 7 s, with stack runs at 10 kHz under SCHED_FIFO that starve the suite's idle-class standbys (host.rs runs doctor with a short timer)".into())
        }
        Some("top") => {
            return Some("an interactive terminal view (`top --once` is tested in observe)".into())
        }
        Some("swap" | "status") => match value_of(w, "--run-id") {
            Some(id) if live.contains_key(id) => {}
            id => {
                return Some(format!(
                    "talks to a run the text does not start here ({})",
                    id.unwrap_or("none")
                ))
            }
        },
        _ => {}
    }
    // Files it reads must be there (those it writes need not).
    for (k, word) in w.iter().enumerate().skip(2) {
        if k > 0 && ["--out", "--record"].contains(&w[k - 1].as_str()) {
            continue;
        }
        let path = word
            .split_once("=\"")
            .map_or(word.as_str(), |(_, p)| p.trim_end_matches('"'));
        let looks =
            path.contains('/') || [".toml", ".mcap", ".key"].iter().any(|e| path.ends_with(e));
        if looks && !path.starts_with('-') && !dir.join(path).exists() {
            return Some(format!("reads {path}, which the text does not make"));
        }
    }
    None
}

/// A scratch directory laid out as the tree: the examples, SDKs and a `target/release`
/// (and `target/debug`) holding the binaries under test.
fn doc_dir(tag: &str) -> PathBuf {
    let dir = scratch(tag);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for d in ["examples", "sdk", "csdk"] {
        std::os::unix::fs::symlink(root.join(d), dir.join(d)).unwrap();
    }
    let bins = bin("supervisor").parent().unwrap().to_path_buf();
    std::fs::create_dir_all(dir.join("target")).unwrap();
    for p in ["release", "debug"] {
        std::os::unix::fs::symlink(&bins, dir.join("target").join(p)).unwrap();
    }
    dir
}

/// Whether `words` start a realtime stack run (not lockstep, not `--help`): the runs
/// this test shortens, and which may end degraded under the suite's load.
fn is_realtime_run(words: &[String]) -> bool {
    verb(words) == Some("run")
        && value_of(words, "--mode") != Some("lockstep")
        && !words.iter().any(|x| x == "--help")
}

/// `c`'s words as this test runs them (see the module's text).
fn as_run(c: &DocCommand, ids: &mut HashMap<String, String>) -> Vec<String> {
    let mut w = c.words.clone();
    w[0] = bin("supervisor").display().to_string();
    for k in 1..w.len() {
        if w[k - 1] == "--run-id" {
            let id = ids.entry(w[k].clone()).or_insert_with(|| run_id(&w[k]));
            w[k] = id.clone();
        }
    }
    if is_realtime_run(&c.words) {
        let secs = if c.background { "5" } else { "1" };
        match w.iter().position(|x| x == "--duration") {
            Some(k) => w[k + 1] = secs.into(),
            None => w.extend(["--duration".into(), secs.into()]),
        }
        w.extend(["--max-miss-fraction".into(), MAX_MISS_FRACTION.into()]);
    }
    w
}

/// The words of a shown output line to look for in the real one: up to its first digit,
/// `;` or `…` (run ids, counts and times differ).
fn shown_prefix(line: &str) -> &str {
    let end = line
        .find(|c: char| c.is_ascii_digit() || c == ';' || c == '…')
        .unwrap_or(line.len());
    line[..end].trim_end()
}

/// Runs document `name`'s commands as its reader would; returns (ran, left out with why).
fn run_doc(name: &str, earlier: &[Vec<String>]) -> (Vec<String>, Vec<(String, String)>) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let text = std::fs::read_to_string(root.join(name)).unwrap();
    let dir = doc_dir(&name.replace(['/', '.'], "-"));
    let (mut ran, mut skipped) = (Vec::new(), Vec::new());
    let mut ids: HashMap<String, String> = HashMap::new();
    let mut live: HashMap<String, String> = HashMap::new();
    let mut background: Vec<(String, std::process::Child)> = Vec::new();
    // A background run that ended already (refused, failed) is reported with its words.
    let still_running = |background: &mut Vec<(String, std::process::Child)>| {
        for (at, child) in background.iter_mut() {
            if child.try_wait().unwrap().is_some() {
                let mut out = String::new();
                for pipe in [
                    child
                        .stdout
                        .take()
                        .map(|p| Box::new(p) as Box<dyn std::io::Read>),
                    child
                        .stderr
                        .take()
                        .map(|p| Box::new(p) as Box<dyn std::io::Read>),
                ]
                .into_iter()
                .flatten()
                {
                    let mut pipe = pipe;
                    let _ = pipe.read_to_string(&mut out);
                }
                panic!("{at} (in the background) ended early: {out}");
            }
        }
    };
    for c in doc_commands(name, &text) {
        if let Some(why) = why_not(&c, &dir, &live, earlier) {
            skipped.push((format!("{}: {}", c.at, c.words.join(" ")), why));
            continue;
        }
        let words = as_run(&c, &mut ids);
        let mut cmd = Command::new(&words[0]);
        cmd.args(&words[1..]).current_dir(&dir);
        if c.background {
            let id = value_of(&c.words, "--run-id").expect("a background run has a run id");
            live.insert(id.to_string(), ids[id].clone());
            background.push((c.at.clone(), spawn_captured(cmd)));
            ran.push(c.at.clone());
            continue;
        }
        // A command that talks to a run (or lists them) waits until the run answers.
        match value_of(&c.words, "--run-id") {
            Some(id) if live.contains_key(id) && verb(&c.words) != Some("run") => {
                still_running(&mut background);
                wait_running(&live[id]);
            }
            _ if verb(&c.words) == Some("list") => {
                still_running(&mut background);
                live.values().for_each(|id| wait_running(id));
            }
            _ => {}
        }
        let o = cmd.output().unwrap();
        let (stdout, stderr) = (
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr),
        );
        let what = format!(
            "{} ({})\nstdout:\n{stdout}\nstderr:\n{stderr}",
            c.at,
            words.join(" ")
        );
        let error = c.shown.iter().find(|l| {
            l.starts_with("supervisor: error") || l.starts_with("supervisor: the difference")
        });
        match error {
            Some(e) => {
                assert!(!o.status.success(), "{what}: the text shows it failing");
                assert!(
                    stderr.contains(shown_prefix(e)),
                    "{what}: the text shows {e:?}"
                );
            }
            None => {
                let may_degrade = is_realtime_run(&c.words) && c.shown.is_empty();
                let ended = o.status.success() || (may_degrade && o.status.code() == Some(3));
                assert!(ended, "{what}");
                if let Some(first) = c.shown.first().filter(|l| !l.trim().is_empty()) {
                    let want = shown_prefix(first);
                    assert!(
                        stdout.contains(want) || stderr.contains(want),
                        "{what}: the text shows {first:?}"
                    );
                }
                if verb(&c.words) == Some("list") {
                    for id in live.values() {
                        assert!(stdout.contains(id.as_str()), "{what}: {id} not listed");
                    }
                }
            }
        }
        ran.push(c.at.clone());
    }
    for (at, child) in background {
        let o = child.wait_with_output().unwrap();
        assert!(
            matches!(o.status.code(), Some(0 | 3)),
            "{at} (in the background): {o:?}"
        );
    }
    for id in live.values() {
        assert_no_leftovers(id);
    }
    (ran, skipped)
}

/// The commands README.md's test runs (the GUIDE's test leaves out the same ones).
fn readme_commands() -> Vec<Vec<String>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let text = std::fs::read_to_string(root.join("README.md")).unwrap();
    let none = HashMap::new();
    let dir = doc_dir("readme-scan");
    doc_commands("README.md", &text)
        .into_iter()
        .filter(|c| verb(&c.words).is_some() && why_not(c, &dir, &none, &[]).is_none())
        .map(|c| c.words)
        .collect()
}

fn report(name: &str, ran: &[String], skipped: &[(String, String)]) {
    println!("{name}: ran {} commands ({})", ran.len(), ran.join(", "));
    for (c, why) in skipped {
        println!("  not run: {c}\n    because {why}");
    }
}

#[test]
fn every_command_of_the_readme_that_the_suite_can_run_runs_as_written() {
    let (ran, skipped) = run_doc("README.md", &[]);
    report("README.md", &ran, &skipped);
    // The main job, the tour's runs, a plot, status, list and a swap of a live run, a
    // replay of a recording, doctor: a test that left all of them out would prove nothing.
    assert!(ran.len() >= 10, "only {} README commands ran", ran.len());
}

#[test]
fn every_command_of_the_guide_that_the_suite_can_run_runs_as_written() {
    let (ran, skipped) = run_doc("docs/GUIDE.md", &readme_commands());
    report("docs/GUIDE.md", &ran, &skipped);
    assert!(ran.len() >= 5, "only {} GUIDE commands ran", ran.len());
}

#[test]
fn the_docs_commands_are_split_as_the_shell_splits_them() {
    assert_eq!(
        shell_words(r#"$S run --set 'joints[0].exec="./p.py"' --x "a b" # comment"#),
        [
            "$S",
            "run",
            "--set",
            r#"joints[0].exec="./p.py""#,
            "--x",
            "a b"
        ]
    );
    let text = "```sh\nS=./target/release/supervisor\n$S run --record out/r.mcap && \\\n  $S replay out/r.mcap &\n```\n```\n$ supervisor plot out/run\ndrew 5 figures\n```\n";
    let c = doc_commands("X.md", text);
    let words: Vec<String> = c.iter().map(|c| c.words.join(" ")).collect();
    assert_eq!(
        words,
        [
            "./target/release/supervisor run --record out/r.mcap",
            "./target/release/supervisor replay out/r.mcap",
            "supervisor plot out/run"
        ]
    );
    assert_eq!(
        c.iter().map(|c| c.background).collect::<Vec<_>>(),
        [false, true, false]
    );
    assert_eq!(c[2].shown, ["drew 5 figures"]);
    assert_eq!(c[0].at, "X.md:3");
}
