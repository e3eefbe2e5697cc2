//! What a restarted bridge needs from the one before it, in the run's restart folder: the
//! mission's clock (its origin and, while paused, when the pause began), and the link's
//! authority (whether this mission had engaged the vehicle, the re-engagements spent, the
//! autopilot it was bound to). Without them a restarted bridge would arm a vehicle that
//! disarmed itself, or bind to whoever spoke first.
//!
//! Both are [`InPlaceFile`]s, opened when the bridge starts: saving in the bridge's loop (a
//! pause, a resume, an engagement) rewrites them in place, and makes, renames or grows no file.

use super::link::Binding;
use crate::sys::exit::Failure;
use crate::sys::in_place_file::InPlaceFile;
use mavlink::MavlinkVersion;
use oats_afcs_bridge::engage::Authority;
use oats_afcs_bridge::mavlink_codec::Ids;
use oats_afcs_bridge::tick_clock::TickClock;
use serde::{Deserialize, Serialize};
use std::net::SocketAddrV4;
use std::path::Path;

/// Bytes of the clock file: the origin and the pause's start, little-endian nanoseconds.
const CLOCK_BYTES: usize = 16;

/// Bytes of the authority file: its JSON, padded with spaces (it takes about 150).
const AUTHORITY_BYTES: usize = 256;

fn open(path: &Path, size: usize) -> Result<(InPlaceFile, Vec<u8>), Failure> {
    InPlaceFile::open(path, size).map_err(|e| Failure::runtime(format!("{}: {e}", path.display())))
}

/// Nothing saved yet: a new file, or one a bridge opened (its blocks allocated, zeros) and
/// never wrote.
fn nothing_saved(bytes: &[u8]) -> bool {
    bytes.iter().all(|b| *b == 0)
}

/// What the clock file held when the bridge started.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SavedClock {
    /// The mission's clock was never started.
    Fresh,
    /// Started by a bridge before this one.
    Resumed(TickClock),
    /// Something that is not a clock: the mission had started (a fresh clock begins, and an
    /// authority file that holds nothing, or cannot be read, fails closed).
    Unreadable,
}

impl SavedClock {
    /// Whether the mission's clock had been started (by this bridge's forerunner).
    pub fn started(self) -> bool {
        self != SavedClock::Fresh
    }

    pub fn clock(self) -> Option<TickClock> {
        match self {
            SavedClock::Resumed(c) => Some(c),
            _ => None,
        }
    }

    fn of(b: &[u8], dt: f64) -> SavedClock {
        if nothing_saved(b) {
            return SavedClock::Fresh;
        }
        let word = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().expect("8 bytes"));
        if b.len() != CLOCK_BYTES || word(0) == 0 {
            return SavedClock::Unreadable;
        }
        let mut c = TickClock::new(word(0), dt);
        if word(8) != 0 {
            c.pause(word(8));
        }
        SavedClock::Resumed(c)
    }
}

/// The mission's clock.
pub struct ClockFile(InPlaceFile);

impl ClockFile {
    /// Opens the clock file at `path` (made if need be) and reads what it held.
    pub fn open(path: &Path, dt: f64) -> Result<(ClockFile, SavedClock), Failure> {
        let (file, before) = open(path, CLOCK_BYTES)?;
        let saved = SavedClock::of(&before, dt);
        if saved == SavedClock::Unreadable {
            let size = if before.len() > CLOCK_BYTES {
                format!("more than {CLOCK_BYTES} bytes")
            } else {
                format!("{} bytes", before.len())
            };
            eprintln!(
                "afcs-bridge: {}: not a clock ({size}): the mission's clock starts again",
                path.display()
            );
        }
        Ok((ClockFile(file), saved))
    }

    pub fn write(&self, c: &TickClock) -> Result<(), Failure> {
        let paused_at = c.paused_since().unwrap_or(0);
        let mut bytes = c.origin_ns().to_le_bytes().to_vec();
        bytes.extend(paused_at.to_le_bytes());
        self.0
            .write(&bytes, 0)
            .map_err(|e| Failure::runtime(format!("{}: {e}", self.0.path().display())))
    }
}

/// The link's authority, as JSON (a person reading the restart folder sees what it holds).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
struct Saved {
    engaged_before: bool,
    reengagements: u32,
    engagements: u64,
    autopilot: Option<SocketAddrV4>,
    system: u8,
    component: u8,
    mavlink: u8,
}

pub struct AuthorityFile {
    file: InPlaceFile,
    /// What the file held when the bridge started.
    before: Vec<u8>,
    saved: Option<(Authority, Option<Binding>)>,
}

impl AuthorityFile {
    /// Opens the authority file at `path` (made if need be); [`AuthorityFile::read`] says what
    /// it held.
    pub fn open(path: &Path) -> Result<Self, Failure> {
        let (file, before) = open(path, AUTHORITY_BYTES)?;
        Ok(AuthorityFile {
            file,
            before,
            saved: None,
        })
    }

    /// What the bridge before this one left: nothing for the mission's first bridge (nothing
    /// saved, and the mission's clock not started). A file that cannot be read, or nothing
    /// saved although the mission had started, is a restart with unknown authority: it fails
    /// closed, as if the mission had engaged the vehicle and spent its `reengage_max`
    /// re-engagements, so the vehicle is never armed and the mode never asked for by this
    /// bridge.
    pub fn read(
        &mut self,
        mission_started: bool,
        reengage_max: u32,
    ) -> (Authority, Option<Binding>) {
        let closed = Saved {
            engaged_before: true,
            reengagements: reengage_max,
            ..Default::default()
        };
        let path = self.file.path().display();
        let saved: Saved = if !nothing_saved(&self.before) {
            serde_json::from_slice(&self.before).unwrap_or_else(|e| {
                eprintln!(
                    "afcs-bridge: {path}: unreadable ({e}): the vehicle will not be armed or asked for its mode by this bridge"
                );
                closed
            })
        } else if mission_started {
            eprintln!(
                "afcs-bridge: {path} holds nothing although the mission started: the vehicle will not be armed or asked for its mode by this bridge"
            );
            closed
        } else {
            Saved::default()
        };
        let authority = Authority {
            engaged_before: saved.engaged_before,
            reengagements: saved.reengagements,
            engagements: saved.engagements,
        };
        let binding = saved.autopilot.map(|address| Binding {
            address,
            ids: Ids {
                system: saved.system,
                component: saved.component,
            },
            version: if saved.mavlink == 1 {
                MavlinkVersion::V1
            } else {
                MavlinkVersion::V2
            },
        });
        self.saved = Some((authority, binding));
        (authority, binding)
    }

    /// Keeps `authority` and `binding` if they changed since last kept.
    pub fn keep(&mut self, authority: Authority, binding: Option<Binding>) -> Result<(), Failure> {
        if self.saved == Some((authority, binding)) {
            return Ok(());
        }
        let saved = Saved {
            engaged_before: authority.engaged_before,
            reengagements: authority.reengagements,
            engagements: authority.engagements,
            autopilot: binding.map(|b| b.address),
            system: binding.map_or(0, |b| b.ids.system),
            component: binding.map_or(0, |b| b.ids.component),
            mavlink: match binding.map(|b| b.version) {
                Some(MavlinkVersion::V1) => 1,
                _ => 2,
            },
        };
        let json = serde_json::to_vec(&saved).map_err(Failure::runtime)?;
        // Not synced: these files serve a restarted bridge of the same flight, which a power
        // loss ends anyway, and the bridge's loop must not wait on the disk (an fsync on a
        // busy disk held it for over a second here, in a hold, and the supervisor replaced it
        // as hung). Padded with spaces, which JSON reads past.
        self.file
            .write(&json, b' ')
            .map_err(|e| Failure::runtime(format!("{}: {e}", self.file.path().display())))?;
        self.saved = Some((authority, binding));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("oats-persist-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn the_authority_outlives_the_bridge_and_fails_closed_when_unknown() {
        let dir = scratch("authority");
        let path = dir.join("afcs-bridge.link");
        let mut first = AuthorityFile::open(&path).unwrap();
        assert_eq!(
            first.read(false, 1).0,
            Authority::default(),
            "a fresh mission"
        );
        let engaged = Authority {
            engaged_before: true,
            reengagements: 0,
            engagements: 1,
        };
        let b = Binding {
            address: "127.0.0.1:14580".parse().unwrap(),
            ids: Ids {
                system: 1,
                component: 1,
            },
            version: MavlinkVersion::V1,
        };
        first.keep(engaged, Some(b)).unwrap();
        assert_eq!(
            AuthorityFile::open(&path).unwrap().read(true, 1),
            (engaged, Some(b))
        );
        // Damaged, or gone after the mission started: as if engaged, re-engagements spent.
        std::fs::write(&path, b"{\"engaged_bef").unwrap();
        let (a, binding) = AuthorityFile::open(&path).unwrap().read(true, 1);
        assert!(
            a.engaged_before && a.reengagements == 1 && binding.is_none(),
            "{a:?}"
        );
        std::fs::remove_file(&path).unwrap();
        assert!(
            AuthorityFile::open(&path)
                .unwrap()
                .read(true, 1)
                .0
                .engaged_before
        );
        assert!(
            !AuthorityFile::open(&path)
                .unwrap()
                .read(false, 1)
                .0
                .engaged_before
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_clock_outlives_the_bridge_paused_or_running_and_a_stranger_file_is_no_clock() {
        let dir = scratch("clock");
        let path = dir.join("afcs-bridge.clock");
        let (first, saved) = ClockFile::open(&path, 0.05).unwrap();
        assert_eq!(saved, SavedClock::Fresh);
        assert!(!saved.started());
        // Opened but never written (the mission's first bridge, killed before Run): fresh.
        assert_eq!(ClockFile::open(&path, 0.05).unwrap().1, SavedClock::Fresh);
        let mut c = TickClock::new(1_000_000_000, 0.05);
        first.write(&c).unwrap();
        assert_eq!(
            ClockFile::open(&path, 0.05).unwrap().1,
            SavedClock::Resumed(c)
        );
        // Paused (a bridge replaced during a hold): the next one resumes it paused.
        c.pause(3_000_000_000);
        first.write(&c).unwrap();
        let resumed = ClockFile::open(&path, 0.05).unwrap().1.clock().unwrap();
        assert_eq!(resumed.paused_since(), Some(3_000_000_000));
        assert_eq!(resumed, c);
        std::fs::write(&path, b"not a clock").unwrap();
        let saved = ClockFile::open(&path, 0.05).unwrap().1;
        assert!(saved == SavedClock::Unreadable && saved.started() && saved.clock().is_none());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
