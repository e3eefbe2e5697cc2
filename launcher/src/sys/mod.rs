//! What every part of the launcher stands on, none of it about missions: exit codes and the
//! error type, standard output that survives a closed pipe, child processes, CPU affinity and
//! real-time scheduling, files written safely (and small state files rewritten in place), and
//! the registry of meshes on this machine.

pub(crate) mod child;
pub(crate) mod cpu;
pub(crate) mod exit;
pub(crate) mod in_place_file;
pub(crate) mod out;
pub(crate) mod output_file;
pub(crate) mod realtime;
pub(crate) mod registry;
