//! What a restarted bridge needs from the one before it, in the run's restart folder: the
//! mission's clock (its origin and, while paused, when the pause began), and the link's
//! authority (whether this mission had engaged the vehicle, the re-engagements spent, the
//! autopilot it was bound to). Without them a restarted bridge would arm a vehicle that
//! disarmed itself, or bind to whoever spoke first.

use super::link::Binding;
use crate::exit::Failure;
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

    /// What the bridge before this one left (nothing for the mission's first).
    pub fn read(&mut self) -> (Authority, Option<Binding>) {
        let saved: Saved = std::fs::read(&self.path)
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
            .unwrap_or_default();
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

/// Writes `bytes` to `path` whole or not at all (a bridge killed mid-write leaves the old).
fn write_whole(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| Failure::runtime(format!("{}: {e}", path.display())))
}
