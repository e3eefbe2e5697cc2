//! The Python nodes of the tests, as a user runs them: the examples of `examples/python/`,
//! attached to a real mission with the module `oats schema python` generates, each ended by its
//! guard if the test fails first.

use super::Proc;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// `oats schema python` into `module` (made if need be): where the examples import it from
/// (`OATS_SCHEMA_DIR`).
pub fn schema_module(module: &Path) -> PathBuf {
    std::fs::create_dir_all(module).unwrap();
    let (code, _, err) = super::run(&[
        "schema",
        "python",
        "--out",
        &module.join("oats_schema.py").to_string_lossy(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    module.to_path_buf()
}

/// A Python node this test started (ended by its guard if the test fails first).
pub struct Node {
    pub proc: Proc,
    /// Its first line (`subscribed`, or `ready <CLOCK_MONOTONIC ns>`).
    pub first: String,
}

impl Node {
    /// SIGKILL, as a crash would end it (the guard reaps it).
    pub fn kill(&self) {
        self.proc.signal(libc::SIGKILL);
    }

    /// When it was about to open its publisher (the stamp its ready line carries),
    /// CLOCK_MONOTONIC ns.
    pub fn ready_ns(&self) -> u64 {
        self.first
            .split_whitespace()
            .nth(1)
            .and_then(|n| n.parse().ok())
            .expect("ready NS")
    }

    /// Its stdout lines after the first, once it exited successfully.
    pub fn lines(self) -> Vec<String> {
        let (status, lines, stderr) = self.proc.wait(Duration::from_secs(120));
        assert!(status.success(), "{status}: {stderr}");
        lines
    }
}

/// A Python command with the venv's interpreter, `module` importable as the examples import
/// it (`OATS_SCHEMA_DIR`), and no bytecode written into the source tree.
pub fn python(module: &Path) -> Command {
    let mut cmd = Command::new(super::python::python());
    cmd.env("OATS_SCHEMA_DIR", module)
        .env("PYTHONDONTWRITEBYTECODE", "1");
    cmd
}

/// Starts `examples/python/<example> args` (with `env`) with the module of `module`; returns
/// it once it printed a first line starting with `first` (subscribed, or its publisher open).
pub fn example_with(
    example: &str,
    module: &Path,
    args: &[&str],
    env: &[(&str, &Path)],
    first: &str,
) -> Node {
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/python")
        .join(example);
    let mut cmd = python(module);
    cmd.arg(&script).args(args).envs(env.iter().copied());
    let mut proc = Proc::spawn(cmd);
    let line = proc.wait_for(
        &format!("{example}'s first line"),
        Duration::from_secs(60),
        |_| true,
    );
    assert!(
        line.starts_with(first),
        "{example}: its first line is {line:?}"
    );
    Node { proc, first: line }
}

pub fn example(example: &str, module: &Path, args: &[&str], first: &str) -> Node {
    example_with(example, module, args, &[], first)
}

/// The node's last line, parsed, once it exited successfully.
pub fn finished(node: Node) -> serde_json::Value {
    let lines = node.lines();
    let last = lines.last().cloned().unwrap_or_default();
    serde_json::from_str(&last).unwrap_or_else(|e| panic!("{e}: {last}"))
}

/// `oats start MISSION --wait-external --quiet --json --out RUN extra`, once its run folder
/// holds the files a node attaches with.
pub fn start_waiting(mission: &Path, run_dir: &Path, extra: &[&str]) -> Proc {
    let mission = mission.to_string_lossy();
    let out = run_dir.to_string_lossy();
    let mut args = vec![
        "start",
        &mission,
        "--wait-external",
        "--json",
        "--out",
        &out,
    ];
    args.extend_from_slice(extra);
    let launcher = Proc::start(&args);
    super::eventually("the run folder's schema", Duration::from_secs(30), || {
        run_dir.join("config/schema.json").is_file().then_some(())
    });
    launcher
}
