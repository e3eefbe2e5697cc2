//! The flight log: every sample of every topic, in arrival order, after a versioned header.
//!
//! Format (bincode 2, standard configuration): a [`LogHeader`], then records
//! `(topic code: u8, payload: Vec<u8>, crc32: u32)` where the payload is the sample's
//! `#[repr(C)]` bytes. Every [`SYNC_EVERY`] records a sync marker ([`SYNC`], 8 bytes that no
//! record starts with), as ULog has: a reader that meets a damaged record skips to the next
//! marker and reads on. Records are written whole and flushed in batches, so after a crash the
//! file is readable up to its last whole record. A log the recorder closed ends with an end
//! mark ([`END`]); a file without one was cut off, even where it ends between two records (a
//! crash right after a flush), and [`Reader`] says so.

mod ending;
mod reader;

pub use ending::Ending;
pub use reader::{Damage, Reader, DAMAGE_KEPT};
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};

/// The tag a flight log starts with, in its header's `magic`.
pub const MAGIC: &str = "oats-flight-log";
/// 2: the target estimate carries every prediction model's points; 3: each record carries a
/// CRC-32 of its topic and bytes; 4: sync markers, the heartbeat says the log's state; 5: the
/// end mark.
pub const VERSION: u32 = 5;

/// The oldest version this build reads: 4 is 5 without the end mark (so it cannot say whether
/// a version-4 log that ends between two records was cut off).
pub const OLDEST_READ: u32 = 4;

/// The sync marker: its first byte is no topic's code, so at a record's start it cannot be
/// taken for a record.
pub const SYNC: [u8; 8] = [0xff, 0x4f, 0x41, 0x54, 0x53, 0x2f, 0xbb, 0x12];

/// The end mark, after the last record of a log its recorder closed. Like the sync marker it
/// starts with a byte that is no topic's code, and it is far from the sync marker in bits.
pub const END: [u8; 8] = [0xfe, 0x45, 0x4e, 0x44, 0x2f, 0x4f, 0x41, 0x54];

/// Records between two sync markers: what a damaged byte can cost at most (~40 KB of a log).
pub const SYNC_EVERY: u64 = 256;

/// The first thing in a flight log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogHeader {
    /// Always `MAGIC`.
    pub magic: String,
    /// The format version it was written in (`VERSION`).
    pub version: u32,
    /// The mission's name (`mission.name`).
    pub mission: String,
    /// The mission's seed (`mission.seed`).
    pub seed: u64,
    /// Simulated seconds per tick (`timing.dt_s`).
    pub dt_s: f64,
}

pub use crate::topic::{LogTopic, Record};

pub use crate::topic::{bytes_of, from_bytes, Loggable};

fn config() -> bincode::config::Configuration {
    bincode::config::standard()
}

/// Writes a flight log.
pub struct LogWriter<W: Write> {
    out: W,
    /// Records written so far (sync markers not counted).
    pub records: u64,
}

impl<W: Write> LogWriter<W> {
    /// A log on `out`, its header written first.
    pub fn new(mut out: W, header: &LogHeader) -> Result<Self, LogError> {
        bincode::serde::encode_into_std_write(header, &mut out, config())
            .map_err(|e| encode_error(&e))?;
        Ok(LogWriter { out, records: 0 })
    }

    /// Appends `sample` as a record of its topic.
    pub fn record<T: Loggable>(&mut self, sample: &T) -> Result<(), LogError> {
        self.record_raw(T::TOPIC, bytes_of(sample))
    }

    /// Appends `bytes` as a record of `topic`, with its CRC-32; a sync marker after every
    /// `SYNC_EVERY` records.
    pub fn record_raw(&mut self, topic: LogTopic, bytes: &[u8]) -> Result<(), LogError> {
        let crc = checksum(topic as u8, bytes);
        // What bincode's standard configuration writes for `(topic, bytes, crc)`, without its
        // serde pass (the recorder writes every sample of the mesh): the code, the length and
        // the checksum as varints, the bytes as they are. `read` decodes it with bincode.
        let mut head = [0u8; 1 + MAX_VARINT];
        head[0] = topic as u8;
        let n = 1 + varint(bytes.len() as u64, &mut head[1..]);
        let mut tail = [0u8; MAX_VARINT];
        let m = varint(crc as u64, &mut tail);
        let io = |e: std::io::Error| LogError::Write(e.to_string());
        self.out.write_all(&head[..n]).map_err(io)?;
        self.out.write_all(bytes).map_err(io)?;
        self.out.write_all(&tail[..m]).map_err(io)?;
        self.records += 1;
        if self.records.is_multiple_of(SYNC_EVERY) {
            self.out.write_all(&SYNC).map_err(io)?;
        }
        Ok(())
    }

    /// Flushes what is buffered to the file.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.out.flush().map_err(|e| LogError::Write(e.to_string()))
    }

    /// Closes the log: the end mark after the last record, then a flush. A record written
    /// after it is not read back.
    pub fn finish(&mut self) -> Result<(), LogError> {
        self.out
            .write_all(&END)
            .map_err(|e| LogError::Write(e.to_string()))?;
        self.flush()
    }
}

/// A whole log read back.
#[derive(Debug, Clone, PartialEq)]
pub struct LogContents {
    /// The log's header.
    pub header: LogHeader,
    /// Every good record, decoded, in the order written.
    pub records: Vec<Record>,
    /// True when the log was cut off: the file ended inside a record (a crash while
    /// writing) or inside a marker, in zeros (what a crash or preallocation leaves after the
    /// last record), or, from version 5, without the end mark (see `unclosed`, and `ending`
    /// for which). Damage before a closed log's end mark is damage, not a cut.
    pub truncated: bool,
    /// True when the file ended between two records but without the end mark: the recorder
    /// never closed it (a crash right after a flush, a full disk).
    pub unclosed: bool,
    /// How the file ended, in the words the tools print.
    pub ending: Ending,
    /// The damaged stretches, skipped: `records` are the good ones around them.
    pub damage: Vec<Damage>,
}

/// What can go wrong with a flight log; each reads as a sentence.
#[derive(Debug)]
pub enum LogError {
    /// Writing failed: the I/O error's own words ("No space left on device"), not bincode's
    /// debug form of them.
    Write(String),
    /// The file could not be read.
    Read(std::io::Error),
    /// The file is not a flight log (its header does not decode, or its tag is another).
    NotALog(String),
    /// A log of another format version.
    Version(u32),
}

impl std::fmt::Display for LogError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LogError::Write(why) => f.write_str(why),
            LogError::Read(e) => write!(f, "cannot read: {e}"),
            LogError::NotALog(why) => write!(f, "not a flight log ({why})"),
            LogError::Version(v) => {
                write!(
                    f,
                    "flight log version {v} (this build reads {OLDEST_READ} to {VERSION})"
                )
            }
        }
    }
}

impl std::error::Error for LogError {}

fn encode_error(e: &bincode::error::EncodeError) -> LogError {
    LogError::Write(match e {
        bincode::error::EncodeError::Io { inner, .. } => inner.to_string(),
        other => other.to_string(),
    })
}

/// Bytes of the longest varint.
const MAX_VARINT: usize = 9;

/// `v` as bincode's standard configuration writes an integer (little endian): below 251 one
/// byte; else a marker (251: u16, 252: u32, 253: u64) and the value. Returns the length.
fn varint(v: u64, out: &mut [u8]) -> usize {
    match v {
        0..=250 => {
            out[0] = v as u8;
            1
        }
        251..=0xffff => {
            out[0] = 251;
            out[1..3].copy_from_slice(&(v as u16).to_le_bytes());
            3
        }
        0x1_0000..=0xffff_ffff => {
            out[0] = 252;
            out[1..5].copy_from_slice(&(v as u32).to_le_bytes());
            5
        }
        _ => {
            out[0] = 253;
            out[1..9].copy_from_slice(&v.to_le_bytes());
            9
        }
    }
}

/// CRC-32 of a record's topic code and bytes.
fn checksum(topic: u8, bytes: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(&[topic]);
    h.update(bytes);
    h.finalize()
}

/// Bytes of the longest record as written (payload, its length, topic and checksum).
fn longest_record() -> usize {
    LogTopic::ALL.iter().map(|t| t.size()).max().unwrap_or(0) + 16
}

/// Reads a whole flight log into memory (tests and small logs; tools stream with
/// [`Reader`]). A damaged record does not end the reading: the records after the next sync
/// marker are read too, and `damage` names what was skipped. Only a header that is not a
/// flight log's is an error.
pub fn read(input: impl Read) -> Result<LogContents, LogError> {
    let mut r = Reader::open(input)?;
    let mut records = Vec::new();
    while let Some(record) = r.next_record()? {
        records.push(record);
    }
    Ok(LogContents {
        header: r.header().clone(),
        records,
        truncated: r.truncated,
        unclosed: r.unclosed,
        ending: r.ending(),
        damage: r.damage,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_is_written_as_bincode_writes_it() {
        for len in [0usize, 1, 250, 251, 300, 65_535, 65_536, 70_000] {
            for crc in [0u32, 250, 251, 65_535, 65_536, u32::MAX] {
                let bytes: Vec<u8> = (0..len).map(|i| (i * 7) as u8).collect();
                let mut want = Vec::new();
                bincode::serde::encode_into_std_write((3u8, &bytes[..], crc), &mut want, config())
                    .unwrap();
                let mut head = [0u8; MAX_VARINT];
                let mut tail = [0u8; MAX_VARINT];
                let n = varint(len as u64, &mut head);
                let m = varint(crc as u64, &mut tail);
                let got = [&[3u8][..], &head[..n], &bytes, &tail[..m]].concat();
                assert_eq!(got, want, "len {len}, crc {crc}");
            }
        }
    }
    use crate::wire::{AfcsCommand, VehicleState};

    pub(super) fn header() -> LogHeader {
        LogHeader {
            magic: MAGIC.into(),
            version: VERSION,
            mission: "t".into(),
            seed: 1,
            dt_s: 0.05,
        }
    }

    #[test]
    fn round_trip_and_truncation() {
        let mut w = LogWriter::new(Vec::new(), &header()).unwrap();
        let mut s = VehicleState::default();
        for k in 0..10 {
            s.header.tick = k;
            w.record(&s).unwrap();
        }
        s.header.tick = 9;
        w.record(&AfcsCommand::default()).unwrap();
        let unclosed = w.out.clone();
        w.finish().unwrap();
        let bytes = w.out.clone();
        let log = read(&bytes[..]).unwrap();
        assert!(!log.truncated && !log.unclosed);
        assert_eq!(log.ending, Ending::Closed);
        assert_eq!(log.records.len(), 11);
        assert_eq!(log.records[9], Record::VehicleState(s));
        // Cut inside the last record, inside the end mark, and between two records.
        let cut = read(&bytes[..bytes.len() - END.len() - 5]).unwrap();
        assert!(cut.truncated && !cut.unclosed);
        assert_eq!(cut.ending, Ending::TornRecord);
        assert_eq!(cut.records.len(), 10);
        for keep in 1..END.len() {
            let cut = read(&bytes[..bytes.len() - END.len() + keep]).unwrap();
            assert!(cut.truncated && !cut.unclosed && cut.damage.is_empty());
            // Every record is whole: a torn end mark, not a torn record.
            assert_eq!(
                cut.ending,
                Ending::TornEndMark,
                "{keep} bytes of the end mark"
            );
            assert_eq!(cut.records.len(), 11);
        }
        let cut = read(&unclosed[..]).unwrap();
        assert!(cut.truncated && cut.unclosed && cut.damage.is_empty());
        assert_eq!(cut.ending, Ending::Unclosed);
        assert_eq!(cut.records.len(), 11);
        // Zeros after the end mark are what preallocation leaves; anything else is damage.
        let mut zeros = bytes.clone();
        zeros.extend([0u8; 100]);
        let log = read(&zeros[..]).unwrap();
        assert!(!log.truncated && log.damage.is_empty() && log.records.len() == 11);
        let mut stray = bytes.clone();
        stray.extend([0u8, 7, 0]);
        let log = read(&stray[..]).unwrap();
        assert_eq!(log.damage.len(), 1, "{:?}", log.damage);
        assert!(log.damage[0].why.contains("after the end mark"));
        assert_eq!(log.records.len(), 11);
        assert!(read(&b"garbage"[..]).is_err());
    }

    #[test]
    fn a_sync_marker_cut_short_at_the_end_is_a_torn_end() {
        let mut w = LogWriter::new(Vec::new(), &header()).unwrap();
        for k in 0..SYNC_EVERY {
            let mut s = VehicleState::default();
            s.header.tick = k;
            w.record(&s).unwrap();
        }
        // The last record was the 256th: a sync marker follows it.
        assert!(w.out.ends_with(&SYNC));
        for keep in 1..SYNC.len() {
            let cut = &w.out[..w.out.len() - SYNC.len() + keep];
            let log = read(cut).unwrap();
            assert!(
                log.truncated && log.damage.is_empty(),
                "{keep}: {:?}",
                log.damage
            );
            assert_eq!(log.records.len(), SYNC_EVERY as usize);
        }
    }

    #[test]
    fn a_flipped_bit_in_the_end_mark_is_named() {
        let mut w = LogWriter::new(Vec::new(), &header()).unwrap();
        w.record(&VehicleState::default()).unwrap();
        w.finish().unwrap();
        for bit in 0..END.len() * 8 {
            let mut bad = w.out.clone();
            let n = bad.len();
            bad[n - END.len() + bit / 8] ^= 1 << (bit % 8);
            let log = read(&bad[..]).unwrap();
            assert_eq!(log.records.len(), 1, "bit {bit}");
            assert!(
                log.damage.len() == 1 && log.damage[0].why == "a damaged end mark",
                "bit {bit}: {:?}",
                log.damage
            );
        }
    }

    #[test]
    fn a_version_4_log_has_no_end_mark_to_miss() {
        let old = LogHeader {
            version: 4,
            ..header()
        };
        let mut w = LogWriter::new(Vec::new(), &old).unwrap();
        w.record(&VehicleState::default()).unwrap();
        let log = read(&w.out[..]).unwrap();
        assert!(!log.truncated && !log.unclosed);
        assert_eq!(log.records.len(), 1);
        let newer = LogHeader {
            version: VERSION + 1,
            ..header()
        };
        let w = LogWriter::new(Vec::new(), &newer).unwrap();
        assert!(matches!(read(&w.out[..]), Err(LogError::Version(v)) if v == VERSION + 1));
    }

    #[test]
    fn the_end_mark_is_no_record_and_no_sync_marker() {
        assert!(LogTopic::from_code(END[0]).is_none());
        let bits: u32 = END
            .iter()
            .zip(SYNC)
            .map(|(a, b)| (a ^ b).count_ones())
            .sum();
        assert!(bits > 8, "{bits} bits apart");
    }

    #[test]
    fn a_zero_tail_is_a_torn_end_and_every_record_before_it_reads() {
        let mut w = LogWriter::new(Vec::new(), &header()).unwrap();
        for k in 0..30 {
            let mut s = VehicleState::default();
            s.header.tick = k;
            w.record(&s).unwrap();
        }
        let mut bytes = w.out.clone();
        bytes.extend([0u8; 4096]);
        let log = read(&bytes[..]).unwrap();
        assert!(log.truncated && log.damage.is_empty(), "{:?}", log.damage);
        assert_eq!(log.ending, Ending::Zeros);
        assert_eq!(log.records.len(), 30);
    }

    #[test]
    fn every_flipped_byte_is_found_and_named_and_the_log_reads_on_after_it() {
        let n = 3 * SYNC_EVERY + 40;
        let mut w = LogWriter::new(Vec::new(), &header()).unwrap();
        for k in 0..n {
            let mut s = VehicleState::default();
            s.header.tick = k;
            s.true_position.x = k as f64 * 0.3;
            w.record(&s).unwrap();
        }
        w.finish().unwrap();
        let clean = w.out.clone();
        // The records start after the header.
        let first = LogWriter::new(Vec::new(), &header()).unwrap().out.len();
        let (mut found, mut flips, mut read_on) = (0, 0, 0);
        for pos in (first..clean.len()).step_by(997) {
            flips += 1;
            let mut bad = clean.clone();
            bad[pos] ^= 0x10;
            let log = read(&bad[..]).unwrap();
            let ticks: Vec<u64> = log.records.iter().map(|r| r.header().tick).collect();
            match log.damage.as_slice() {
                // Even a flip in the last record's length, which makes it run past the file,
                // is damage to a closed log, not a torn end.
                [] => panic!("a flip at byte {pos} went unnoticed: {:?}", log.ending),
                [d] => {
                    found += 1;
                    assert_eq!(log.ending, Ending::Closed, "{d}");
                    // Every record before the damaged one is read, the same as written; what
                    // is lost is one run of at most a marker's stretch; every record after
                    // the next marker is read.
                    assert!(d.at <= pos, "{d} after the flip at {pos}");
                    assert_eq!(ticks[..d.record], (0..d.record as u64).collect::<Vec<_>>());
                    let lost = n as usize - ticks.len();
                    assert!(lost <= SYNC_EVERY as usize + 1, "{lost} lost");
                    // Nothing lost: the flip was in a marker or the end mark, and is named.
                    assert!(
                        lost > 0 || d.why.contains("sync marker") || d.why.contains("end mark"),
                        "{d}"
                    );
                    if let Some(b) = d.resumed_at {
                        assert!(b > pos);
                        let after = &ticks[d.record..];
                        let from = after.first().copied().unwrap_or(n);
                        assert_eq!(after, (from..n).collect::<Vec<_>>(), "{d}");
                        if after.is_empty() {
                            // In the last stretch: read on at the end mark, the log closed.
                            assert_eq!(log.ending, Ending::Closed, "{d}");
                        } else {
                            assert_eq!(from % SYNC_EVERY, 0, "read on from a marker: {d}");
                        }
                        read_on += 1;
                    }
                }
                more => panic!("one flip, {} damages: {more:?}", more.len()),
            }
        }
        assert!(found * 10 >= flips * 9, "{found} of {flips} flips found");
        assert!(
            read_on * 10 >= found * 7,
            "read on after {read_on} of {found}"
        );
    }

    #[test]
    fn the_sync_marker_is_no_record() {
        assert!(LogTopic::from_code(SYNC[0]).is_none());
    }

    #[test]
    fn a_file_that_is_not_a_log_is_refused_from_its_first_bytes() {
        // A 2 GB stream of zeros (a sparse file): refused, not read whole.
        struct Zeros {
            left: u64,
            read: u64,
        }
        impl Read for Zeros {
            fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
                let n = (buf.len() as u64).min(self.left) as usize;
                buf[..n].fill(0);
                self.left -= n as u64;
                self.read += n as u64;
                Ok(n)
            }
        }
        let mut input = Zeros {
            left: 1 << 31,
            read: 0,
        };
        assert!(matches!(
            Reader::open(&mut input),
            Err(LogError::NotALog(_))
        ));
        assert!(input.read <= 1 << 20, "{} bytes read", input.read);
    }
}

#[cfg(test)]
mod reader_tests {
    use super::*;
    use crate::wire::VehicleState;

    /// A writer that has written `n` vehicle states, ticks 0..n.
    fn writer_of(n: u64) -> LogWriter<Vec<u8>> {
        let mut w = LogWriter::new(Vec::new(), &super::tests::header()).unwrap();
        for k in 0..n {
            let mut s = VehicleState::default();
            s.header.tick = k;
            w.record(&s).unwrap();
        }
        w
    }

    /// A closed log of `n` records.
    fn log_of(n: u64) -> Vec<u8> {
        let mut w = writer_of(n);
        w.finish().unwrap();
        w.out
    }

    #[test]
    fn a_header_claiming_a_huge_name_is_refused_without_allocating_it() {
        // A string length of 2^46 bytes, then of u64::MAX: refused, neither allocated nor a
        // panic.
        for head in [
            &[0xfd, 0, 0, 0, 0, 0, 0x40, 0, 0][..],
            &[0xfd, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff][..],
        ] {
            assert!(matches!(Reader::open(head), Err(LogError::NotALog(_))));
        }
    }

    #[test]
    fn damage_in_the_last_bytes_is_damage_not_a_torn_end_and_the_end_mark_after_it_is_read() {
        let clean = log_of(10);
        let record = size_of::<VehicleState>() + 7;
        // A payload byte of the third record from the end: after the log's last sync marker
        // (there is none in 10 records), so only the end mark can be read on from.
        let mut bad = clean.clone();
        let pos = clean.len() - END.len() - 3 * record + 20;
        bad[pos] ^= 0x40;
        let log = read(&bad[..]).unwrap();
        assert!(!log.truncated, "called a torn end");
        assert_eq!(log.damage.len(), 1, "{:?}", log.damage);
        assert_eq!(log.records.len(), 7);
        assert_eq!(log.ending, Ending::Closed, "the damage hid the end mark");
        assert_eq!(log.damage[0].resumed_at, Some(clean.len() - END.len()));
        // Damage with neither a marker nor the end mark after it: the rest is lost.
        let lost = read(&bad[..bad.len() - END.len()]).unwrap();
        assert_eq!(lost.ending, Ending::Lost);
        assert_eq!(lost.damage[0].resumed_at, None);
        // A sync marker cut short at the end: every record before it is whole.
        let mut torn = clean[..clean.len() - END.len()].to_vec();
        torn.extend(&SYNC[..5]);
        let torn = read(&torn[..]).unwrap();
        assert_eq!((torn.ending, torn.records.len()), (Ending::TornSync, 10));
        assert!(torn.truncated && torn.damage.is_empty());
        // Whereas a record cut short at the end is a torn end.
        let cut = read(&clean[..clean.len() - 30]).unwrap();
        assert!(cut.truncated && cut.damage.is_empty());
        assert_eq!(cut.records.len(), 9);
    }

    /// A log of `n` records, not closed (the writer's bytes so far).
    fn unclosed_log_of(n: u64) -> Vec<u8> {
        writer_of(n).out
    }

    #[test]
    fn a_last_record_whose_length_runs_past_the_file_is_damage_to_a_closed_log() {
        let clean = log_of(10);
        // The tenth record starts where a log of nine ends: its topic, then its length (one
        // byte, under 251), made longer than what is left of the file.
        let start = unclosed_log_of(9).len();
        let mut bad = clean.clone();
        assert!(usize::from(clean[start + 1]) + 20 < 250);
        bad[start + 1] = 250;
        let log = read(&bad[..]).unwrap();
        assert_eq!(log.ending, Ending::Closed, "{:?}", log.damage);
        assert!(!log.truncated);
        assert_eq!(log.records.len(), 9);
        assert_eq!(log.damage.len(), 1);
        assert!(log.damage[0]
            .why
            .contains("longer than the rest of the file"));
        // The same record in a log that was never closed: a torn end, as before.
        let torn = read(&bad[..bad.len() - END.len()]).unwrap();
        assert_eq!((torn.ending, torn.records.len()), (Ending::TornRecord, 9));
    }

    #[test]
    fn the_end_mark_met_by_chance_inside_a_damaged_stretch_is_not_taken_for_the_end() {
        let clean = log_of(600);
        let record = unclosed_log_of(2).len() - unclosed_log_of(1).len();
        let first = unclosed_log_of(0).len();
        let mut bad = clean.clone();
        // Record 10 damaged; the end mark's bytes inside record 20's payload, in the stretch
        // skipped to the next sync marker (after record 255).
        bad[first + 10 * record + 30] ^= 0x40;
        let planted = first + 20 * record + 40;
        bad[planted..planted + END.len()].copy_from_slice(&END);
        let log = read(&bad[..]).unwrap();
        assert_eq!(log.ending, Ending::Closed);
        assert_eq!(log.damage.len(), 1, "{:?}", log.damage);
        let ticks: Vec<u64> = log.records.iter().map(|r| r.header().tick).collect();
        assert_eq!(ticks[..10], (0..10).collect::<Vec<_>>());
        assert_eq!(
            ticks[10..],
            (256..600).collect::<Vec<_>>(),
            "read on from the marker"
        );
    }

    #[test]
    fn a_file_of_nothing_but_damage_keeps_a_bounded_list() {
        let mut bytes = log_of(0);
        bytes.truncate(bytes.len() - END.len());
        for _ in 0..10_000 {
            bytes.extend(SYNC);
            bytes.push(0x77);
        }
        let mut r = Reader::open(&bytes[..]).unwrap();
        while r.next_record().unwrap().is_some() {}
        assert_eq!(r.damage.len(), DAMAGE_KEPT);
        assert_eq!(r.damaged(), 10_000);
    }
}
