//! How a flight log's file ends, in the words every tool uses to say it: `oats replay --check`,
//! the replay's warning and the report all print [`Ending`]'s sentence, so a log cut short in
//! its end mark is not called a torn record in one place and "truncated" in another.

/// How the reading of a log ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Ending {
    /// Not yet at the end (the reader has records left to give).
    #[default]
    Reading,
    /// At the recorder's end mark: the log was closed (damage before it is listed apart).
    Closed,
    /// Between two records, without the end mark (version 5 on): the recorder never closed it.
    Unclosed,
    /// Between two records of a version-4 log, which has no end mark: whether it was cut off
    /// there cannot be told.
    Unmarked,
    /// Inside a record: the writer stopped while writing it.
    TornRecord,
    /// In nothing but zeros after a record: what a crash after the file grew, or
    /// preallocation, leaves.
    Zeros,
    /// Inside a sync marker: every record before it is whole.
    TornSync,
    /// Inside the end mark: every record is whole, the recorder stopped while closing.
    TornEndMark,
    /// In damage with neither a sync marker nor the end mark after it: the rest of the file
    /// could not be read.
    Lost,
}

impl Ending {
    /// Whether the log is not whole at its end: the run was cut off, or writing it failed.
    /// (Damage in the middle, or a lost end, is told by the damage list.)
    pub fn cut_off(self) -> bool {
        matches!(
            self,
            Ending::Unclosed
                | Ending::TornRecord
                | Ending::Zeros
                | Ending::TornSync
                | Ending::TornEndMark
        )
    }

    /// What the end of the file says, as a clause after "the log" ("ends without its end mark
    /// (…)").
    pub fn says(self) -> &'static str {
        match self {
            Ending::Reading => "is still being read",
            Ending::Closed => "ends with its end mark: its recorder closed it",
            Ending::Unclosed => {
                "ends between two records without its end mark: the recorder never closed it \
                 (the run was cut off, or writing the log failed)"
            }
            Ending::Unmarked => {
                "ends between two records; it is of version 4, which has no end mark, so \
                 whether it was cut off there cannot be told"
            }
            Ending::TornRecord => {
                "ends inside a record: the writer stopped mid-record (the run was cut off, or \
                 writing the log failed)"
            }
            Ending::Zeros => {
                "ends in zeros after its last whole record: the run was cut off after the \
                 file grew"
            }
            Ending::TornSync => {
                "ends inside a sync marker, after its last whole record: the writer stopped \
                 between two records (the run was cut off, or writing the log failed)"
            }
            Ending::TornEndMark => {
                "ends inside its end mark: every record is whole, the recorder stopped while \
                 closing the log"
            }
            Ending::Lost => {
                "ends in damage with neither a sync marker nor the end mark after it, unread"
            }
        }
    }
}

impl Ending {
    /// Its name in machine-read output (`oats replay --check`'s `ending`).
    pub fn name(self) -> &'static str {
        match self {
            Ending::Reading => "reading",
            Ending::Closed => "closed",
            Ending::Unclosed => "unclosed",
            Ending::Unmarked => "unmarked",
            Ending::TornRecord => "torn_record",
            Ending::Zeros => "zeros",
            Ending::TornSync => "torn_sync",
            Ending::TornEndMark => "torn_end_mark",
            Ending::Lost => "lost",
        }
    }
}

impl std::fmt::Display for Ending {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the log {}", self.says())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_an_end_the_writer_did_not_reach_is_cut_off_and_each_says_so_in_its_own_words() {
        let all = [
            Ending::Reading,
            Ending::Closed,
            Ending::Unclosed,
            Ending::Unmarked,
            Ending::TornRecord,
            Ending::Zeros,
            Ending::TornSync,
            Ending::TornEndMark,
            Ending::Lost,
        ];
        let cut: Vec<_> = all.iter().filter(|e| e.cut_off()).collect();
        assert_eq!(cut.len(), 5, "{cut:?}");
        assert!(!Ending::Closed.cut_off() && !Ending::Unmarked.cut_off());
        let mut said: Vec<_> = all.iter().map(|e| e.says()).collect();
        said.sort();
        said.dedup();
        assert_eq!(said.len(), all.len(), "two endings read the same");
        let mut names: Vec<_> = all.iter().map(|e| e.name()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), all.len(), "two endings have one name");
        assert!(Ending::TornEndMark.says().contains("every record is whole"));
        assert!(!Ending::TornEndMark.says().contains("mid-record"));
    }
}
