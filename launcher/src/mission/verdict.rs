//! How a finished flight is judged: pure, from its figures, so every rule is unit-tested.
//!
//! A flight that was interrupted is `Interrupted` whatever it did; one that did not reach its
//! last tick failed (a service gave up, the chain stalled, a service ended it); one that did is
//! `Completed` unless it hit a box, broke the safety margin, ended away from its goal or with
//! its target lost.

use crate::summary::Outcome;

/// What decides a finished flight's outcome, whatever else it did.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// Ticks the vehicle spent inside a box.
    pub collisions: u64,
    /// The closest the vehicle came to a box, metres (∞ in a world without boxes).
    pub min_clearance: f64,
    /// `planner.safety_margin`, metres.
    pub margin: f64,
    /// A go-to mission's final distance from its goal, and the tolerance.
    pub goal: Option<(f64, f64)>,
    /// A track mission that ended with its target lost: for how long it had been searched.
    pub lost: Option<f64>,
}

impl Verdict {
    /// Why the flight failed, or `None` when it did what it was for.
    pub fn failure(&self) -> Option<String> {
        if self.collisions > 0 {
            return Some(format!("{} ticks inside a box", self.collisions));
        }
        if self.min_clearance < self.margin {
            return Some(format!(
                "broke the safety margin: came to {:.3} m of a box (margin {:.3} m)",
                self.min_clearance, self.margin
            ));
        }
        if let Some((d, tol)) = self.goal {
            if d > tol {
                return Some(format!(
                    "ended {d:.3} m from the goal (goal_tolerance {tol:.3} m)"
                ));
            }
        }
        self.lost
            .map(|s| format!("the target was lost at the end (searched for {s:.1} s)"))
    }
}

/// The outcome and the reason of failure of a flight that ended so: `interrupted` by a
/// signal, `completed` its last tick, with `failure` already found in flight (a service gave
/// up, a stall, a service ended the mission).
pub fn judge(
    interrupted: bool,
    completed: bool,
    verdict: &Verdict,
    failure: Option<String>,
) -> (Outcome, Option<String>) {
    if interrupted {
        return (Outcome::Interrupted, failure);
    }
    if !completed {
        // The in-flight reason first; the verdict's when nothing was said.
        return (Outcome::Failed, failure.or_else(|| verdict.failure()));
    }
    match verdict.failure() {
        None => (Outcome::Completed, failure),
        Some(why) => (Outcome::Failed, Some(why)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clean() -> Verdict {
        Verdict {
            collisions: 0,
            min_clearance: 2.0,
            margin: 1.0,
            goal: None,
            lost: None,
        }
    }

    #[test]
    fn a_clean_completed_flight_completes() {
        assert_eq!(
            judge(false, true, &clean(), None),
            (Outcome::Completed, None)
        );
    }

    #[test]
    fn an_interrupted_flight_is_interrupted_even_after_a_collision() {
        let v = Verdict {
            collisions: 3,
            ..clean()
        };
        assert_eq!(judge(true, true, &v, None).0, Outcome::Interrupted);
        assert_eq!(judge(true, false, &v, None).0, Outcome::Interrupted);
    }

    #[test]
    fn a_collision_fails_a_completed_flight_before_the_margin_does() {
        let v = Verdict {
            collisions: 3,
            min_clearance: -0.5,
            ..clean()
        };
        assert_eq!(
            judge(false, true, &v, None),
            (Outcome::Failed, Some("3 ticks inside a box".to_string()))
        );
    }

    #[test]
    fn a_broken_margin_names_the_clearance_and_the_margin() {
        let v = Verdict {
            min_clearance: 0.25,
            ..clean()
        };
        let (outcome, why) = judge(false, true, &v, None);
        assert_eq!(outcome, Outcome::Failed);
        assert_eq!(
            why.unwrap(),
            "broke the safety margin: came to 0.250 m of a box (margin 1.000 m)"
        );
    }

    #[test]
    fn a_goal_missed_by_more_than_the_tolerance_fails_and_within_it_completes() {
        let far = Verdict {
            goal: Some((3.0, 2.0)),
            ..clean()
        };
        let near = Verdict {
            goal: Some((1.5, 2.0)),
            ..clean()
        };
        assert_eq!(
            judge(false, true, &far, None).1.unwrap(),
            "ended 3.000 m from the goal (goal_tolerance 2.000 m)"
        );
        assert_eq!(judge(false, true, &near, None).0, Outcome::Completed);
    }

    #[test]
    fn a_target_lost_at_the_end_fails_a_completed_flight() {
        let v = Verdict {
            lost: Some(12.34),
            ..clean()
        };
        assert_eq!(
            judge(false, true, &v, None).1.unwrap(),
            "the target was lost at the end (searched for 12.3 s)"
        );
    }

    #[test]
    fn an_unfinished_flight_fails_with_the_reason_found_in_flight() {
        let v = Verdict {
            collisions: 1,
            ..clean()
        };
        let said = Some("planner: gave up after 5 restarts".to_string());
        assert_eq!(
            judge(false, false, &v, said.clone()),
            (Outcome::Failed, said)
        );
    }

    #[test]
    fn an_unfinished_flight_with_no_reason_takes_the_verdicts() {
        let v = Verdict {
            collisions: 1,
            ..clean()
        };
        assert_eq!(
            judge(false, false, &v, None).1.as_deref(),
            Some("1 ticks inside a box")
        );
        // Clean and unfinished: failed, with nothing more to say than the caller had.
        assert_eq!(judge(false, false, &clean(), None), (Outcome::Failed, None));
    }
}
