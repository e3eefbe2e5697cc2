//! A service's input journal: the inputs of every tick it handled, appended before its output
//! is published, so that a restarted service replays them and resumes in exactly the state it
//! was killed in (the digest of a lockstep run does not change with a restart).
//!
//! Why a journal and not a snapshot of the state: every service is a deterministic function of
//! its input sequence (and the mission), so replaying the inputs rebuilds networks, filters,
//! random generators and planner memory exactly, without each library learning to serialise
//! itself. The cost is a replay at restart, a few hundred milliseconds for a whole mission.
//!
//! Format: fixed-size records `tick: u64 LE | the inputs' #[repr(C)] bytes | CRC-32 of both`.
//! A write is one `write(2)` of a whole record on an append-only file, so a SIGKILL leaves
//! every record that was written (the page cache keeps it); a torn record at the end — a crash
//! of the machine, not of the process — fails its checksum and is cut off on open.

use crate::topic::{bytes_of, from_bytes, Loggable};
use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

/// The inputs of one tick, as journaled: one sample or a tuple of samples.
pub trait Entry: Sized {
    /// Bytes of an entry.
    const LEN: usize;
    /// Appends the entry's `LEN` bytes to `out`.
    fn write_to(&self, out: &mut Vec<u8>);
    /// The entry in `bytes` (`LEN` of them); `None` if they are not a valid one.
    fn read_from(bytes: &[u8]) -> Option<Self>;
}

impl<A: Loggable> Entry for A {
    const LEN: usize = std::mem::size_of::<A>();
    fn write_to(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(bytes_of(self));
    }
    fn read_from(bytes: &[u8]) -> Option<Self> {
        from_bytes(bytes)
    }
}

/// Two samples that make one tick's inputs (e.g. the vehicle state and a setpoint).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pair<A, B>(pub A, pub B);

impl<A: Loggable, B: Loggable> Entry for Pair<A, B> {
    const LEN: usize = std::mem::size_of::<A>() + std::mem::size_of::<B>();
    fn write_to(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(bytes_of(&self.0));
        out.extend_from_slice(bytes_of(&self.1));
    }
    fn read_from(bytes: &[u8]) -> Option<Self> {
        let (a, b) = bytes.split_at_checked(std::mem::size_of::<A>())?;
        Some(Pair(from_bytes(a)?, from_bytes(b)?))
    }
}

/// A tick's inputs `E` and the sample `C` that came with them, if any (the planner: its pair,
/// and the ground command applied at that tick, zero when none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct With<E, C>(pub E, pub C);

impl<E: Entry, C: Loggable> Entry for With<E, C> {
    const LEN: usize = E::LEN + std::mem::size_of::<C>();
    fn write_to(&self, out: &mut Vec<u8>) {
        self.0.write_to(out);
        out.extend_from_slice(bytes_of(&self.1));
    }
    fn read_from(bytes: &[u8]) -> Option<Self> {
        let (e, c) = bytes.split_at_checked(E::LEN)?;
        Some(With(E::read_from(e)?, from_bytes(c)?))
    }
}

/// Why a journal could not be used; the message names the file.
#[derive(Debug, Clone, PartialEq)]
pub struct JournalError(pub String);

impl std::fmt::Display for JournalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for JournalError {}

/// An open journal, appending.
pub struct Journal<E: Entry> {
    file: File,
    path: PathBuf,
    buf: Vec<u8>,
    last_tick: Option<u64>,
    /// Why appending stopped (a full disk, an I/O error), once it has.
    stopped: Option<String>,
    _entry: std::marker::PhantomData<E>,
}

const TICK_LEN: usize = 8;
const CRC_LEN: usize = 4;

impl<E: Entry> Journal<E> {
    /// Bytes of one record.
    pub const RECORD: usize = TICK_LEN + E::LEN + CRC_LEN;

    /// Opens (or creates, owner-only) the journal at `path` and returns it with the entries
    /// already in it, oldest first. A torn last record is cut off; a bad record before the end
    /// is an error (the file is not this journal, or was changed).
    pub fn open(path: &Path) -> Result<(Self, Vec<(u64, E)>), JournalError> {
        let err = |what: &str, e: std::io::Error| {
            JournalError(format!(
                "{}: cannot {what} the journal: {e}",
                path.display()
            ))
        };
        let mut file = OpenOptions::new()
            .read(true)
            .append(true)
            .create(true)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW)
            .open(path)
            .map_err(|e| err("open", e))?;
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes).map_err(|e| err("read", e))?;
        let (entries, whole) = Self::decode(&bytes).map_err(|at| {
            JournalError(format!(
                "{}: record {at} of the journal is damaged (checksum or size); remove the file to start the service afresh",
                path.display()
            ))
        })?;
        if whole < bytes.len() {
            file.set_len(whole as u64).map_err(|e| err("trim", e))?;
        }
        let last_tick = entries.last().map(|(k, _)| *k);
        let journal = Journal {
            file,
            path: path.to_path_buf(),
            buf: Vec::with_capacity(Self::RECORD),
            last_tick,
            stopped: None,
            _entry: std::marker::PhantomData,
        };
        Ok((journal, entries))
    }

    /// The entries in `bytes` and how many bytes they fill; `Err(index)` names the first
    /// damaged record that is not the torn tail.
    fn decode(bytes: &[u8]) -> Result<(Vec<(u64, E)>, usize), usize> {
        let mut entries = Vec::with_capacity(bytes.len() / Self::RECORD);
        let records = bytes.chunks_exact(Self::RECORD);
        let count = records.len();
        for (i, rec) in records.enumerate() {
            let (body, crc) = rec.split_at(Self::RECORD - CRC_LEN);
            let whole = crc32fast::hash(body).to_le_bytes() == crc;
            let entry = whole
                .then(|| {
                    let tick = u64::from_le_bytes(body[..TICK_LEN].try_into().ok()?);
                    Some((tick, E::read_from(&body[TICK_LEN..])?))
                })
                .flatten();
            match entry {
                Some(e) => entries.push(e),
                // The last record of the file may be torn; anything before it may not.
                None if i + 1 == count => return Ok((entries, i * Self::RECORD)),
                None => return Err(i),
            }
        }
        Ok((entries, count * Self::RECORD))
    }

    /// Appends tick `tick`'s inputs, in one write of the whole record. A write that fails (a
    /// full disk, an I/O error) stops the journal, said once on stderr, instead of stopping the
    /// service: the journal only serves a restart, which from then on is best effort, while
    /// the flight must go on. (A torn last record is cut off when the journal is read.)
    pub fn append(&mut self, tick: u64, entry: &E) -> Result<(), JournalError> {
        if self.stopped.is_some() {
            return Ok(());
        }
        self.buf.clear();
        self.buf.extend_from_slice(&tick.to_le_bytes());
        entry.write_to(&mut self.buf);
        let crc = crc32fast::hash(&self.buf);
        self.buf.extend_from_slice(&crc.to_le_bytes());
        if let Err(e) = self.file.write_all(&self.buf) {
            let why = format!(
                "{}: cannot append tick {tick} to the journal: {e}; journaling stopped, a restart \
                 after tick {} is best effort",
                self.path.display(),
                self.last_tick.map_or("0".into(), |k| k.to_string())
            );
            eprintln!("{why}");
            self.stopped = Some(why);
            return Ok(());
        }
        self.last_tick = Some(tick);
        Ok(())
    }

    /// Why the journal stopped appending, if it did.
    pub fn stopped(&self) -> Option<&str> {
        self.stopped.as_deref()
    }

    /// The tick of the newest entry, if any.
    pub fn last_tick(&self) -> Option<u64> {
        self.last_tick
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{Header, PlannerSetpoint, VehicleState};

    fn state(tick: u64) -> VehicleState {
        VehicleState {
            header: Header {
                tick,
                ..Default::default()
            },
            yaw_rate: tick as f64 * 0.5,
            ..Default::default()
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("oats-journal-{}-{name}", std::process::id()));
        let _ = std::fs::remove_file(&dir);
        dir
    }

    #[test]
    fn entries_come_back_in_order_after_reopening() {
        let path = scratch("order");
        {
            let (mut j, old) = Journal::<Pair<VehicleState, PlannerSetpoint>>::open(&path).unwrap();
            assert!(old.is_empty());
            for k in 0..5 {
                j.append(k, &Pair(state(k), PlannerSetpoint::default()))
                    .unwrap();
            }
            assert_eq!(j.last_tick(), Some(4));
        }
        let (j, back) = Journal::<Pair<VehicleState, PlannerSetpoint>>::open(&path).unwrap();
        assert_eq!(back.len(), 5);
        for (k, (tick, Pair(s, _))) in back.iter().enumerate() {
            assert_eq!(*tick, k as u64);
            assert_eq!(s.yaw_rate, k as f64 * 0.5);
        }
        assert_eq!(j.last_tick(), Some(4));
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn a_torn_last_record_is_cut_off_and_appending_goes_on_after_it() {
        let path = scratch("torn");
        {
            let (mut j, _) = Journal::<VehicleState>::open(&path).unwrap();
            for k in 0..3 {
                j.append(k, &state(k)).unwrap();
            }
        }
        let len = std::fs::metadata(&path).unwrap().len();
        let f = OpenOptions::new().write(true).open(&path).unwrap();
        f.set_len(len - 5).unwrap();
        let (mut j, back) = Journal::<VehicleState>::open(&path).unwrap();
        assert_eq!(back.len(), 2);
        j.append(2, &state(2)).unwrap();
        drop(j);
        let (_, back) = Journal::<VehicleState>::open(&path).unwrap();
        assert_eq!(back.iter().map(|(k, _)| *k).collect::<Vec<_>>(), [0, 1, 2]);
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn a_damaged_record_before_the_end_is_an_error_naming_it() {
        let path = scratch("damaged");
        {
            let (mut j, _) = Journal::<VehicleState>::open(&path).unwrap();
            for k in 0..3 {
                j.append(k, &state(k)).unwrap();
            }
        }
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[Journal::<VehicleState>::RECORD + 10] ^= 0x40;
        std::fs::write(&path, &bytes).unwrap();
        let e = Journal::<VehicleState>::open(&path).err().unwrap();
        assert!(e.0.contains("record 1"), "{e}");
        assert!(e.0.contains(&path.display().to_string()), "{e}");
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn a_symlink_is_not_followed() {
        let path = scratch("link");
        let target = scratch("link-target");
        std::fs::write(&target, b"precious").unwrap();
        std::os::unix::fs::symlink(&target, &path).unwrap();
        assert!(Journal::<VehicleState>::open(&path).is_err());
        assert_eq!(std::fs::read(&target).unwrap(), b"precious");
        std::fs::remove_file(&path).unwrap();
        std::fs::remove_file(&target).unwrap();
    }
}
