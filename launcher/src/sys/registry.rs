//! Which meshes run on this machine: each launcher registers its mesh in the mesh's own folder
//! (`<mesh root>/<id>/launcher.json`), which is removed with the mesh's files when it ends.

use oats_shared::{MeshError, MeshId};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

const FILE: &str = "launcher.json";

/// A running mesh.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Registration {
    pub mesh: String,
    pub mission: String,
    pub pid: u32,
    pub started_unix_s: u64,
    pub run_dir: PathBuf,
    /// Restarts so far, by service name (rewritten by the launcher at each restart).
    #[serde(default)]
    pub restarts: std::collections::BTreeMap<String, u32>,
    /// The iceoryx2 config a node of another language opens the mesh with (its prefix and
    /// root), and the wire layout's hash (`oats schema`): all a foreign reader needs to attach.
    #[serde(default)]
    pub iceoryx2_config: PathBuf,
    #[serde(default)]
    pub layout_hash: String,
}

fn now_unix() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

pub fn register(id: &MeshId, mission: &str, run_dir: &Path) -> Result<Registration, MeshError> {
    let run_dir = std::fs::canonicalize(run_dir).unwrap_or_else(|_| run_dir.to_path_buf());
    let r = Registration {
        mesh: id.to_string(),
        mission: mission.to_string(),
        pid: std::process::id(),
        started_unix_s: now_unix(),
        run_dir: run_dir.clone(),
        restarts: Default::default(),
        iceoryx2_config: run_dir.join("config/iceoryx2.toml"),
        layout_hash: oats_shared::layout::layout_hash(&oats_shared::topic::layouts()),
    };
    id.ensure_dir()?;
    write(id, &r)?;
    Ok(r)
}

/// Writes the registration whole to a temporary file and renames it over the old one, so a
/// reader never sees half a file.
///
/// The temporary file is created new (O_CREAT|O_EXCL|O_NOFOLLOW, owner-only) in the mesh's
/// own owner-only folder, so nothing planted there can be written through.
pub fn write(id: &MeshId, r: &Registration) -> Result<(), MeshError> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let text = serde_json::to_string_pretty(r)
        .map_err(|e| MeshError::new("encode the registration", e))?;
    let (tmp, path) = (
        id.root_dir()
            .join(format!("{FILE}.{}.tmp", std::process::id())),
        id.root_dir().join(FILE),
    );
    let _ = std::fs::remove_file(&tmp);
    let result = std::fs::File::options()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW)
        .open(&tmp)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .and_then(|_| std::fs::rename(&tmp, &path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|e| MeshError::new(path.display().to_string(), e))
}

/// The registration of mesh `id` as it is now, if its launcher still runs.
pub fn current(id: &str) -> Option<Registration> {
    running().into_iter().find(|r| r.mesh == id)
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| !s.contains(") Z "))
}

/// The registered meshes whose launcher still runs.
pub fn running() -> Vec<Registration> {
    let root = oats_shared::mesh::mesh_root();
    let mut out: Vec<Registration> = std::fs::read_dir(root)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| std::fs::read_to_string(e.path().join(FILE)).ok())
        .filter_map(|t| serde_json::from_str::<Registration>(&t).ok())
        .filter(|r| alive(r.pid))
        .collect();
    out.sort_by_key(|r| r.started_unix_s);
    out
}

/// The one running mesh with this id (or the only one, without an id).
pub fn find(id: Option<&str>) -> Result<Registration, crate::sys::exit::Failure> {
    use crate::sys::exit::Failure;
    let all = running();
    match id {
        Some(id) => all.into_iter().find(|r| r.mesh == id).ok_or_else(|| {
            Failure::with_code(1, format!("no mesh {id:?} is running (see `oats list`)"))
        }),
        None => match all.len() {
            0 => Err(Failure::with_code(
                1,
                "no mesh is running: start one with `oats start`",
            )),
            1 => Ok(all.into_iter().next().expect("one")),
            n => Err(Failure::usage(format!(
                "{n} meshes are running ({}): name one",
                all.iter()
                    .map(|r| r.mesh.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))),
        },
    }
}

pub fn uptime_s(r: &Registration) -> u64 {
    now_unix().saturating_sub(r.started_unix_s)
}

/// The pid a mesh id made by `MeshId::unique` carries (`stem-<pid base 36>-<time>`).
fn pid_of_unique_id(id: &str) -> Option<u32> {
    let mut parts = id.rsplit('-');
    let (_time, pid) = (parts.next()?, parts.next()?);
    u32::from_str_radix(pid, 36).ok()
}

/// Whether a running process was started for mesh `id` (a service outliving its launcher
/// for a moment, or an inspector): its command line names the mesh.
fn in_use(id: &str) -> bool {
    std::fs::read_dir("/proc")
        .into_iter()
        .flatten()
        .flatten()
        .any(|e| {
            std::fs::read(e.path().join("cmdline"))
                .is_ok_and(|cmd| cmd.split(|b| *b == 0).any(|arg| arg == id.as_bytes()))
        })
}

/// Meshes left by processes that died (a launcher killed with SIGKILL, a crashed test): those
/// whose registered launcher is dead, or, unregistered, whose id's creator is dead. Their
/// shared memory and folders are removed; returns the ids removed. A mesh of a live process is
/// never touched.
pub fn clean_stale() -> Vec<String> {
    let root = oats_shared::mesh::mesh_root();
    let mut removed = Vec::new();
    for e in std::fs::read_dir(&root).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Ok(id) = MeshId::new(&name) else { continue };
        let owner = std::fs::read_to_string(e.path().join(FILE))
            .ok()
            .and_then(|t| serde_json::from_str::<Registration>(&t).ok())
            .map(|r| r.pid)
            .or_else(|| pid_of_unique_id(&name));
        if owner.is_some_and(|pid| !alive(pid)) && !in_use(&name) {
            id.remove_files();
            removed.push(name);
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_unique_id_names_its_creator() {
        let id = MeshId::unique("town-block");
        assert_eq!(pid_of_unique_id(id.as_str()), Some(std::process::id()));
        assert_eq!(pid_of_unique_id("plain"), None);
    }
}
