//! `oats clean`: removes the meshes (shared memory, folders, registrations) of processes that
//! died, and says which.

use crate::sys::exit::Failure;
use clap::Args;

#[derive(Args)]
pub struct CleanArgs {}

impl crate::Run for CleanArgs {
    fn run(self) -> Result<(), Failure> {
        let removed = crate::sys::registry::clean_stale();
        for id in &removed {
            crate::say!("removed {id}");
        }
        crate::say!("{} stale mesh(es) removed", removed.len());
        Ok(())
    }
}
