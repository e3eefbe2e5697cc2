//! The rendered camera's frames kept with the run: every `camera.record_every`-th frame the
//! camera publishes is written as a JPEG into the run's `frames/` folder, named by its tick,
//! encoded straight from the sample where it lies in shared memory. `oats export` puts them
//! on a `foxglove.CompressedImage` channel and `oats report` draws a contact sheet of them.
//!
//! Beside the flight log, not in it: the log is fixed-size, checksummed records at the tick
//! rate (a 900-KB frame a tick would be 1 GB a mission), while a kept frame is a
//! variable-size, decimated, compressed image that any viewer opens as it is. A frame that
//! cannot be written (a full disk) stops the keeping of frames, never the mission. The folder
//! and its files are made as the rest of the run folder is (`folder.rs`: 0700 and 0600, new,
//! never through a symbolic link).

use super::folder::Folder;
use crate::kept_frames::{encode_jpeg, frame_name, FRAMES_DIR};
use crate::sys::exit::Failure;
use oats_shared::config::MissionConfig;
use oats_shared::frame::FrameReader;
use oats_shared::topic::CameraFrameTopic;
use oats_shared::wire::CameraFrame;
use oats_shared::Mesh;
use std::io::Write as _;

/// What was kept of the frames, for the summary.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Kept {
    /// Frames written, and their bytes.
    pub frames: u64,
    pub bytes: u64,
    /// Frames due to be kept that the reader never saw (overwritten in its ring while the
    /// launcher was busy).
    pub missed: u64,
    /// Why keeping frames stopped, if it did.
    pub error: Option<String>,
}

/// The launcher's reader of the camera's frames and the frames it keeps.
pub struct FrameKeeper {
    reader: FrameReader<CameraFrameTopic>,
    dir: Folder,
    /// A frame is kept when its tick is a multiple of this (ticks between frames × frames
    /// between kept ones).
    every_ticks: u64,
    /// The newest tick due to be kept that was seen.
    newest_due: Option<u64>,
    pub kept: Kept,
}

impl FrameKeeper {
    /// The keeper of a rendered mission that keeps frames (`camera.record_every` > 0), made
    /// before the camera starts; `None` otherwise.
    pub fn open(mesh: &Mesh, m: &MissionConfig, run: &Folder) -> Result<Option<Self>, Failure> {
        let c = &m.camera;
        let Some(every) = c.frame_every(m.timing.dt_s.0) else {
            return Ok(None);
        };
        if c.model != oats_shared::config::CameraModel::Rendered || c.record_every == 0 {
            return Ok(None);
        }
        let dir = run.subfolder(FRAMES_DIR).map_err(|e| {
            Failure::runtime(format!("{}: {e}", run.path().join(FRAMES_DIR).display()))
        })?;
        Ok(Some(FrameKeeper {
            reader: FrameReader::open(mesh)?,
            dir,
            every_ticks: every * c.record_every,
            newest_due: None,
            kept: Kept::default(),
        }))
    }

    /// Reads every frame waiting and keeps those due.
    pub fn drain(&mut self) -> Result<(), Failure> {
        loop {
            let (dir, every, stopped) = (&self.dir, self.every_ticks, self.kept.error.is_some());
            let newest = self.newest_due;
            let seen = self.reader.read_next(|f| {
                let k = f.header.tick;
                // Due, and not a repeat (a restarted service upstream) of a frame already kept.
                let due = k.is_multiple_of(every) && newest.is_none_or(|n| k > n);
                let written = (due && !stopped).then(|| keep(dir, f));
                (k, due, written)
            })?;
            let Some((tick, due, written)) = seen else {
                return Ok(());
            };
            if !due {
                continue;
            }
            self.kept.missed += self.due_between(tick);
            self.newest_due = Some(tick);
            match written {
                Some(Ok(bytes)) => {
                    self.kept.frames += 1;
                    self.kept.bytes += bytes;
                }
                Some(Err(why)) => {
                    eprintln!("oats: frames are no longer kept: {why}");
                    self.kept.error = Some(why);
                }
                None => {}
            }
        }
    }
}

/// Frames due (a tick a multiple of `every`) before `tick` and after `newest`, the newest one
/// seen (none: from tick 0 on).
fn due_between(newest: Option<u64>, tick: u64, every: u64) -> u64 {
    match newest {
        None => tick.div_ceil(every),
        Some(n) => (tick.saturating_sub(n)).div_ceil(every).saturating_sub(1),
    }
}

impl FrameKeeper {
    fn due_between(&self, tick: u64) -> u64 {
        due_between(self.newest_due, tick, self.every_ticks)
    }

    /// The flight ended at `last_tick`: the frames due up to it that were never seen are
    /// missed too.
    pub fn finish(&mut self, last_tick: u64) {
        if self.newest_due.is_none_or(|n| last_tick > n) {
            self.kept.missed += self.due_between(last_tick + 1);
            self.newest_due = Some(last_tick);
        }
    }
}

/// Writes frame `f` as its JPEG (whole or not at all: a `.part` file renamed); its bytes.
fn keep(dir: &Folder, f: &CameraFrame) -> Result<u64, String> {
    let name = frame_name(f.header.tick);
    let part = format!(".{name}.part");
    let write = || -> Result<u64, String> {
        let file = dir.create(&part).map_err(|e| e.to_string())?;
        let mut out = std::io::BufWriter::new(file);
        encode_jpeg(&mut out, f.width, f.height, &f.pixels)?;
        out.flush().map_err(|e| e.to_string())?;
        let bytes = out.get_ref().metadata().map_err(|e| e.to_string())?.len();
        dir.rename(&part, &name).map_err(|e| e.to_string())?;
        Ok(bytes)
    };
    write().map_err(|e| {
        let _ = dir.remove(&part);
        format!("{}: {e}", dir.path().join(&name).display())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_frames_due_between_two_seen_are_counted_missed() {
        // Every 20th tick is due.
        assert_eq!(due_between(None, 0, 20), 0, "the first frame seen first");
        assert_eq!(due_between(None, 40, 20), 2, "ticks 0 and 20 never seen");
        assert_eq!(due_between(Some(40), 60, 20), 0, "the next one");
        assert_eq!(due_between(Some(40), 100, 20), 2, "60 and 80");
        // At the end: due ticks up to and with the last one (finish's `last + 1`).
        assert_eq!(due_between(Some(580), 600, 20), 0);
        assert_eq!(due_between(Some(560), 600, 20), 1);
        assert_eq!(due_between(None, 600, 20), 30, "none seen in 600 ticks");
        assert_eq!(due_between(Some(600), 590, 20), 0, "an older tick: nothing");
    }
}
