//! `oats bench`: the benchmarks of the mesh, one file each. `ipc.rs` also holds the
//! subcommand list ([`BenchCommand`]) and its dispatch ([`run`]).

mod accuracy;
mod faults;
mod inspect;
mod ipc;
mod mission;
mod soak;

pub(crate) use ipc::{run, BenchCommand};
