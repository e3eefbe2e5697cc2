//! Latency along the lockstep chain, measured one way for the recorder, the report and the
//! inspector: a hop is a chain topic's publish time minus its upstream topic's publish time
//! at the same tick; end to end is the chain's last topic minus the tick's origin (the
//! plant's state, whose origin every derived header carries).

use crate::topic::LogTopic;
use crate::wire::Header;
use std::collections::BTreeMap;

/// `later − earlier` in µs, when both are set and in order (a restart's repeat may be
/// published before the sample it repeats was read, and an unset stamp is 0).
pub fn hop_us(earlier_ns: u64, later_ns: u64) -> Option<f64> {
    (earlier_ns > 0 && later_ns >= earlier_ns).then(|| (later_ns - earlier_ns) as f64 / 1e3)
}

/// The latency a chain sample adds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Noted {
    /// From the upstream topic's sample of the same tick, when it was noted.
    pub hop_us: Option<f64>,
    /// From the tick's origin, for the chain's last topic.
    pub end_to_end_us: Option<f64>,
}

/// Publish times of the recent ticks per chain topic, to pair each sample with its upstream.
#[derive(Debug)]
pub struct ChainTimes {
    published: BTreeMap<LogTopic, BTreeMap<u64, u64>>,
    /// Ticks kept per topic (readers that drop samples never close some ticks).
    memory: usize,
}

impl ChainTimes {
    /// Keeps the publish times of the last `memory` ticks (at least 1) per topic.
    pub fn new(memory: usize) -> Self {
        ChainTimes {
            published: BTreeMap::new(),
            memory: memory.max(1),
        }
    }

    /// Notes a sample of `topic` (first per tick; later repeats are not new latency) and
    /// returns its latency; off-chain topics get none.
    pub fn note(&mut self, topic: LogTopic, h: &Header) -> Noted {
        if topic.chain_position().is_none() {
            return Noted::default();
        }
        let hop = topic
            .upstream()
            .and_then(|up| self.published.get(&up)?.get(&h.tick).copied())
            .and_then(|up| hop_us(up, h.publish_ns));
        let end_to_end_us = topic
            .ends_chain()
            .then(|| hop_us(h.origin_ns, h.publish_ns))
            .flatten();
        let times = self.published.entry(topic).or_default();
        times.entry(h.tick).or_insert(h.publish_ns);
        while times.len() > self.memory {
            times.pop_first();
        }
        Noted {
            hop_us: hop,
            end_to_end_us,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(tick: u64, origin: u64, publish: u64) -> Header {
        Header {
            tick,
            origin_ns: origin,
            publish_ns: publish,
            ..Default::default()
        }
    }

    #[test]
    fn hops_pair_the_same_tick_along_the_chain() {
        let mut c = ChainTimes::new(8);
        assert_eq!(
            c.note(LogTopic::VehicleState, &at(3, 1000, 1000)).hop_us,
            None
        );
        let o = c.note(LogTopic::TargetObservation, &at(3, 1000, 3000));
        assert_eq!(o.hop_us, Some(2.0));
        // Another tick's estimate does not pair with tick 3's observation.
        assert_eq!(
            c.note(LogTopic::TargetEstimate, &at(4, 1000, 9000)).hop_us,
            None
        );
        c.note(LogTopic::TargetEstimate, &at(3, 1000, 4000));
        c.note(LogTopic::PlannerSetpoint, &at(3, 1000, 6000));
        let end = c.note(LogTopic::AfcsCommand, &at(3, 1000, 10_000));
        assert_eq!(end.hop_us, Some(4.0));
        assert_eq!(end.end_to_end_us, Some(9.0));
        assert_eq!(
            c.note(LogTopic::TargetTruth, &at(3, 1000, 2000)),
            Noted::default()
        );
    }

    #[test]
    fn an_unset_or_reversed_stamp_is_no_latency() {
        assert_eq!(hop_us(0, 5), None);
        assert_eq!(hop_us(7, 5), None);
        assert_eq!(hop_us(5, 5), Some(0.0));
    }

    #[test]
    fn memory_is_bounded() {
        let mut c = ChainTimes::new(4);
        for k in 0..100 {
            c.note(LogTopic::VehicleState, &at(k, 1, 1 + k));
        }
        assert_eq!(c.published[&LogTopic::VehicleState].len(), 4);
    }
}
