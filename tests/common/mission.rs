//! A mission file for one test, made from a shipped mission by named edits. Every edit fails
//! the test when it does not apply: a `str::replace` that matched nothing flew the default
//! 120-s mission instead of the short one a test meant, and brought its races back.

use std::path::{Path, PathBuf};

/// The text of a mission file being edited for a test.
#[derive(Clone, Debug)]
pub struct Mission {
    text: String,
    origin: String,
}

/// The default mission (`configs/default-mission.toml`), to be edited.
pub fn mission() -> Mission {
    shipped("default-mission.toml")
}

/// The shipped mission `configs/<file>`, to be edited.
pub fn shipped(file: &str) -> Mission {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../configs")
        .join(file);
    let mut text =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    // (A last header without its newline would take an added key into the table before it.)
    if !text.ends_with('\n') {
        text.push('\n');
    }
    Mission {
        text,
        origin: file.to_string(),
    }
}

impl Mission {
    /// `mission.duration_s`, in simulated seconds.
    pub fn duration(self, seconds: f64) -> Mission {
        self.set("mission", "duration_s", &format!("{seconds:?}"))
    }

    /// `mission.seed`.
    pub fn seed(self, seed: u64) -> Mission {
        self.set("mission", "seed", &seed.to_string())
    }

    /// `timing.speed` (0: lockstep).
    pub fn speed(self, speed: f64) -> Mission {
        self.put("timing", "speed", &format!("{speed:?}"))
    }

    /// A go-to mission to `goal` instead of tracking.
    pub fn goto(self, goal: [f64; 3]) -> Mission {
        self.set("mission", "kind", "\"goto\"").add(
            "mission",
            "goal",
            &format!("[{:?}, {:?}, {:?}]", goal[0], goal[1], goal[2]),
        )
    }

    /// Sets `key` of `[table]` to `value` (TOML text); the table must already hold the key.
    pub fn set(self, table: &str, key: &str, value: &str) -> Mission {
        self.try_set(table, key, value)
            .unwrap_or_else(|e| panic!("{e}"))
    }

    /// Adds `key = value` to `[table]`, which must exist and not hold the key yet.
    pub fn add(self, table: &str, key: &str, value: &str) -> Mission {
        self.try_add(table, key, value)
            .unwrap_or_else(|e| panic!("{e}"))
    }

    /// Sets `key` of `[table]` whether or not the table holds it yet.
    pub fn put(self, table: &str, key: &str, value: &str) -> Mission {
        match self.try_set(table, key, value) {
            Ok(m) => m,
            Err(_) => self.add(table, key, value),
        }
    }

    /// Appends the table `[name]` with `body` (lines of TOML); the file must not have it.
    pub fn table(self, name: &str, body: &str) -> Mission {
        self.try_table(name, body).unwrap_or_else(|e| panic!("{e}"))
    }

    /// Removes the table `[name]` and its lines; the file must have it.
    pub fn without_table(self, name: &str) -> Mission {
        self.try_without_table(name)
            .unwrap_or_else(|e| panic!("{e}"))
    }

    /// Replaces `from`, which must occur exactly once, with `to`.
    pub fn replace(self, from: &str, to: &str) -> Mission {
        self.try_replace(from, to).unwrap_or_else(|e| panic!("{e}"))
    }

    pub fn try_set(&self, table: &str, key: &str, value: &str) -> Result<Mission, String> {
        let (start, end) = self.section(table)?;
        let at = self
            .key_line(start, end, key)
            .ok_or_else(|| format!("{}: [{table}] has no `{key}` to set", self.origin))?;
        let mut m = self.clone();
        m.replace_line(at, &format!("{key} = {value}"));
        Ok(m)
    }

    pub fn try_add(&self, table: &str, key: &str, value: &str) -> Result<Mission, String> {
        let (start, end) = self.section(table)?;
        if self.key_line(start, end, key).is_some() {
            return Err(format!("{}: [{table}] already has `{key}`", self.origin));
        }
        let mut m = self.clone();
        m.text.insert_str(start, &format!("{key} = {value}\n"));
        Ok(m)
    }

    pub fn try_table(&self, name: &str, body: &str) -> Result<Mission, String> {
        if self.header(name).is_some() {
            return Err(format!("{}: [{name}] is there already", self.origin));
        }
        let mut m = self.clone();
        m.text
            .push_str(&format!("\n[{name}]\n{}\n", body.trim_end()));
        Ok(m)
    }

    pub fn try_without_table(&self, name: &str) -> Result<Mission, String> {
        let header = self
            .header(name)
            .ok_or_else(|| format!("{}: no [{name}] to remove", self.origin))?;
        let (_, end) = self.section(name)?;
        let mut m = self.clone();
        m.text.replace_range(header..end, "");
        Ok(m)
    }

    pub fn try_replace(&self, from: &str, to: &str) -> Result<Mission, String> {
        match self.text.matches(from).count() {
            1 => Ok(Mission {
                text: self.text.replacen(from, to, 1),
                origin: self.origin.clone(),
            }),
            n => Err(format!(
                "{}: {from:?} occurs {n} times, not once",
                self.origin
            )),
        }
    }

    pub fn text(&self) -> &str {
        &self.text
    }

    /// Writes the file to `path` (it must parse as TOML); returns `path`.
    pub fn write(self, path: impl Into<PathBuf>) -> PathBuf {
        let path = path.into();
        if let Err(e) = self.text.parse::<toml::Table>() {
            panic!("the edited {} is not TOML: {e}\n{}", self.origin, self.text);
        }
        // Whole or not at all: tests that run side by side may write the same mission to the
        // same path, and a launcher reading it half-written saw an empty file.
        static WRITES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = WRITES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let name = path.file_name().unwrap().to_string_lossy();
        let part = path.with_file_name(format!(".{name}.{}.{n}.part", std::process::id()));
        std::fs::write(&part, &self.text).unwrap();
        std::fs::rename(&part, &path).unwrap();
        path
    }

    /// The byte offset where the header line `[name]` starts.
    fn header(&self, name: &str) -> Option<usize> {
        let want = format!("[{name}]");
        let mut at = 0;
        for line in self.text.split_inclusive('\n') {
            if line.trim_end() == want {
                return Some(at);
            }
            at += line.len();
        }
        None
    }

    /// The body of `[name]`: from after its header line to the next header (or the end).
    fn section(&self, name: &str) -> Result<(usize, usize), String> {
        let header = self
            .header(name)
            .ok_or_else(|| format!("{}: no [{name}] table", self.origin))?;
        let start = header + self.text[header..].find('\n').map_or(0, |i| i + 1);
        let mut end = start;
        for line in self.text[start..].split_inclusive('\n') {
            if line.trim_start().starts_with('[') {
                break;
            }
            end += line.len();
        }
        Ok((start, end))
    }

    /// The start of the line of `key` between `start` and `end`.
    fn key_line(&self, start: usize, end: usize, key: &str) -> Option<usize> {
        let mut at = start;
        for line in self.text[start..end].split_inclusive('\n') {
            let t = line.trim_start();
            if t.strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='))
            {
                return Some(at);
            }
            at += line.len();
        }
        None
    }

    /// Replaces the line starting at `at`, its comment too (a changed value makes the shipped
    /// comment wrong).
    fn replace_line(&mut self, at: usize, with: &str) {
        let end = at + self.text[at..].find('\n').unwrap_or(self.text.len() - at);
        self.text.replace_range(at..end, with);
    }
}

/// The planner settings the scripted missions fly with (the default mission's).
pub const SCRIPTED_PLANNER: &str = "
[planner]
step = 0.4
radius = 2.0
influence = 3.0
safety_margin = 1.5
cruise_altitude = 10.0
goal_tolerance = 0.5
";

/// A scripted track mission whose target replays a recorded `t,x,y` track: the default
/// mission's 110° camera, the south-west tracking offset, the helicopter starting at `start`.
/// `plant` adds keys to `[plant]`; `rest` adds tables after `[target]` (the world, a
/// `[predictor]`).
pub struct Replay<'a> {
    /// `mission.name`.
    pub name: &'a str,
    /// `mission.duration_s`.
    pub duration_s: f64,
    /// `mission.seed`.
    pub seed: u64,
    /// `plant.start`, metres.
    pub start: [f64; 3],
    /// `target.speed_mps`, the track's typical speed.
    pub speed_mps: f64,
    /// More `[plant]` keys, one per line.
    pub plant: &'a str,
    /// More tables.
    pub rest: &'a str,
}

impl Replay<'_> {
    /// The mission's text, its target replaying `track`.
    pub fn toml(&self, track: &Path) -> String {
        let [x, y, z] = self.start;
        format!(
            r#"[mission]
name = "{}"
kind = "track"
duration_s = {:?}
seed = {}
tracking_offset = [-5.0, -5.0]

[plant]
start = [{x:?}, {y:?}, {z:?}]
{}
[camera]
fov_deg = 110.0

[target]
behaviour = "replay"
track_file = "{}"
speed_mps = {:?}

{}"#,
            self.name,
            self.duration_s,
            self.seed,
            self.plant,
            track.display(),
            self.speed_mps,
            self.rest
        )
    }
}
