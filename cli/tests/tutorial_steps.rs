//! The steps of `docs/tutorial.md`, in the order a reader takes them: a
//! fenced block `LANG file=NAME` writes the file `NAME` (a later block of
//! the same name replaces it), a `sh tested` block runs its commands with
//! `sh -e` in the directory of those files, with `hilc` on the `PATH`, and
//! must exit 0 (`status=N`: with N). `slow` marks a block that paces
//! against the wall clock: it runs in the slow tier only.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

pub enum Step {
    File {
        path: String,
        text: String,
    },
    Shell {
        script: String,
        status: i32,
        slow: bool,
    },
}

/// One step with the line of its opening fence, for messages.
pub struct Located {
    pub line: usize,
    pub step: Step,
}

/// Every step of the tutorial. A `sh` block without `tested` fails the
/// test: each command a reader is told to type is run.
pub fn steps() -> Vec<Located> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/tutorial.md");
    let text = std::fs::read_to_string(&path).expect("docs/tutorial.md");
    let mut out = Vec::new();
    let mut open: Option<(usize, Vec<String>, String)> = None;
    for (i, line) in text.lines().enumerate() {
        let fence = line.trim_start().strip_prefix("```");
        match (&mut open, fence) {
            (None, Some(info)) => {
                open = Some((
                    i + 1,
                    info.split_whitespace().map(String::from).collect(),
                    String::new(),
                ));
            }
            (Some(_), Some(rest)) if rest.trim().is_empty() => {
                let (line, info, body) = open.take().expect("open block");
                if let Some(step) = step_of(line, &info, body) {
                    out.push(Located { line, step });
                }
            }
            (Some((_, _, body)), _) => {
                body.push_str(line);
                body.push('\n');
            }
            (None, None) => {}
        }
    }
    assert!(open.is_none(), "tutorial.md: a fenced block is not closed");
    out
}

fn step_of(line: usize, info: &[String], body: String) -> Option<Step> {
    if let Some(path) = info.iter().find_map(|w| w.strip_prefix("file=")) {
        return Some(Step::File {
            path: path.to_string(),
            text: body,
        });
    }
    if info.first().map(String::as_str) != Some("sh") {
        return None;
    }
    assert!(
        info.iter().any(|w| w == "tested"),
        "tutorial.md:{line}: a `sh` block is marked neither `tested` nor as a file"
    );
    let status = info
        .iter()
        .find_map(|w| w.strip_prefix("status="))
        .map_or(0, |s| s.parse().expect("status=N"));
    Some(Step::Shell {
        script: body,
        status,
        slow: info.iter().any(|w| w == "slow"),
    })
}

/// A fresh directory for one tier's run of the tutorial.
pub fn scratch(tier: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hilc-tutorial-{}-{tier}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// Writes every file step and runs the shell steps `run` selects, in
/// order; `edit` may rewrite a script before it runs. Returns how many
/// shell steps ran.
pub fn follow(dir: &Path, run: impl Fn(bool) -> bool, edit: impl Fn(&str) -> String) -> usize {
    let bin = Path::new(env!("CARGO_BIN_EXE_hilc"))
        .parent()
        .expect("the binary's directory")
        .to_path_buf();
    let path = std::env::join_paths(std::iter::once(bin).chain(std::env::split_paths(
        &std::env::var_os("PATH").unwrap_or_default(),
    )))
    .expect("PATH");
    let mut ran = 0;
    for Located { line, step } in steps() {
        match step {
            Step::File { path, text } => {
                std::fs::write(dir.join(&path), text).expect("write a tutorial file");
            }
            Step::Shell {
                script,
                status,
                slow,
            } => {
                if !run(slow) {
                    continue;
                }
                let script = edit(&script);
                let mut cmd = Command::new("sh");
                cmd.arg("-e")
                    .arg("-c")
                    .arg(&script)
                    .current_dir(dir)
                    .env("PATH", &path)
                    .stdout(Stdio::piped())
                    .stderr(Stdio::piped());
                // Its own process group, so that a background command the
                // script started cannot outlive a failed script.
                #[cfg(unix)]
                std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
                let child = cmd.spawn().expect("sh runs");
                #[cfg(unix)]
                let group = child.id();
                let out = child.wait_with_output().expect("sh ends");
                #[cfg(unix)]
                // SAFETY: signalling a process group this test created has
                // no memory-safety preconditions.
                unsafe {
                    libc::kill(-(group as i32), libc::SIGTERM);
                }
                assert_eq!(
                    out.status.code(),
                    Some(status),
                    "tutorial.md:{line}: expected exit status {status} from\n{script}\nstdout:\n{}\nstderr:\n{}",
                    String::from_utf8_lossy(&out.stdout),
                    String::from_utf8_lossy(&out.stderr)
                );
                ran += 1;
            }
        }
    }
    ran
}
