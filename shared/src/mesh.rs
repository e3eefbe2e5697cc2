//! One isolated mesh instance: an iceoryx2 node whose resources carry the mesh's own prefix
//! and live under the mesh's own root folder.
//!
//! Two meshes with different ids never see each other's services, even with equal topic
//! names (DESIGN.md: same prefix = cross-talk). Each process of a mesh opens one [`Mesh`].

use crate::pubsub::{MeshPublisher, MeshSubscriber, ReaderKind};
use crate::topic::Topic;
use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use std::fmt;
use std::path::PathBuf;

/// Environment variable that moves every mesh's root folder (default
/// `/dev/shm/oats-mesh-<uid>`).
pub const ROOT_ENV: &str = "OATS_MESH_ROOT";
/// Folder under which each mesh instance keeps its iceoryx2 files, one sub-folder per id.
/// The mesh root is per user: `/dev/shm/oats-mesh-<uid>` (see [`mesh_root`]). On tmpfs, beside
/// the mesh's shared memory, so a mesh never touches the disk: a start makes some 200 files
/// and sockets there (nodes, services, events) and removes them at the end, which on an ext4
/// `/tmp` cost its inode allocator more the more files had recently been removed (the test
/// suite took 17 % less CPU time once the root was on tmpfs), and would wear an onboard
/// computer's SD card.
pub const DEFAULT_ROOT_PREFIX: &str = "/dev/shm/oats-mesh-";
/// Characters of the mission name a mesh id starts with (ids are short: they appear twice in
/// every socket path, see [`MeshId::ensure_dir`]).
const STEM_LEN: usize = 4;
/// Longest unix socket path (`sun_path` less its terminating NUL).
const SOCKET_PATH_MAX: usize = 107;
/// Decimal digits of an iceoryx2 port id in a socket name: measured 30 here (the id packs pid,
/// counter and time into a u128); two to spare.
const PORT_ID_DIGITS: usize = 32;
/// Where iceoryx2 puts shared memory; files there carry the mesh prefix.
pub const SHM_DIR: &str = "/dev/shm";

pub use crate::error::MeshError;

/// Longest mesh id: iceoryx2's socket paths (root folder + prefix + service hash) must fit
/// the 108 bytes of a Unix socket address; 25 characters is where they stop fitting here.
pub const MAX_ID_LEN: usize = 24;

/// The id of a mesh instance: 1 to [`MAX_ID_LEN`] characters of `[A-Za-z0-9-]`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct MeshId(String);

impl MeshId {
    /// The id `id`, if it is 1 to `MAX_ID_LEN` characters of `[A-Za-z0-9-]`.
    pub fn new(id: &str) -> Result<Self, MeshError> {
        let ok = !id.is_empty()
            && id.len() <= MAX_ID_LEN
            && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '-');
        if ok {
            Ok(MeshId(id.to_string()))
        } else {
            Err(MeshError::new(
                format!("invalid mesh id {id:?}"),
                format!("use 1 to {MAX_ID_LEN} characters of letters, digits and '-'"),
            ))
        }
    }

    /// A fresh id, unique on this machine: up to 8 characters of `stem`, then the pid and the
    /// monotonic time in base 36 (a process making two ids gets two times).
    pub fn unique(stem: &str) -> Self {
        let stem: String = stem
            .chars()
            .filter(|c| c.is_ascii_alphanumeric() || *c == '-')
            .take(STEM_LEN)
            .collect();
        let nanos = crate::clock::monotonic_ns() % 36u64.pow(7);
        MeshId(format!(
            "{stem}-{}-{}",
            base36(std::process::id() as u64),
            base36(nanos)
        ))
    }

    /// The id as written.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The iceoryx2 prefix of every resource of this mesh.
    pub fn prefix(&self) -> String {
        format!("oats_{}_", self.0)
    }

    /// The folder of this mesh's iceoryx2 files (not the shared memory).
    pub fn root_dir(&self) -> PathBuf {
        mesh_root().join(&self.0)
    }

    /// Creates the mesh root and this mesh's folder owner-only, checking an existing one is
    /// this user's and closed to others.
    pub fn ensure_dir(&self) -> Result<(), MeshError> {
        self.check_socket_paths_fit()?;
        ensure_private_root()?;
        private_dir(&self.root_dir())
    }

    /// iceoryx2 names each event socket `<root>/<id>/oats_<id>_<port id>.event`, and a unix
    /// socket's path has at most [`SOCKET_PATH_MAX`] bytes: a longer mesh root makes every
    /// listener fail ("SocketNameTooLong", deep inside iceoryx2), so it is refused here, named.
    pub fn check_socket_paths_fit(&self) -> Result<(), MeshError> {
        let longest = self.root_dir().as_os_str().len()
            + 1
            + self.prefix().len()
            + PORT_ID_DIGITS
            + ".event".len();
        if longest > SOCKET_PATH_MAX {
            let root = mesh_root();
            return Err(MeshError::new(
                format!("mesh root {}", root.display()),
                format!(
                    "is too long for the mesh's sockets ({longest} of at most {SOCKET_PATH_MAX} bytes); \
                     set {ROOT_ENV} to a folder at most {} bytes long",
                    root.as_os_str().len() - (longest - SOCKET_PATH_MAX)
                ),
            ));
        }
        Ok(())
    }

    /// The iceoryx2 configuration that isolates this mesh.
    pub fn iceoryx_config(&self) -> Result<Config, MeshError> {
        let mut config = Config::default();
        config.global.prefix = FileName::new(self.prefix().as_bytes())
            .map_err(|e| MeshError::new("mesh prefix", format!("{e:?}")))?;
        let root = format!("{}/", self.root_dir().display());
        let root = Path::new(root.as_bytes())
            .map_err(|e| MeshError::new(format!("mesh root folder {root}"), format!("{e:?}")))?;
        config.global.set_root_path(&root);
        Ok(config)
    }

    /// Files of this mesh that exist now: shared memory and the root folder's files.
    /// Empty once every process of the mesh has exited and [`MeshId::remove_files`] ran.
    pub fn files(&self) -> Vec<PathBuf> {
        let prefix = self.prefix();
        let mut found = Vec::new();
        if let Ok(entries) = std::fs::read_dir(SHM_DIR) {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    found.push(e.path());
                }
            }
        }
        collect_files(&self.root_dir(), &mut found);
        found
    }

    /// Removes what iceoryx2 leaves after a clean exit (its `global_mgmt` file and empty
    /// folders) and what dead nodes left. Call only when no process of the mesh is running.
    pub fn remove_files(&self) {
        for f in self.files() {
            let _ = std::fs::remove_file(&f);
        }
        let _ = std::fs::remove_dir_all(self.root_dir());
    }
}

fn base36(mut v: u64) -> String {
    const DIGITS: &[u8; 36] = b"0123456789abcdefghijklmnopqrstuvwxyz";
    let mut out = Vec::new();
    loop {
        out.push(DIGITS[(v % 36) as usize]);
        v /= 36;
        if v == 0 {
            break;
        }
    }
    out.reverse();
    String::from_utf8(out).expect("ascii digits")
}

fn collect_files(dir: &std::path::Path, out: &mut Vec<PathBuf>) {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                collect_files(&p, out);
            } else {
                out.push(p);
            }
        }
    }
}

impl fmt::Display for MeshId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// Silences iceoryx2 below warnings unless the user asks for more with `IOX2_LOG_LEVEL`.
pub fn quiet_iceoryx_logs() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// A process's membership of one mesh instance.
pub struct Mesh {
    id: MeshId,
    config: Config,
    node: Node<ipc::Service>,
}

impl fmt::Debug for Mesh {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Mesh").field("id", &self.id).finish()
    }
}

impl Mesh {
    /// Joins mesh `id` as node `node_name`. Stale resources of dead nodes of this mesh are
    /// removed while the node is created (iceoryx2's `cleanup_dead_nodes_on_creation`).
    pub fn open(id: &MeshId, node_name: &str) -> Result<Self, MeshError> {
        quiet_iceoryx_logs();
        let config = id.iceoryx_config()?;
        id.ensure_dir()?;
        let name = NodeName::new(node_name)
            .map_err(|e| MeshError::new(format!("node name {node_name:?}"), format!("{e:?}")))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| MeshError::new(format!("join mesh {id} as {node_name}"), e))?;
        tighten_global_mgmt(id);
        Ok(Mesh {
            id: id.clone(),
            config,
            node,
        })
    }

    /// Creates mesh `id` as its first node `node_name` (the launcher, before it starts any
    /// service), its management segment made owner-only by this process before iceoryx2 can
    /// make it open to all (`mgmt_segment`).
    pub fn create(id: &MeshId, node_name: &str) -> Result<Self, MeshError> {
        let rest = mgmt_segment_name()?;
        crate::mgmt_segment::precreate(std::path::Path::new(SHM_DIR), &id.prefix(), &rest)
            .map_err(|e| MeshError::new(format!("create mesh {id}"), e))?;
        Self::open(id, node_name)
    }

    /// The id of the mesh joined.
    pub fn id(&self) -> &MeshId {
        &self.id
    }

    /// This process's iceoryx2 node in the mesh.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// The iceoryx2 configuration of this mesh (its prefix and root folder).
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// A publisher on topic `T` that wakes its readers.
    pub fn publisher<T: Topic>(&self) -> Result<MeshPublisher<T::Payload>, MeshError> {
        MeshPublisher::open(&self.node, T::NAME, T::WAKES_READERS)
    }

    /// A subscriber on topic `T`, attachable to a [`crate::ServiceLoop`].
    pub fn subscriber<T: Topic>(
        &self,
        kind: ReaderKind,
    ) -> Result<MeshSubscriber<T::Payload>, MeshError> {
        MeshSubscriber::open(&self.node, T::NAME, kind)
    }

    /// A reader of topic `T` that is never woken and costs the writers nothing.
    pub fn polled_reader<T: Topic>(
        &self,
    ) -> Result<crate::pubsub::PolledReader<T::Payload>, MeshError> {
        crate::pubsub::PolledReader::open(&self.node, T::NAME, ReaderKind::Lossy)
    }

    /// A reader of topic `T` with `kind`'s buffer that no write wakes: for an input read only
    /// when another one arrives (the state a planner plans from when its estimate comes), so
    /// the writer notifies one reader less and the reader wakes once per tick, not twice.
    pub fn unwoken_reader<T: Topic>(
        &self,
        kind: ReaderKind,
    ) -> Result<crate::pubsub::PolledReader<T::Payload>, MeshError> {
        crate::pubsub::PolledReader::open(&self.node, T::NAME, kind)
    }

    /// How many processes publish topic `T` now (an external node's arrival, say).
    pub fn writers<T: Topic>(&self) -> Result<usize, MeshError> {
        crate::pubsub::writer_count::<T::Payload>(&self.node, T::NAME)
    }

    /// Names of the nodes that read topic `T` now (one entry per subscriber).
    pub fn readers<T: Topic>(&self) -> Result<Vec<String>, MeshError> {
        let ids = crate::pubsub::reader_nodes::<T::Payload>(&self.node, T::NAME)?;
        let mut names = std::collections::HashMap::new();
        Node::<ipc::Service>::list(&self.config, |state| {
            if let NodeState::Alive(view) = &state {
                let name = view
                    .details()
                    .as_ref()
                    .map(|d| d.name().to_string())
                    .unwrap_or_default();
                names.insert(view.id().value(), name);
            }
            CallbackProgression::Continue
        })
        .map_err(|e| MeshError::new("list nodes", format!("{e:?}")))?;
        let mut out: Vec<String> = ids
            .iter()
            .map(|id| names.get(id).cloned().unwrap_or_else(|| "?".into()))
            .collect();
        out.sort();
        Ok(out)
    }

    /// Names and states of the nodes of this mesh: `(name, pid, alive)`.
    pub fn nodes(&self) -> Result<Vec<NodeInfo>, MeshError> {
        let mut nodes = Vec::new();
        Node::<ipc::Service>::list(&self.config, |state| {
            match &state {
                NodeState::Alive(view) => nodes.push(NodeInfo::from_view(view, true)),
                NodeState::Dead(view) => nodes.push(NodeInfo::from_view(view, false)),
                _ => {}
            }
            CallbackProgression::Continue
        })
        .map_err(|e| MeshError::new("list nodes", format!("{e:?}")))?;
        Ok(nodes)
    }

    /// Removes the resources of nodes whose process died. Returns how many were cleaned.
    pub fn cleanup_dead_nodes(&self) -> usize {
        self.node.try_cleanup_dead_nodes().cleanups as usize
    }
}

/// One node of a mesh, as `Node::list` sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeInfo {
    /// The node's name, empty if its details are unreadable.
    pub name: String,
    /// Its process id (0 if unreadable).
    pub pid: u32,
    /// Whether its process is alive (false: a dead node whose resources remain).
    pub alive: bool,
}

impl NodeInfo {
    fn from_view<V: NodeView>(view: &V, alive: bool) -> Self {
        let (name, pid) = view
            .details()
            .as_ref()
            .map(|d| (d.name().to_string(), d.process_id().value() as u32))
            .unwrap_or_default();
        NodeInfo { name, pid, alive }
    }
}

use iceoryx2::node::NodeView;

/// The folder under which every mesh of this user lives: `$OATS_MESH_ROOT`, or
/// `/dev/shm/oats-mesh-<uid>`. One per user, so no other user owns a folder a mesh writes into.
pub fn mesh_root() -> PathBuf {
    std::env::var_os(ROOT_ENV)
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            // SAFETY: getuid has no preconditions and cannot fail.
            let uid = unsafe { libc::getuid() };
            PathBuf::from(format!("{DEFAULT_ROOT_PREFIX}{uid}"))
        })
}

/// Creates `dir` owner-only (0700) if missing, and refuses one that another user owns or that
/// others may write: a planted folder or link there could redirect what a mesh writes.
fn private_dir(dir: &std::path::Path) -> Result<(), MeshError> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    let what = || format!("mesh folder {}", dir.display());
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(MeshError::new(what(), e)),
    }
    let meta = std::fs::symlink_metadata(dir).map_err(|e| MeshError::new(what(), e))?;
    // SAFETY: getuid has no preconditions and cannot fail.
    let me = unsafe { libc::getuid() };
    if !meta.is_dir() || meta.uid() != me {
        return Err(MeshError::new(
            what(),
            format!(
                "is not a folder of this user (uid {me}); remove it or set {ROOT_ENV} to a \
                 folder of your own"
            ),
        ));
    }
    if meta.permissions().mode() & 0o077 != 0 {
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
            .map_err(|e| MeshError::new(what(), e))?;
    }
    Ok(())
}

/// The mesh root, owner-only.
pub fn ensure_private_root() -> Result<(), MeshError> {
    private_dir(&mesh_root())
}

/// The name iceoryx2 gives a mesh's management segment after the mesh's prefix, learnt once
/// per process from a throw-away mesh of a random name (created, read, removed).
fn mgmt_segment_name() -> Result<String, MeshError> {
    static NAME: std::sync::OnceLock<Result<String, String>> = std::sync::OnceLock::new();
    NAME.get_or_init(|| {
        let probe = MeshId::unique("probe");
        let learnt = (|| {
            let mesh = Mesh::open(&probe, "probe").map_err(|e| e.to_string())?;
            let rest = crate::mgmt_segment::name_after_prefix(
                std::path::Path::new(SHM_DIR),
                &probe.prefix(),
            );
            drop(mesh);
            rest.ok_or_else(|| "iceoryx2 made no management segment".to_string())
        })();
        probe.remove_files();
        learnt
    })
    .clone()
    .map_err(|e| MeshError::new("learn the management segment's name", e))
}

/// iceoryx2 0.10 creates its global management segment world-writable (0666: it is meant to
/// be shared between users), and another user who overwrote it would block every later node of
/// the mesh. A mesh is one user's, so the file is made owner-only right after the node that
/// created it exists; every process of the mesh does this, whichever came first.
fn tighten_global_mgmt(id: &MeshId) {
    use std::os::unix::fs::PermissionsExt;
    let prefix = id.prefix();
    for e in std::fs::read_dir(SHM_DIR).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with(&prefix) && name.ends_with("global_mgmt") {
            let _ = std::fs::set_permissions(e.path(), std::fs::Permissions::from_mode(0o600));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_checked() {
        assert!(MeshId::new("mission-1").is_ok());
        assert!(MeshId::new("").is_err());
        assert!(MeshId::new("has space").is_err());
        assert!(MeshId::new(&"a".repeat(MAX_ID_LEN + 1)).is_err());
    }

    #[test]
    fn unique_ids_fit_and_differ() {
        let a = MeshId::unique("a-very-long-stem-name");
        let b = MeshId::unique("a-very-long-stem-name");
        assert_ne!(a, b);
        assert!(MeshId::new(a.as_str()).is_ok(), "{a}");
        assert_eq!(base36(0), "0");
        assert_eq!(base36(36 * 36 - 1), "zz");
    }
}
