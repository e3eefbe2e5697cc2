//! Mission configuration: TOML, every field checked while parsing, unknown fields refused.
//!
//! A mission file has the tables `[mission]`, `[timing]`, `[world]` (with `[[world.obstacle]]`),
//! `[plant]`, `[camera]`, `[tracker]`, `[detector]`, `[target]`, `[predictor]` (with `[predictor.lm]`),
//! `[planner]`, `[afcs]` and `[launcher]`; every table and field but the obstacles has a default, shown by
//! `oats config --defaults`. Units: metres, seconds, radians; `_deg` fields are degrees.

mod afcs;
mod camera;
mod checked;
mod error;
pub mod flyable;
mod ground;
mod launcher;
mod mission_section;
mod planner;
mod plant;
mod predictor;
pub mod ranges;
mod sources;
mod target;
mod timing;
mod world;

pub use afcs::*;
pub use camera::*;
pub use checked::{Finite, Fraction, NonNegative, Point, Positive, Size2};
pub use error::ConfigError;
pub use ground::*;
pub use launcher::*;
pub use mission_section::*;
pub use planner::*;
pub use plant::*;
pub use predictor::*;
pub use sources::{DetectorConfig, Replaceable, Source, TrackerConfig, REPLACEABLE};
pub use target::*;
pub use timing::*;
pub use world::*;

use crate::world::{BoxObstacle, World};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A whole mission file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MissionConfig {
    /// `[mission]`: what the mission is, how long, its seed.
    pub mission: MissionSection,
    /// `[timing]`: the tick and the timing mode.
    pub timing: TimingConfig,
    /// `[world]`: the obstacles of the flight area.
    pub world: WorldConfig,
    /// `[plant]`: the helicopter's dynamics, wind and GPS.
    pub plant: PlantConfig,
    /// `[camera]`: the tracker's gimballed camera.
    pub camera: CameraConfig,
    /// `[tracker]`: the camera-tracker simulator, or a node of your own in its place.
    pub tracker: TrackerConfig,
    /// `[detector]`: the rendered camera's detector, or a node of your own in its place.
    pub detector: DetectorConfig,
    /// `[target]` or `[[target]]`: how the ground targets move.
    pub target: Targets,
    /// `[predictor]`: the trajectory predictor.
    pub predictor: PredictorConfig,
    /// `[planner]`: the path planner.
    pub planner: PlannerConfig,
    /// `[afcs]`: the bridge to the simulated plant or an autopilot.
    pub afcs: AfcsConfig,
    /// `[launcher]`: supervision and the restart policy.
    pub launcher: LauncherConfig,
    /// `[ground]`: the ground link.
    pub ground: GroundConfig,
}

impl MissionConfig {
    /// The fastest any target can move, m/s (a ground `track` command may follow any of
    /// them): where a hidden one can have got to.
    pub fn reach_speed_mps(&self) -> f64 {
        self.target
            .all()
            .iter()
            .map(|t| t.reach_speed_mps())
            .fold(0.0, f64::max)
    }

    /// How far from a camera fix the target can be, m: 3 × the camera's noise at the
    /// farthest any target is detected.
    pub fn fix_uncertainty_m(&self) -> f64 {
        let farthest = self
            .target
            .all()
            .iter()
            .map(|t| self.camera.detection_range_m(t.size_m.0))
            .fold(0.0, f64::max);
        3.0 * self.camera.noise_at_m(farthest)
    }

    /// The AFCS guard's buffer beyond the safety margin, metres (`afcs.guard_buffer_m`, or
    /// derived from the plant's noise when unset).
    pub fn guard_buffer(&self) -> f64 {
        self.afcs.guard_buffer_m.map_or(
            flyable::DERIVED_BUFFER_SHARE * flyable::needed_buffer(self),
            |b| b.0,
        )
    }

    /// Parses and checks mission TOML; `file` only names the source in errors.
    pub fn parse(file: &Path, source: &str) -> Result<Self, ConfigError> {
        let config: MissionConfig =
            toml::from_str(source).map_err(|e| ConfigError::from_toml(file, source, &e))?;
        config.check(file, source)?;
        Ok(config)
    }

    /// Reads, parses and checks a mission file.
    pub fn load(file: &Path) -> Result<Self, ConfigError> {
        let source = read(file)?;
        Self::parse(file, &source)
    }

    fn check(&self, file: &Path, source: &str) -> Result<(), ConfigError> {
        if source.lines().all(|l| {
            let t = l.trim();
            t.is_empty() || t.starts_with('#')
        }) {
            return Err(ConfigError::file(
                file,
                "the mission file has no settings (empty or only comments); `oats config \
                 --defaults` shows every field",
            ));
        }
        self.planner
            .check()
            .map_err(|(field, msg)| ConfigError::field(file, source, field, msg))?;
        ranges::check(self).map_err(|(field, msg)| ConfigError::field(file, source, field, msg))?;
        let g = &self.ground;
        if g.enabled
            && g.listen.is_empty()
            && g.connect.is_empty()
            && !g.multicast_scouting
            && g.zenoh_config.is_none()
        {
            return Err(ConfigError::field(
                file,
                source,
                "ground.enabled",
                "the ground link has no way to be reached: give ground.listen or ground.connect \
                 (e.g. listen = [\"tcp/127.0.0.1:7447\"]), or turn on ground.multicast_scouting",
            ));
        }
        if g.state_rate_hz.0 > 1.0 / self.timing.dt_s.0 {
            return Err(ConfigError::field(
                file,
                source,
                "ground.state_rate_hz",
                format!(
                    "{} Hz is above the mission's tick rate ({} Hz): a state is sent at most once a tick",
                    g.state_rate_hz.0,
                    1.0 / self.timing.dt_s.0
                ),
            ));
        }
        if self.mission.kind == MissionKind::Goto && self.mission.goal.is_none() {
            return Err(ConfigError::field(
                file,
                source,
                "mission.kind",
                "a goto mission needs mission.goal = [x, y, z]",
            ));
        }
        flyable::check(self).map_err(|(field, msg)| {
            ConfigError::field(
                file,
                source,
                field,
                format!("cannot be flown safely: {msg}"),
            )
        })
    }
}

/// A world file for `oats plan`: optional `start`, `goal`, `[planner]`, and `[[obstacle]]`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldFile {
    /// Where the plan starts, `[x, y, z]` metres.
    pub start: Option<Point<3>>,
    /// Where the plan should end, `[x, y, z]` metres.
    pub goal: Option<Point<3>>,
    /// `[planner]`: the path planner's settings (defaults if absent).
    #[serde(default)]
    pub planner: PlannerConfig,
    /// The boxes of the world, each a `[[obstacle]]` table.
    #[serde(default, rename = "obstacle")]
    pub obstacles: Vec<ObstacleConfig>,
}

impl WorldFile {
    /// Parses a world file, or a mission file (recognised by its `[world]` or `[mission]`
    /// table: its start is `plant.start`, its goal `mission.goal`).
    pub fn parse(file: &Path, source: &str) -> Result<Self, ConfigError> {
        let table: toml::Table =
            toml::from_str(source).map_err(|e| ConfigError::from_toml(file, source, &e))?;
        if table.contains_key("world") || table.contains_key("mission") {
            let m = MissionConfig::parse(file, source)?;
            return Ok(WorldFile {
                start: Some(m.plant.start),
                goal: m.mission.goal,
                planner: m.planner,
                obstacles: m.world.obstacles,
            });
        }
        let w: WorldFile =
            toml::from_str(source).map_err(|e| ConfigError::from_toml(file, source, &e))?;
        w.planner
            .check()
            .map_err(|(field, msg)| ConfigError::field(file, source, field, msg))?;
        Ok(w)
    }

    /// Reads and parses `file` (see `parse`).
    pub fn load(file: &Path) -> Result<Self, ConfigError> {
        let source = read(file)?;
        Self::parse(file, &source)
    }

    /// The world of the file's obstacles.
    pub fn world(&self) -> World {
        World::new(self.obstacles.iter().map(BoxObstacle::from).collect())
    }
}

/// Reads a configuration file into a string, with a located error.
pub fn read(file: &Path) -> Result<String, ConfigError> {
    read_limited(file, MAX_CONFIG_BYTES)
        .map_err(|why| ConfigError::file(file, format!("cannot read: {why}")))
}

/// Largest mission or world file read, bytes (a town of thousands of boxes is far smaller).
pub const MAX_CONFIG_BYTES: u64 = 4 << 20;

/// Reads a text file of at most `limit` bytes (`/dev/zero` or a huge file is refused, not
/// read until memory runs out); only a regular file (a FIFO would block the reader until a
/// writer came, a device never ends); the error is a sentence.
pub fn read_limited(file: &Path, limit: u64) -> Result<String, String> {
    use std::io::Read;
    use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
    // Non-blocking, so that opening a FIFO returns at once and is refused below.
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(file)
        .map_err(|e| e.to_string())?;
    let kind = f.metadata().map_err(|e| e.to_string())?.file_type();
    if !kind.is_file() {
        let what = if kind.is_fifo() {
            "a FIFO"
        } else if kind.is_char_device() || kind.is_block_device() {
            "a device"
        } else if kind.is_dir() {
            "a folder"
        } else if kind.is_socket() {
            "a socket"
        } else {
            "not a file"
        };
        return Err(format!("is {what}, not a regular file"));
    }
    let mut bytes = Vec::new();
    f.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > limit {
        return Err(format!("larger than {limit} bytes, the most this reads"));
    }
    String::from_utf8(bytes).map_err(|_| "not UTF-8 text".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn parse(src: &str) -> Result<MissionConfig, ConfigError> {
        MissionConfig::parse(Path::new("m.toml"), src)
    }

    #[test]
    fn only_regular_files_are_read_never_a_fifo_or_a_device() {
        let fifo = std::env::temp_dir().join(format!("oats-fifo-{}", std::process::id()));
        let c = std::ffi::CString::new(fifo.to_string_lossy().as_bytes()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let e = read_limited(&fifo, 100).unwrap_err();
        assert!(e.contains("a FIFO"), "{e}");
        std::fs::remove_file(&fifo).unwrap();
        let e = read_limited(Path::new("/dev/zero"), 100).unwrap_err();
        assert!(e.contains("a device"), "{e}");
        let e = read_limited(&std::env::temp_dir(), 100).unwrap_err();
        assert!(e.contains("a folder"), "{e}");
    }

    #[test]
    fn an_empty_or_comment_only_file_is_an_error_and_one_setting_gives_the_defaults() {
        for src in ["", "\n", "# nothing\n\n  # here\n"] {
            let e = parse(src).unwrap_err();
            assert!(e.message.contains("no settings"), "{e}");
        }
        let one = parse("[mission]\nname = \"mission\"\n").unwrap();
        assert_eq!(one, MissionConfig::default());
    }

    #[test]
    fn values_out_of_range_name_their_field() {
        for (src, field) in [
            (
                "[launcher]\nrestart_delay_s = 1e20\n",
                "launcher.restart_delay_s",
            ),
            ("[timing]\ndt_s = 5.0\n", "timing.dt_s"),
            ("[timing]\nfifo_priority = 0\n", "timing.fifo_priority"),
            ("[timing]\nfifo_priority = 120\n", "timing.fifo_priority"),
            ("[timing]\npoll_ahead_us = 20000\n", "timing.poll_ahead_us"),
            ("[timing]\nscheduler = \"rr\"\n", "timing.scheduler"),
            ("[mission]\nduration_s = 1e9\n", "mission.duration_s"),
            ("[planner]\nsamples = 50000000\n", "planner.samples"),
            ("[camera]\nfov_deg = 200\n", "camera.fov_deg"),
            ("[camera]\npixels = 4\n", "camera.pixels"),
            ("[camera]\nmin_target_px = 700\n", "camera.min_target_px"),
            ("[camera]\nnoise_px = 1e6\n", "camera.noise_px"),
            ("[target]\nsize_m = 1e5\n", "target.size_m"),
            ("[target]\nbehaviour = \"zigzag\"\n", "target.behaviour"),
            ("[target]\nbehaviour = \"replay\"\n", "target.behaviour"),
            ("[mission]\nname = \"\"\n", "mission.name"),
            ("[mission]\nname = \"../x\"\n", "mission.name"),
            ("[mission]\nname = \"vol über\"\n", "mission.name"),
            ("[plant]\nstart = [0, 9, -1]\n", "plant.start"),
            ("[predictor]\nbuffer = 20\n", "predictor.buffer"),
        ] {
            let e = parse(src).unwrap_err();
            assert_eq!(e.field, field, "{src}: {e}");
            assert!(e.line >= 2, "{src}: located: {e}");
        }
        let inside = "[target]\nstart = [0, 0]\n[[world.obstacle]]\ncenter = [0, 0]\nsize = [4, 4]\nheight = 3\n[plant]\nstart = [0, 9, 1]\n";
        assert_eq!(parse(inside).unwrap_err().field, "target.start");
    }

    #[test]
    fn obstacles_parse_into_the_world() {
        let c = parse(
            "[[world.obstacle]]\ncenter = [10, 20]\nsize = [3, 4]\nheight = 5\nyaw_deg = 30\n",
        )
        .unwrap();
        let w = c.world.world();
        assert_eq!(
            w.obstacles,
            vec![BoxObstacle::new([10.0, 20.0], [3.0, 4.0], 5.0, 30.0)]
        );
    }

    #[test]
    fn unknown_field_is_located() {
        let e = parse("[planner]\nstep = 0.1\nstpe = 0.2\n").unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (3, "planner.stpe"), "{e}");
        assert!(e.message.contains("unknown field"), "{e}");
    }

    #[test]
    fn negative_size_is_located() {
        let e =
            parse("[[world.obstacle]]\ncenter = [0, 0]\nsize = [-1, 2]\nheight = 1\n").unwrap_err();
        assert_eq!(
            (e.line, e.field.as_str()),
            (3, "world.obstacle[0].size"),
            "{e}"
        );
        assert!(e.message.contains("-1"), "{e}");
    }

    #[test]
    fn nan_is_located() {
        let e = parse("[planner]\nxi = nan\n").unwrap_err();
        assert_eq!(
            (e.line, e.column, e.field.as_str()),
            (2, 6, "planner.xi"),
            "{e}"
        );
        assert!(e.message.contains("NaN"), "{e}");
    }

    #[test]
    fn a_short_buffer_is_refused_saying_why() {
        let e = parse("[predictor]\nbuffer = 20\n").unwrap_err().to_string();
        assert!(e.contains("too short") && e.contains("at least 32"), "{e}");
    }

    #[test]
    fn cross_field_checks_name_the_field() {
        let e = parse("[planner]\nsamples = 2\n").unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (2, "planner.samples"), "{e}");
        let e = parse("[mission]\nkind = \"goto\"\n").unwrap_err();
        assert_eq!(e.field, "mission.kind");
        let e = parse("[predictor]\nretrain_max_epochs = 0\n").unwrap_err();
        assert_eq!(
            (e.line, e.field.as_str()),
            (2, "predictor.retrain_max_epochs"),
            "{e}"
        );
    }

    #[test]
    fn a_mission_that_cannot_be_flown_safely_names_its_field() {
        let e = parse("[plant]\nmax_speed_mps = 4\nwind_mps = [3.5, 0]\n").unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (3, "plant.wind_mps"), "{e}");
        assert!(e.message.contains("cannot be flown safely"), "{e}");
        let e = parse("[plant]\ngps_noise_m = 1.0\n[afcs]\nguard_buffer_m = 0.2\n").unwrap_err();
        assert_eq!(e.field, "afcs.guard_buffer_m", "{e}");
        let boxed = "[[world.obstacle]]\ncenter = [20, 0]\nsize = [4, 4]\nheight = 5\n";
        let e = parse(&format!("[plant]\nstart = [20, 2.1, 1]\n{boxed}")).unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (2, "plant.start"), "{e}");
        let goto = "[mission]\nkind = \"goto\"\ngoal = [22.2, 0, 1]\n[plant]\nstart = [9, 9, 1]\n";
        let e = parse(&format!("{goto}{boxed}")).unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (3, "mission.goal"), "{e}");
        assert!(parse(&format!("[plant]\nstart = [20, 9, 1]\n{boxed}")).is_ok());
    }

    #[test]
    fn malformed_toml_is_located() {
        let e = parse("[planner\nxi = 1\n").unwrap_err();
        assert_eq!(e.line, 1, "{e}");
    }

    proptest! {
        #[test]
        fn no_input_panics_the_parser(src in "\\PC{0,200}") {
            let _ = parse(&src);
        }

        #[test]
        fn mutated_valid_files_never_panic(cut in 0usize..160, junk in "[\\[\\]=\"a-z0-9.\\n -]{0,12}") {
            let valid = "[mission]\nname = \"x\"\n[planner]\nstep = 0.1\n[[world.obstacle]]\ncenter = [0, 0]\nsize = [1, 1]\nheight = 2\n";
            let cut = cut.min(valid.len());
            let src = format!("{}{}{}", &valid[..cut], junk, &valid[cut..]);
            if let Err(e) = parse(&src) {
                prop_assert!(!e.message.is_empty());
            }
        }
    }
}
