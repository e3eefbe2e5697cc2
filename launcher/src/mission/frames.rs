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
use std::path::Path;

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
    pub fn open(mesh: &Mesh, m: &MissionConfig, run_dir: &Path) -> Result<Option<Self>, Failure> {
        let c = &m.camera;
        let Some(every) = c.frame_every(m.timing.dt_s.0) else {
            return Ok(None);
        };
        if c.model != oats_shared::config::CameraModel::Rendered || c.record_every == 0 {
            return Ok(None);
        }
        let dir = Folder::open(run_dir)
            .and_then(|run| run.subfolder(FRAMES_DIR))
            .map_err(|e| {
                Failure::runtime(format!("{}: {e}", run_dir.join(FRAMES_DIR).display()))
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
            let seen = self.reader.read_next(|f| {
                let k = f.header.tick;
                let due = k.is_multiple_of(every);
                let written = (due && !stopped).then(|| keep(dir, f));
                (k, due, written)
            })?;
            let Some((tick, due, written)) = seen else {
                return Ok(());
            };
            if !due {
                continue;
            }
            // A repeat (a restarted service downstream) is a frame already kept.
            if self.newest_due.is_some_and(|n| tick <= n) {
                continue;
            }
            let gap = self
                .newest_due
                .map_or(tick / every, |n| (tick - n) / every - 1);
            self.kept.missed += gap;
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
