//! The mission's events as the ground sees them, from the stream of target estimates: the
//! first tick (start), a new network generation (retrain), the target hidden (occlusion),
//! given up on (lost), and seen again (reacquired).

/// The target as one estimate shows it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sight {
    /// Observed: the target is in view, or the predictor is still warming up or observing.
    Seen,
    /// Hidden: the predictor is predicting through an occlusion.
    Hidden,
    /// Lost: the predictor gave up on the target.
    Lost,
}

/// An event, with what it is about.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// `start`, `retrain`, `occlusion`, `lost` or `reacquired`.
    pub name: &'static str,
    /// What the event is about, in words.
    pub detail: String,
}

/// Turns the stream of target estimates into events, remembering what the last one showed.
#[derive(Debug, Default, Clone)]
pub struct Events {
    started: bool,
    sight: Option<Sight>,
    generation: u32,
    hidden_since: Option<u64>,
    /// Every event so far, by name (for the end's summary).
    pub counts: std::collections::BTreeMap<&'static str, u64>,
}

impl Events {
    /// The events of tick `tick`'s estimate.
    pub fn estimate(&mut self, tick: u64, sight: Sight, generation: u32) -> Vec<Event> {
        let mut out = Vec::new();
        let counts = &mut self.counts;
        let mut say = |name, detail: String| {
            *counts.entry(name).or_default() += 1;
            out.push(Event { name, detail })
        };
        if !self.started {
            self.started = true;
            say("start", format!("first estimate at tick {tick}"));
        }
        if generation > self.generation {
            if self.generation > 0 || generation > 1 {
                say("retrain", format!("networks of generation {generation}"));
            }
            self.generation = generation;
        }
        match (self.sight, sight) {
            (Some(Sight::Seen), Sight::Hidden) => {
                self.hidden_since = Some(tick);
                say("occlusion", format!("target hidden at tick {tick}"));
            }
            (Some(Sight::Seen) | Some(Sight::Hidden), Sight::Lost) => {
                say("lost", format!("target lost at tick {tick}"));
            }
            (Some(Sight::Hidden) | Some(Sight::Lost), Sight::Seen) => {
                let since = self.hidden_since.take().unwrap_or(tick);
                say(
                    "reacquired",
                    format!(
                        "target seen again at tick {tick}, {} ticks after it was hidden",
                        tick - since
                    ),
                );
            }
            _ => {}
        }
        if sight == Sight::Hidden && self.hidden_since.is_none() {
            self.hidden_since = Some(tick);
        }
        self.sight = Some(sight);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mission_of_sightings_tells_its_story() {
        let mut e = Events::default();
        let mut names = Vec::new();
        let seq = [
            (0, Sight::Seen, 0),
            (1, Sight::Seen, 1),
            (2, Sight::Hidden, 1),
            (3, Sight::Hidden, 1),
            (4, Sight::Lost, 1),
            (5, Sight::Seen, 2),
            (6, Sight::Seen, 2),
        ];
        for (k, s, g) in seq {
            names.extend(e.estimate(k, s, g).into_iter().map(|e| e.name));
        }
        assert_eq!(
            names,
            ["start", "occlusion", "lost", "retrain", "reacquired"]
        );
        assert_eq!(e.counts["occlusion"], 1);
    }
}
