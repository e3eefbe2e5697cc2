//! `oats bench faults`: the fault campaign, run against this very binary as a careless or
//! hostile user would: SIGKILL of every service at random ticks of a lockstep mission (the
//! digest must not change), Ctrl-C at random moments (nothing may be left behind), mutated
//! mission files (no panic, every rejection located) and flipped bytes in a flight log (every
//! one found, its record named). One line per campaign and a JSON summary; exit 1 if any
//! trial failed.

use crate::sys::exit::Failure;
use clap::Args;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Args)]
pub struct FaultsArgs {
    /// SIGKILLs, spread over the five services, each at a random tick of a lockstep mission
    #[arg(long, default_value_t = 100)]
    kills: usize,
    /// Ctrl-Cs, each at a random moment of a mission's first `--interrupt-window` seconds
    #[arg(long, default_value_t = 100)]
    interrupts: usize,
    /// Latest moment of a Ctrl-C, seconds after the start
    #[arg(long, default_value_t = 3.0)]
    interrupt_window: f64,
    /// Mutated mission files checked by `oats config`
    #[arg(long, default_value_t = 300)]
    mutations: usize,
    /// Random byte flips in a flight log, each checked by `oats replay --check`
    #[arg(long, default_value_t = 20)]
    flips: usize,
    /// Simulated seconds of the killed missions
    #[arg(long, default_value_t = 60.0)]
    duration: f64,
    /// Seed of the campaign's random choices
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print the summary as JSON
    #[arg(long)]
    json: bool,
}

/// What one campaign found: trials, those that failed, and the first failures' stories.
#[derive(Default, serde::Serialize)]
struct Tally {
    trials: usize,
    failed: usize,
    examples: Vec<String>,
}

impl Tally {
    fn record(&mut self, outcome: Result<(), String>) {
        self.trials += 1;
        if let Err(why) = outcome {
            self.failed += 1;
            if self.examples.len() < 5 {
                self.examples.push(why);
            }
        }
    }
}

pub fn run(a: FaultsArgs) -> Result<(), Failure> {
    if !(a.interrupt_window.is_finite() && a.interrupt_window > 0.0) {
        return Err(Failure::usage(format!(
            "--interrupt-window {}: expected a positive number of seconds",
            a.interrupt_window
        )));
    }
    if !(a.duration.is_finite() && a.duration >= 1.0 && a.duration <= 3600.0) {
        return Err(Failure::usage(format!(
            "--duration {}: expected 1 to 3600 seconds",
            a.duration
        )));
    }
    let exe = std::env::current_exe().map_err(Failure::runtime)?;
    let work = Workspace::new()?;
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    let t0 = Instant::now();
    let kills = kill_campaign(&exe, &work, &a, &mut rng)?;
    report("kill -9 at a random tick, digest unchanged", &kills, t0);
    let t0 = Instant::now();
    let interrupts = interrupt_campaign(&exe, &work, &a, &mut rng);
    report("Ctrl-C at a random moment, nothing left", &interrupts, t0);
    let t0 = Instant::now();
    let mutations = mutation_campaign(&exe, &work, a.mutations, &mut rng)?;
    report(
        "mutated mission file, no panic, rejection located",
        &mutations.tally,
        t0,
    );
    crate::say!(
        "  mutations: {} accepted, {} rejected with their location",
        mutations.accepted,
        mutations.located
    );
    let t0 = Instant::now();
    let flips = flip_campaign(&exe, &work, a.flips, &mut rng)?;
    report("flipped byte in a flight log, found and named", &flips, t0);
    let failed = kills.failed + interrupts.failed + mutations.tally.failed + flips.failed;
    if a.json {
        let v = serde_json::json!({
            "seed": a.seed,
            "kills": kills,
            "interrupts": interrupts,
            "mutations": {
                "accepted": mutations.accepted,
                "located": mutations.located,
                "tally": mutations.tally,
            },
            "flips": flips,
        });
        crate::say!("{v}");
    }
    if failed > 0 {
        return Err(Failure::with_code(
            1,
            format!("{failed} trial(s) of the fault campaign failed"),
        ));
    }
    Ok(())
}

fn report(what: &str, t: &Tally, t0: Instant) {
    crate::say!(
        "{what}: {} of {} passed ({:.0} s)",
        t.trials - t.failed,
        t.trials,
        t0.elapsed().as_secs_f64()
    );
    for e in &t.examples {
        crate::say!("  failed: {e}");
    }
}

/// The campaign's scratch folders: run folders and a short private mesh root, removed at
/// the end.
struct Workspace {
    dir: PathBuf,
    mesh_root: PathBuf,
}

impl Workspace {
    fn new() -> Result<Self, Failure> {
        let pid = std::process::id();
        let dir = std::env::temp_dir().join(format!("oats-faults-{pid}"));
        // Short: the mesh's socket paths must fit in 107 bytes.
        let mesh_root = PathBuf::from(format!("/tmp/oats-fc-{pid}"));
        for d in [&dir, &mesh_root] {
            use std::os::unix::fs::DirBuilderExt;
            std::fs::DirBuilder::new()
                .recursive(true)
                .mode(0o700)
                .create(d)
                .map_err(|e| Failure::runtime(format!("{}: {e}", d.display())))?;
        }
        Ok(Workspace { dir, mesh_root })
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }
}

impl Drop for Workspace {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
        let _ = std::fs::remove_dir_all(&self.mesh_root);
    }
}

/// Flies the default mission into `out` (lockstep, `duration` simulated seconds) with
/// `OATS_FAULT_KILL=fault`; returns its summary.
fn fly(exe: &Path, out: &Path, duration: f64, fault: &str) -> Result<serde_json::Value, String> {
    // The campaign's own folder, flown into again each time.
    let _ = std::fs::remove_dir_all(out);
    let o = Command::new(exe)
        .args([
            "start",
            "--quiet",
            "--duration",
            &duration.to_string(),
            "--out",
        ])
        .arg(out)
        .env(crate::services::fault::ENV, fault)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("cannot run {}: {e}", exe.display()))?;
    if o.status.code() != Some(0) {
        let stderr = String::from_utf8_lossy(&o.stderr);
        let last = stderr.lines().last().unwrap_or("");
        return Err(format!("{fault}: mission ended {}: {last}", o.status));
    }
    let text = std::fs::read_to_string(out.join("summary.json"))
        .map_err(|e| format!("{fault}: no summary: {e}"))?;
    serde_json::from_str(&text).map_err(|e| format!("{fault}: summary: {e}"))
}

fn kill_campaign(
    exe: &Path,
    work: &Workspace,
    a: &FaultsArgs,
    rng: &mut ChaCha8Rng,
) -> Result<Tally, Failure> {
    let mut tally = Tally::default();
    if a.kills == 0 {
        return Ok(tally);
    }
    let unkilled = fly(exe, &work.path("unkilled"), a.duration, "").map_err(Failure::runtime)?;
    let digest = unkilled["digest"].clone();
    let ticks = unkilled["ticks"].as_u64().unwrap_or(0).max(1);
    let services = crate::services::SERVICES.map(|(n, _)| n);
    for i in 0..a.kills {
        let service = services[i % services.len()];
        let tick = rng.random_range(0..ticks);
        let after = if rng.random_bool(0.5) { ":after" } else { "" };
        let fault = format!("{service}@{tick}{after}");
        let out = work.path(&format!("kill-{i}"));
        let outcome = fly(exe, &out, a.duration, &fault).and_then(|s| {
            let restarts = &s["restarts"][service];
            if s["digest"] != digest {
                Err(format!(
                    "{fault}: digest {} instead of {digest}",
                    s["digest"]
                ))
            } else if restarts != 1 {
                Err(format!("{fault}: {restarts} restarts instead of 1"))
            } else {
                Ok(())
            }
        });
        tally.record(outcome);
        let _ = std::fs::remove_dir_all(&out);
    }
    Ok(tally)
}

fn interrupt_campaign(exe: &Path, work: &Workspace, a: &FaultsArgs, rng: &mut ChaCha8Rng) -> Tally {
    let mut tally = Tally::default();
    for i in 0..a.interrupts {
        let at = Duration::from_secs_f64(rng.random_range(0.0..a.interrupt_window));
        let out = work.path(&format!("interrupt-{i}"));
        tally.record(interrupt_once(exe, work, &out, at));
        let _ = std::fs::remove_dir_all(&out);
    }
    tally
}

/// One mission (an hour simulated: still flying at `at`) sent SIGINT at `at`; then nothing of it
/// may remain: no process, no mesh folder, no shared memory.
/// The mission gets SIGINT's default disposition, as from a terminal: a campaign started in
/// the background of a non-interactive shell inherits SIGINT ignored, and a Ctrl-C before the
/// launcher's handler is in place would then be lost instead of ending it.
fn with_default_sigint(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: signal(2) is async-signal-safe, as pre_exec requires.
    unsafe {
        cmd.pre_exec(|| {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            Ok(())
        });
    }
}

fn interrupt_once(exe: &Path, work: &Workspace, out: &Path, at: Duration) -> Result<(), String> {
    let what = format!("Ctrl-C at {:.3} s", at.as_secs_f64());
    let _ = std::fs::remove_dir_all(out);
    let mut cmd = Command::new(exe);
    cmd.args(["start", "--quiet", "--duration", "3600", "--out"])
        .arg(out)
        .env(oats_shared::mesh::ROOT_ENV, &work.mesh_root)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    with_default_sigint(&mut cmd);
    let child = cmd
        .spawn()
        .map_err(|e| format!("cannot run {}: {e}", exe.display()))?;
    std::thread::sleep(at);
    // SAFETY: the PID of the child this campaign started and has not reaped.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let o = child
        .wait_with_output()
        .map_err(|e| format!("{what}: {e}"))?;
    let stderr = String::from_utf8_lossy(&o.stderr);
    use std::os::unix::process::ExitStatusExt;
    // Exit 130; killed by the signal itself only before `main` (nothing exists yet then).
    let clean_exit = o.status.code() == Some(130) || o.status.signal() == Some(libc::SIGINT);
    if !clean_exit || stderr.contains("panicked") {
        let last = stderr.lines().last().unwrap_or("");
        return Err(format!("{what}: ended {}: {last}", o.status));
    }
    let mut left: Vec<String> = std::fs::read_dir(&work.mesh_root)
        .map(|d| {
            d.flatten()
                .map(|e| e.path().display().to_string())
                .collect()
        })
        .unwrap_or_default();
    if let Ok(id) = std::fs::read_to_string(out.join("mesh.id")) {
        if let Ok(id) = oats_shared::MeshId::new(id.trim()) {
            left.extend(id.files().iter().map(|p| p.display().to_string()));
        }
    }
    left.extend(processes_naming(out));
    if left.is_empty() {
        Ok(())
    } else {
        Err(format!("{what}: left {}", left.join(", ")))
    }
}

/// Processes whose command line names `path` (a mission's services name its run folder).
fn processes_naming(path: &Path) -> Vec<String> {
    let needle = path.as_os_str().as_encoded_bytes();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| {
            let pid: u32 = e.file_name().to_str()?.parse().ok()?;
            let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
            let named = cmd.windows(needle.len()).any(|w| w == needle);
            named.then(|| format!("process {pid}"))
        })
        .collect()
}

struct Mutations {
    tally: Tally,
    accepted: usize,
    located: usize,
}

/// Values a careless edit puts where a number was.
const BAD_VALUES: [&str; 14] = [
    "-1",
    "0",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    "1e-300",
    "99999999999999999999",
    "\"text\"",
    "[]",
    "true",
    "{}",
    "",
];

fn mutation_campaign(
    exe: &Path,
    work: &Workspace,
    n: usize,
    rng: &mut ChaCha8Rng,
) -> Result<Mutations, Failure> {
    let original = oats_shared::DEFAULT_MISSION;
    let mut m = Mutations {
        tally: Tally::default(),
        accepted: 0,
        located: 0,
    };
    for i in 0..n {
        let (how, text) = mutate(original, rng);
        let file = work.path(&format!("mutated-{i}.toml"));
        std::fs::write(&file, &text)
            .map_err(|e| Failure::runtime(format!("{}: {e}", file.display())))?;
        let o = Command::new(exe)
            .arg("config")
            .arg(&file)
            .stdin(Stdio::null())
            .output()
            .map_err(|e| Failure::runtime(format!("cannot run {}: {e}", exe.display())))?;
        let stderr = String::from_utf8_lossy(&o.stderr);
        let name = file.display().to_string();
        let outcome = match o.status.code() {
            _ if stderr.contains("panicked") => Err(format!("{how}: panicked: {stderr}")),
            Some(0) => {
                m.accepted += 1;
                Ok(())
            }
            Some(2) if located(&stderr, &name) => {
                m.located += 1;
                Ok(())
            }
            Some(2) => Err(format!(
                "{how}: rejected without a location: {}",
                stderr.trim()
            )),
            _ => Err(format!("{how}: ended {}: {}", o.status, stderr.trim())),
        };
        m.tally.record(outcome);
        let _ = std::fs::remove_file(&file);
    }
    Ok(m)
}

/// Whether an error names the file and a line in it (`FILE:LINE:…` or `FILE … line N`).
fn located(stderr: &str, file: &str) -> bool {
    stderr.lines().any(|l| {
        l.find(file).is_some_and(|at| {
            let rest = &l[at + file.len()..];
            let numbered = rest
                .strip_prefix(':')
                .is_some_and(|r| r.starts_with(|c: char| c.is_ascii_digit()));
            numbered || rest.contains("line ")
        })
    })
}

/// One random edit of a mission file: a value replaced, a line dropped or doubled, a key
/// misspelt, the file cut short, or stray bytes inserted. Returns what was done and the text.
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> (String, String) {
    let lines: Vec<&str> = text.lines().collect();
    let pick = rng.random_range(0..lines.len());
    let line = lines[pick];
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let how = match rng.random_range(0..6) {
        0 | 1 if line.contains('=') => {
            let bad = BAD_VALUES[rng.random_range(0..BAD_VALUES.len())];
            let key = line.split('=').next().unwrap_or("").trim_end();
            out[pick] = format!("{key} = {bad}");
            format!("line {}: {key} = {bad}", pick + 1)
        }
        2 => {
            out.remove(pick);
            format!("line {} dropped", pick + 1)
        }
        3 => {
            out.insert(pick, line.to_string());
            format!("line {} doubled", pick + 1)
        }
        4 if line.contains('=') => {
            let (key, value) = line.split_once('=').unwrap_or((line, ""));
            out[pick] = format!("{}x ={value}", key.trim_end());
            format!("line {}: key misspelt", pick + 1)
        }
        _ => {
            let joined = out.join("\n");
            let mut cut = rng.random_range(0..joined.len());
            while !joined.is_char_boundary(cut) {
                cut -= 1;
            }
            let stray = ["\u{0}", "\u{feff}", "[[", "\"", "= =", "é"][rng.random_range(0..6)];
            let text = format!("{}{stray}{}", &joined[..cut], &joined[cut..]);
            return (format!("{stray:?} inserted at byte {cut}"), text);
        }
    };
    (how, out.join("\n"))
}

fn flip_campaign(
    exe: &Path,
    work: &Workspace,
    n: usize,
    rng: &mut ChaCha8Rng,
) -> Result<Tally, Failure> {
    let mut tally = Tally::default();
    if n == 0 {
        return Ok(tally);
    }
    let run = work.path("flips");
    fly(exe, &run, 60.0, "").map_err(Failure::runtime)?;
    let log = std::fs::read(run.join("flight.log"))
        .map_err(|e| Failure::runtime(format!("{}: {e}", run.display())))?;
    for i in 0..n {
        let at = rng.random_range(0..log.len());
        let mask = rng.random_range(1..=255u8);
        let mut bytes = log.clone();
        bytes[at] ^= mask;
        let file = work.path(&format!("flipped-{i}.log"));
        std::fs::write(&file, &bytes)
            .map_err(|e| Failure::runtime(format!("{}: {e}", file.display())))?;
        let o = Command::new(exe)
            .args(["replay", "--check"])
            .arg(&file)
            .stdin(Stdio::null())
            .output()
            .map_err(|e| Failure::runtime(format!("cannot run {}: {e}", exe.display())))?;
        let said = format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        let what = format!("byte {at} of {} ^ {mask:#04x}", log.len());
        let outcome = if o.status.code() == Some(0) {
            Err(format!("{what}: passed the check"))
        } else if said.contains("panicked") {
            Err(format!("{what}: panicked"))
        } else if !(said.contains("record") || said.contains("header")) {
            Err(format!("{what}: found, but not named: {}", said.trim()))
        } else {
            Ok(())
        };
        tally.record(outcome);
        let _ = std::fs::remove_file(&file);
    }
    Ok(tally)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_location_is_the_file_followed_by_a_line() {
        assert!(located("oats: /t/m.toml:3:8: field `x`", "/t/m.toml"));
        assert!(located("oats: /t/m.toml: line 4: bad", "/t/m.toml"));
        assert!(!located("oats: /t/m.toml: bad", "/t/m.toml"));
        assert!(!located("oats: field `x` is bad", "/t/m.toml"));
    }

    #[test]
    fn every_mutation_changes_the_text() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let text = "[a]\nx_y = 1.0\nname = \"e\"\n";
        for _ in 0..200 {
            let (how, out) = mutate(text, &mut rng);
            assert_ne!(out.trim_end(), text.trim_end(), "{how}");
        }
    }
}
