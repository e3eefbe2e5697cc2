//! What a restarted bridge needs from the one before it, in the run's restart folder: the
//! mission's clock (its origin and, while paused, when the pause began), and the link's
//! authority (whether this mission had engaged the vehicle, the re-engagements spent, the
//! autopilot it was bound to). Without them a restarted bridge would arm a vehicle that
//! disarmed itself, or bind to whoever spoke first.

use super::link::Binding;
use crate::sys::exit::Failure;
use mavlink::MavlinkVersion;
use oats_afcs_bridge::engage::Authority;
use oats_afcs_bridge::mavlink_codec::Ids;
use oats_afcs_bridge::tick_clock::TickClock;
use serde::{Deserialize, Serialize};
use std::net::SocketAddrV4;
use std::path::{Path, PathBuf};

/// The mission's clock: two little-endian words.
pub struct ClockFile(pub PathBuf);

impl ClockFile {
    /// Whether the mission's clock was started (by this bridge or one before it).
    pub fn exists(&self) -> bool {
        self.0.exists()
    }

    pub fn read(&self, dt: f64) -> Option<TickClock> {
        let b = std::fs::read(&self.0).ok()?;
        let word = |i: usize| Some(u64::from_le_bytes(b.get(i..i + 8)?.try_into().ok()?));
        let mut c = TickClock::new(word(0)?, dt);
        if let Some(p) = word(8).filter(|p| *p != 0) {
            c.pause(p);
        }
        Some(c)
    }

    pub fn write(&self, c: &TickClock) -> Result<(), Failure> {
        let paused_at = c.paused_since().unwrap_or(0);
        let mut bytes = c.origin_ns().to_le_bytes().to_vec();
        bytes.extend(paused_at.to_le_bytes());
        write_whole(&self.0, &bytes)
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
    path: PathBuf,
    saved: Option<(Authority, Option<Binding>)>,
}

impl AuthorityFile {
    pub fn new(path: PathBuf) -> Self {
        AuthorityFile { path, saved: None }
    }

    /// What the bridge before this one left: nothing for the mission's first bridge (no file,
    /// and the mission's clock not started). A file that cannot be read, or none although the
    /// mission had started, is a restart with unknown authority: it fails closed, as if the
    /// mission had engaged the vehicle and spent its `reengage_max` re-engagements, so the
    /// vehicle is never armed and the mode never asked for by this bridge.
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
        let saved: Saved = match std::fs::read(&self.path) {
            Ok(b) => serde_json::from_slice(&b).unwrap_or_else(|e| {
                eprintln!(
                    "afcs-bridge: {}: unreadable ({e}): the vehicle will not be armed or asked for its mode by this bridge",
                    self.path.display()
                );
                closed
            }),
            Err(_) if mission_started => {
                eprintln!(
                    "afcs-bridge: {} is missing although the mission started: the vehicle will not be armed or asked for its mode by this bridge",
                    self.path.display()
                );
                closed
            }
            Err(_) => Saved::default(),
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
        write_whole(&self.path, &json)?;
        self.saved = Some((authority, binding));
        Ok(())
    }
}

/// Writes `bytes` to `path` whole or not at all (a bridge killed mid-write leaves the old): a
/// file of its own beside it, renamed over it. Not synced: these files serve a restarted
/// bridge of the same flight, which a power loss ends anyway, and the bridge's loop must not
/// wait on the disk (an fsync on a busy disk held it for over a second here, in a hold, and
/// the supervisor replaced it as hung).
fn write_whole(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    use std::io::Write;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes))
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| Failure::runtime(format!("{}: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let mut first = AuthorityFile::new(path.clone());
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
            AuthorityFile::new(path.clone()).read(true, 1),
            (engaged, Some(b))
        );
        // Damaged, or gone after the mission started: as if engaged, re-engagements spent.
        std::fs::write(&path, b"{\"engaged_bef").unwrap();
        let (a, binding) = AuthorityFile::new(path.clone()).read(true, 1);
        assert!(
            a.engaged_before && a.reengagements == 1 && binding.is_none(),
            "{a:?}"
        );
        std::fs::remove_file(&path).unwrap();
        assert!(
            AuthorityFile::new(path.clone())
                .read(true, 1)
                .0
                .engaged_before
        );
        assert!(!AuthorityFile::new(path).read(false, 1).0.engaged_before);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
