//! Reading a flight log as a stream: one record at a time through a fixed buffer, so a tool's
//! memory does not grow with the log, and a file that is not a log is refused after its first
//! bytes, not after reading it whole. A damaged stretch is skipped to the next sync marker
//! (or to the end mark, when the damage is in the last stretch of a closed log).

use super::{
    checksum, config, longest_record, Ending, LogError, LogHeader, END, MAGIC, OLDEST_READ, SYNC,
    VERSION,
};
use crate::topic::{LogTopic, Record};
use std::io::Read;

/// Bytes read from the file at a time.
const CHUNK: usize = 256 * 1024;

/// The most bytes a header may take (its mission name is the only free-length field).
const MAX_HEADER: usize = 64 * 1024;

/// Damaged stretches listed; more are only counted.
pub const DAMAGE_KEPT: usize = 64;

/// Bits in which 8 bytes at a record's start may differ from the sync marker (or the end
/// mark) and still be taken for it (a flipped bit or two; a record's first byte is never 0xff
/// or 0xfe).
const SYNC_BITS_OFF: u32 = 2;

fn near(b: &[u8], mark: [u8; 8]) -> bool {
    b.iter()
        .zip(mark)
        .map(|(x, y)| (x ^ y).count_ones())
        .sum::<u32>()
        <= SYNC_BITS_OFF
}

/// Why bytes are not a record.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Bad {
    /// They end before the record does.
    Short,
    /// They are not a whole record of the format.
    Invalid(String),
}

impl std::fmt::Display for Bad {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Bad::Short => f.write_str("cut short"),
            Bad::Invalid(why) => f.write_str(why),
        }
    }
}

/// A damaged stretch of a log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// How many good records came before it.
    pub record: usize,
    /// The byte offset of the first bad record.
    pub at: usize,
    /// What was wrong with it, in words (e.g. "a damaged sync marker").
    pub why: String,
    /// Where reading went on: after the next sync marker, or at the end mark when the damage
    /// was in a closed log's last stretch (`None`: nothing after it could be read).
    pub resumed_at: Option<usize>,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} good records, damaged from byte {} ({})",
            self.record, self.at, self.why
        )?;
        match self.resumed_at {
            Some(b) => write!(f, ", read on from byte {b}"),
            None => Ok(()),
        }
    }
}

/// Where reading goes on after a bad record.
enum Resync {
    /// After a sync marker, or at the end mark, at this byte.
    At(usize),
    /// Nothing but zeros to the end: a torn end, not damage.
    TornEnd,
    /// No marker to the end.
    Lost,
}

/// Reads a log's records in the order written.
pub struct Reader<R: Read> {
    input: R,
    buf: Vec<u8>,
    /// The unread bytes are `buf[start..]`; `offset` is the file offset of `buf[start]`.
    start: usize,
    offset: usize,
    eof: bool,
    header: LogHeader,
    records: usize,
    /// True when the log was cut off: the file ended inside a record or a marker, in
    /// nothing but zeros, or (version 5 on) without the end mark ([`Ending::cut_off`]).
    pub truncated: bool,
    /// True when the file ended between two records without the end mark (version 5 on).
    pub unclosed: bool,
    /// How the file ended, once it has.
    ending: Ending,
    /// The first damaged stretches found, in file order (at most [`DAMAGE_KEPT`]).
    pub damage: Vec<Damage>,
    damaged: u64,
}

impl<R: Read> Reader<R> {
    /// Reads and checks the header; only a header that is not a flight log's is an error.
    pub fn open(input: R) -> Result<Self, LogError> {
        let mut r = Reader {
            input,
            buf: Vec::with_capacity(CHUNK),
            start: 0,
            offset: 0,
            eof: false,
            header: LogHeader {
                magic: String::new(),
                version: 0,
                mission: String::new(),
                seed: 0,
                dt_s: 0.0,
            },
            records: 0,
            truncated: false,
            unclosed: false,
            ending: Ending::Reading,
            damage: Vec::new(),
            damaged: 0,
        };
        r.fill(MAX_HEADER)?;
        // Limited: a length field of garbage must not make bincode allocate it.
        let limited = config().with_limit::<MAX_HEADER>();
        let (header, used): (LogHeader, usize) = bincode::serde::decode_from_slice(&r.buf, limited)
            .map_err(|e| LogError::NotALog(format!("header: {e}")))?;
        if header.magic != MAGIC {
            return Err(LogError::NotALog(format!("tag {:?}", header.magic)));
        }
        if !(OLDEST_READ..=VERSION).contains(&header.version) {
            return Err(LogError::Version(header.version));
        }
        r.header = header;
        r.consume(used);
        Ok(r)
    }

    /// The log's header, read and checked on open.
    pub fn header(&self) -> &LogHeader {
        &self.header
    }

    /// Good records read so far.
    pub fn records(&self) -> usize {
        self.records
    }

    /// How the file ended ([`Ending::Reading`] until `next_record` has said `None`).
    pub fn ending(&self) -> Ending {
        self.ending
    }

    /// The end of the reading: no record is given after it.
    fn end(&mut self, how: Ending) -> Result<Option<Record>, LogError> {
        self.ending = how;
        self.truncated = how.cut_off();
        self.unclosed = how == Ending::Unclosed;
        Ok(None)
    }

    /// The next good record; `None` at the end of the log (its end mark, the end of the file,
    /// a torn end, or damage with no sync marker after it). Only an I/O error is an error.
    pub fn next_record(&mut self) -> Result<Option<Record>, LogError> {
        loop {
            if self.ending != Ending::Reading {
                return Ok(None);
            }
            self.fill(longest_record() + SYNC.len())?;
            let rest = &self.buf[self.start..];
            let marked = self.header.version >= 5;
            if rest.is_empty() {
                // Between two records, without the end mark: the recorder never closed it.
                return self.end(if marked {
                    Ending::Unclosed
                } else {
                    Ending::Unmarked
                });
            }
            if marked && rest.starts_with(&END) {
                self.consume(END.len());
                self.after_end()?;
                return self.end(Ending::Closed);
            }
            // A sync marker or the end mark cut short at the end of the file: every record
            // before it is whole.
            if self.eof && rest.len() < SYNC.len() {
                let torn = if SYNC.starts_with(rest) {
                    Some(Ending::TornSync)
                } else if marked && END.starts_with(rest) {
                    Some(Ending::TornEndMark)
                } else {
                    None
                };
                if let Some(torn) = torn {
                    self.skip_to_end();
                    return self.end(torn);
                }
            }
            // The end mark with a flipped bit: the records before it are whole.
            if marked && rest.len() >= END.len() && near(&rest[..END.len()], END) {
                let at = self.offset;
                self.consume(END.len());
                self.note(Damage {
                    record: self.records,
                    at,
                    why: "a damaged end mark".into(),
                    resumed_at: None,
                });
                self.after_end()?;
                return self.end(Ending::Closed);
            }
            if rest.starts_with(&SYNC) {
                self.consume(SYNC.len());
                continue;
            }
            // A marker with a flipped bit: no record starts with its first byte, so it is the
            // marker, damaged; the records after it are whole.
            if rest.len() >= SYNC.len() && near(&rest[..SYNC.len()], SYNC) {
                let at = self.offset;
                self.consume(SYNC.len());
                self.note(Damage {
                    record: self.records,
                    at,
                    why: "a damaged sync marker".into(),
                    resumed_at: Some(self.offset),
                });
                continue;
            }
            match decode_record(rest) {
                Ok((record, used)) => {
                    self.consume(used);
                    self.records += 1;
                    return Ok(Some(record));
                }
                // Only the end of the file may hold half a record (a crash while writing);
                // one that runs past the file with the end mark after its start is a
                // damaged length in a closed log.
                Err(Bad::Short) if self.eof && !(marked && end_mark_in(&rest[1..])) => {
                    self.skip_to_end();
                    return self.end(Ending::TornRecord);
                }
                Err(bad) => {
                    let why = match bad {
                        Bad::Short => "a record longer than the rest of the file".to_string(),
                        bad => bad.to_string(),
                    };
                    let at = self.offset;
                    let record = self.records;
                    let resumed_at = match self.resync()? {
                        Resync::TornEnd => return self.end(Ending::Zeros),
                        Resync::Lost => None,
                        Resync::At(b) => Some(b),
                    };
                    self.note(Damage {
                        record,
                        at,
                        why,
                        resumed_at,
                    });
                    if resumed_at.is_none() {
                        return self.end(Ending::Lost);
                    }
                }
            }
        }
    }

    /// After a bad record: moves past the next sync marker, or to the end mark when that
    /// comes first (damage in a closed log's last stretch, after its last sync marker, must
    /// not hide that it was closed). The rest of the file may hold neither: then its end is
    /// torn if the rest is all zeros (what a crash after the file grew, or preallocation,
    /// leaves), and lost otherwise.
    fn resync(&mut self) -> Result<Resync, LogError> {
        let mut all_zero = true;
        // Past the bad record's first byte, so that a marker is looked for after it.
        let mut skip = 1;
        let marked = self.header.version >= 5;
        loop {
            self.fill(CHUNK)?;
            let rest = &self.buf[self.start..];
            let from = skip.min(rest.len());
            let sync = find(&rest[from..], &SYNC);
            let end = if marked {
                find_end_mark(&rest[from..])
            } else {
                None
            };
            match (sync, end) {
                // The end mark first: reading goes on at it, and ends there.
                (s, Some(e)) if s.is_none_or(|s| e < s) => {
                    self.consume(from + e);
                    return Ok(Resync::At(self.offset));
                }
                (Some(s), _) => {
                    self.consume(from + s + SYNC.len());
                    return Ok(Resync::At(self.offset));
                }
                _ => {}
            }
            // Keep the last bytes: a marker may straddle two chunks.
            let keep = if self.eof {
                0
            } else {
                (SYNC.len() - 1).min(rest.len())
            };
            let dropped = rest.len() - keep;
            all_zero &= rest[..dropped].iter().all(|b| *b == 0);
            self.consume(dropped);
            if self.eof {
                return Ok(if all_zero {
                    Resync::TornEnd
                } else {
                    Resync::Lost
                });
            }
            skip = 0;
        }
    }

    /// After the end mark the file should end (or hold zeros a crash or preallocation left):
    /// anything else there is damage, said, not silently dropped.
    fn after_end(&mut self) -> Result<(), LogError> {
        let at = self.offset;
        let mut stray = false;
        loop {
            self.fill(CHUNK)?;
            let rest = &self.buf[self.start..];
            stray |= rest.iter().any(|b| *b != 0);
            self.skip_to_end();
            if self.eof {
                break;
            }
        }
        if stray {
            self.note(Damage {
                record: self.records,
                at,
                why: "bytes after the end mark".into(),
                resumed_at: None,
            });
        }
        Ok(())
    }

    /// A damaged stretch: kept among the first [`DAMAGE_KEPT`], counted always (a file of
    /// nothing but damage must not fill the memory with its list).
    fn note(&mut self, d: Damage) {
        self.damaged += 1;
        if self.damage.len() < DAMAGE_KEPT {
            self.damage.push(d);
        }
    }

    /// Damaged stretches found so far (`damage` keeps the first of them).
    pub fn damaged(&self) -> u64 {
        self.damaged
    }

    fn skip_to_end(&mut self) {
        let n = self.buf.len() - self.start;
        self.consume(n);
    }

    /// Reads until at least `want` unread bytes are buffered or the file ends.
    fn fill(&mut self, want: usize) -> Result<(), LogError> {
        if self.start > 0 && self.buf.len() - self.start < want {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        while !self.eof && self.buf.len() - self.start < want {
            let have = self.buf.len();
            self.buf.resize(have + CHUNK.max(want), 0);
            match self.input.read(&mut self.buf[have..]) {
                Ok(0) => {
                    self.buf.truncate(have);
                    self.eof = true;
                }
                Ok(n) => self.buf.truncate(have + n),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => self.buf.truncate(have),
                Err(e) => {
                    self.buf.truncate(have);
                    return Err(LogError::Read(e));
                }
            }
        }
        Ok(())
    }

    fn consume(&mut self, n: usize) {
        self.start += n;
        self.offset += n;
    }
}

impl<R: Read> Iterator for Reader<R> {
    type Item = Result<Record, LogError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_record().transpose()
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// The first end mark in `hay` that only zeros follow (to the end of `hay`): the eight bytes
/// of the mark met by chance inside a record have records after them, and taking them for the
/// end would drop every record after them as "bytes after the end mark".
fn find_end_mark(hay: &[u8]) -> Option<usize> {
    let mut from = 0;
    while let Some(i) = find(&hay[from..], &END) {
        let at = from + i;
        if hay[at + END.len()..].iter().all(|b| *b == 0) {
            return Some(at);
        }
        from = at + 1;
    }
    None
}

fn end_mark_in(hay: &[u8]) -> bool {
    find_end_mark(hay).is_some()
}

/// An integer as bincode's standard configuration writes it (see `varint`), and its length.
fn read_varint(b: &[u8]) -> Result<(u64, usize), Bad> {
    let le = |n: usize| -> Result<u64, Bad> {
        let bytes = b.get(1..1 + n).ok_or(Bad::Short)?;
        let mut v = [0u8; 8];
        v[..n].copy_from_slice(bytes);
        Ok(u64::from_le_bytes(v))
    };
    match *b.first().ok_or(Bad::Short)? {
        v @ 0..=250 => Ok((v as u64, 1)),
        251 => Ok((le(2)?, 3)),
        252 => Ok((le(4)?, 5)),
        253 => Ok((le(8)?, 9)),
        m => Err(Bad::Invalid(format!("an integer of marker {m}"))),
    }
}

/// The record at the start of `bytes` and the bytes it takes, or why it is not one.
pub(super) fn decode_record(bytes: &[u8]) -> Result<(Record, usize), Bad> {
    let invalid = Bad::Invalid;
    let code = *bytes.first().ok_or(Bad::Short)?;
    let topic =
        LogTopic::from_code(code).ok_or_else(|| invalid(format!("unknown topic code {code}")))?;
    let (len, n) = read_varint(&bytes[1..])?;
    let len = usize::try_from(len).ok().filter(|l| *l <= longest_record());
    let len =
        len.ok_or_else(|| invalid(format!("{} record of an impossible length", topic.name())))?;
    let payload = bytes.get(1 + n..1 + n + len).ok_or(Bad::Short)?;
    let (crc, m) = read_varint(&bytes[1 + n + len..])?;
    if checksum(code, payload) as u64 != crc {
        return Err(invalid(format!("{} checksum mismatch", topic.name())));
    }
    let record = Record::decode(topic, payload).ok_or_else(|| {
        invalid(format!(
            "{} bytes for {}, expected {}",
            payload.len(),
            topic.name(),
            topic.size()
        ))
    })?;
    Ok((record, 1 + n + len + m))
}
