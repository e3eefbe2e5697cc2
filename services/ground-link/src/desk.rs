//! The command desk: every command the ground puts, admitted, parsed, numbered and answered,
//! without the network or the mesh (the process shell sends what the desk says and hands the
//! planner what it accepts). Pure: the caller gives the time and the tick.
//!
//! One put gives a [`Handled`]: the messages for the ground in order (an event, then the
//! reply), the lines for the log, and at most one [`Accepted`] command. A command on another
//! key or over the rate gets no reply (it may be another vehicle's; answering a flood feeds
//! it): it is counted and said once a second by [`Desk::news`]. A command repeated with an id
//! already answered gets the same reply and is applied once.

use crate::admission::{self, Bucket, Turned};
use crate::command::{self, Command, Limits};
use crate::messages::Body;
use std::collections::VecDeque;

/// Ticks ahead of the newest state a command is due at (it must reach the planner first).
pub const COMMAND_LEAD_TICKS: u64 = 2;

/// A command the planner is to get.
#[derive(Debug, Clone, PartialEq)]
pub struct Accepted {
    /// The desk's number of the command, from 1 (the mesh's `GroundCommand::id`).
    pub number: u64,
    /// The tick the command applies at.
    pub due_tick: u64,
    /// What was asked.
    pub command: Command,
}

/// What one put of a command comes to.
#[derive(Debug, Default)]
pub struct Handled {
    /// Messages for the ground, in the order they are to be sent.
    pub say: Vec<Body>,
    /// Lines for the link's log (standard error).
    pub log: Vec<String>,
    /// The command to hand the planner, if it was accepted.
    pub apply: Option<Accepted>,
}

/// The ground link's command desk for one vehicle.
pub struct Desk {
    own_key: String,
    limits: Limits,
    bucket: Bucket,
    turned: TurnedAway,
    answered: Answered,
    next_number: u64,
    /// Commands accepted so far.
    pub accepted: u64,
    /// Commands refused so far (answered with the reason).
    pub refused: u64,
    /// What the vehicle does by the ground's word: `mission`, or the verb of the last command.
    pub directive: &'static str,
}

impl Desk {
    /// The desk of the vehicle whose commands come on `own_key`, judged against `limits`.
    pub fn new(own_key: String, limits: Limits) -> Self {
        Desk {
            own_key,
            limits,
            bucket: Bucket::default(),
            turned: TurnedAway::default(),
            answered: Answered::default(),
            next_number: 1,
            accepted: 0,
            refused: 0,
            directive: "mission",
        }
    }

    /// The command `bytes` put on `put_on` at `now_s` (the caller's clock, seconds), when the
    /// newest state is of `tick`.
    pub fn handle(&mut self, put_on: &str, bytes: &[u8], tick: u64, now_s: f64) -> Handled {
        let mut out = Handled::default();
        match admission::admit(&self.own_key, put_on, bytes.len(), now_s, &mut self.bucket) {
            Ok(()) => {}
            Err(Turned::ForeignKey(k)) => {
                self.turned.foreign += 1;
                if self.turned.foreign == 1 {
                    out.log.push(format!(
                        "ground-link: a command put on {k:?}, not {:?}: ignored (counted)",
                        self.own_key
                    ));
                }
                return out;
            }
            Err(Turned::OverRate) => {
                self.turned.over_rate += 1;
                return out;
            }
            Err(Turned::TooLarge(n)) => {
                let reason = format!(
                    "a command of {n} bytes: at most {} are read",
                    admission::MAX_COMMAND_BYTES
                );
                out.say
                    .push(self.refuse(serde_json::Value::Null, reason, &mut out.log));
                return out;
            }
        }
        // A station that did not hear the reply sends again: the same id gets the same
        // answer, and the command is applied once.
        if let Some(done) = self.answered.again(bytes) {
            out.say.push(done);
            return out;
        }
        let reply = match command::parse(bytes, &self.limits) {
            Ok((id, c)) => self.accept(id, c, tick, &mut out),
            Err(r) => self.refuse(r.id, r.reason, &mut out.log),
        };
        self.answered.remember(&reply);
        out.say.push(reply);
        out
    }

    /// What was turned away unanswered since the last call, if anything (said once a second).
    pub fn news(&mut self) -> Option<String> {
        self.turned.news()
    }

    fn accept(&mut self, id: serde_json::Value, c: Command, tick: u64, out: &mut Handled) -> Body {
        let due = tick + COMMAND_LEAD_TICKS;
        out.apply = Some(Accepted {
            number: self.next_number,
            due_tick: due,
            command: c,
        });
        self.next_number += 1;
        self.accepted += 1;
        self.directive = match c {
            Command::Resume => "mission",
            other => other.verb(),
        };
        out.say.push(Body::Event {
            event: "command".into(),
            detail: format!("{} (id {id}) at tick {due}", describe(&c)),
        });
        Body::Reply {
            id,
            accepted: true,
            reason: None,
            applies_at_tick: Some(due),
        }
    }

    fn refuse(&mut self, id: serde_json::Value, reason: String, log: &mut Vec<String>) -> Body {
        self.refused += 1;
        log.push(format!("ground-link: command refused: {reason}"));
        Body::Reply {
            id,
            accepted: false,
            reason: Some(reason),
            applies_at_tick: None,
        }
    }
}

/// A command in words, for the ground's event.
fn describe(c: &Command) -> String {
    match c {
        Command::Goto(p) => format!("goto ({:.1}, {:.1}, {:.1})", p.x, p.y, p.z),
        Command::Track(p) => format!("track the target nearest ({:.1}, {:.1})", p.x, p.y),
        other => other.verb().to_string(),
    }
}

/// Commands turned away before parsing, counted, and how many of them were reported.
#[derive(Default)]
struct TurnedAway {
    foreign: u64,
    over_rate: u64,
    reported: (u64, u64),
}

impl TurnedAway {
    /// What was turned away since the last report, if anything.
    fn news(&mut self) -> Option<String> {
        let (f, r) = (
            self.foreign - self.reported.0,
            self.over_rate - self.reported.1,
        );
        self.reported = (self.foreign, self.over_rate);
        (f + r > 0).then(|| {
            format!(
                "{r} commands over the rate limit ({} a second) and {f} put on another key \
                 dropped in the last second ({} and {} in all)",
                admission::COMMANDS_PER_S,
                self.over_rate,
                self.foreign
            )
        })
    }
}

/// The replies of the last commands, by id, so a repeated command is answered, not re-applied.
#[derive(Default)]
struct Answered(VecDeque<(String, Body)>);

impl Answered {
    const KEPT: usize = 64;

    /// The reply already given to the command in `bytes`, if its id was answered.
    fn again(&self, bytes: &[u8]) -> Option<Body> {
        let v: serde_json::Value = serde_json::from_slice(bytes).ok()?;
        let id = v.get("id").filter(|id| !id.is_null())?.to_string();
        self.0
            .iter()
            .find(|(k, _)| *k == id)
            .map(|(_, b)| b.clone())
    }

    fn remember(&mut self, reply: &Body) {
        if let Body::Reply { id, .. } = reply {
            if !id.is_null() {
                self.0.push_back((id.to_string(), reply.clone()));
                if self.0.len() > Self::KEPT {
                    self.0.pop_front();
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;
    use oats_mission::world::{BoxObstacle, World};

    const KEY: &str = "oats/heli-1/cmd";

    fn desk() -> Desk {
        Desk::new(
            KEY.to_string(),
            Limits {
                world: World::new(vec![BoxObstacle::new([10.0, 0.0], [4.0, 4.0], 8.0, 0.0)]),
                start: Point3::new(0.0, 0.0, 10.0),
                area_half_width_m: 100.0,
                max_altitude_m: 40.0,
                margin_m: 1.5,
            },
        )
    }

    fn reply(b: &Body) -> (bool, Option<String>, Option<u64>) {
        match b {
            Body::Reply {
                accepted,
                reason,
                applies_at_tick,
                ..
            } => (*accepted, reason.clone(), *applies_at_tick),
            other => panic!("expected a reply, got {other:?}"),
        }
    }

    #[test]
    fn an_accepted_goto_is_numbered_due_two_ticks_on_told_and_answered() {
        let mut d = desk();
        let h = d.handle(
            KEY,
            br#"{"id":7,"verb":"goto","x":-20,"y":5,"z":12}"#,
            100,
            0.0,
        );
        let a = h.apply.expect("accepted");
        assert_eq!((a.number, a.due_tick), (1, 102));
        assert_eq!(a.command, Command::Goto(Point3::new(-20.0, 5.0, 12.0)));
        assert_eq!(h.say.len(), 2, "an event, then the reply: {:?}", h.say);
        match &h.say[0] {
            Body::Event { event, detail } => {
                assert_eq!(event, "command");
                assert_eq!(detail, "goto (-20.0, 5.0, 12.0) (id 7) at tick 102");
            }
            other => panic!("expected the command event, got {other:?}"),
        }
        assert_eq!(reply(&h.say[1]), (true, None, Some(102)));
        assert_eq!((d.accepted, d.refused, d.directive), (1, 0, "goto"));
        let next = d.handle(KEY, br#"{"id":8,"verb":"resume"}"#, 120, 0.1);
        assert_eq!(next.apply.unwrap().number, 2);
        assert_eq!(d.directive, "mission");
    }

    #[test]
    fn a_repeated_id_gets_the_same_reply_and_is_applied_once() {
        let mut d = desk();
        let cmd = br#"{"id":"a","verb":"hold"}"#;
        let first = d.handle(KEY, cmd, 10, 0.0);
        let again = d.handle(KEY, cmd, 50, 0.5);
        assert!(first.apply.is_some());
        assert!(again.apply.is_none(), "applied twice");
        assert_eq!(again.say.len(), 1);
        assert_eq!(reply(&again.say[0]), (true, None, Some(12)));
        assert_eq!(d.accepted, 1);
    }

    #[test]
    fn a_refused_command_is_answered_with_its_reason_and_logged() {
        let mut d = desk();
        let h = d.handle(
            KEY,
            br#"{"id":1,"verb":"goto","x":10,"y":0,"z":5}"#,
            10,
            0.0,
        );
        assert!(h.apply.is_none());
        let (accepted, reason, due) = reply(&h.say[0]);
        assert!(!accepted && due.is_none());
        let reason = reason.expect("a reason");
        assert_eq!(h.log, [format!("ground-link: command refused: {reason}")]);
        assert_eq!((d.accepted, d.refused), (0, 1));
    }

    #[test]
    fn a_command_too_large_is_answered_not_parsed() {
        let mut d = desk();
        let big = vec![b' '; admission::MAX_COMMAND_BYTES + 1];
        let h = d.handle(KEY, &big, 10, 0.0);
        let (accepted, reason, _) = reply(&h.say[0]);
        assert!(!accepted);
        assert_eq!(
            reason.unwrap(),
            format!(
                "a command of {} bytes: at most 4096 are read",
                admission::MAX_COMMAND_BYTES + 1
            )
        );
        assert_eq!(d.refused, 1);
    }

    #[test]
    fn another_vehicles_command_gets_no_reply_is_logged_once_and_counted() {
        let mut d = desk();
        let cmd = br#"{"id":1,"verb":"hold"}"#;
        let first = d.handle("oats/heli-2/cmd", cmd, 10, 0.0);
        let second = d.handle("oats/*/cmd", cmd, 10, 0.01);
        assert!(first.say.is_empty() && second.say.is_empty());
        assert!(first.apply.is_none() && second.apply.is_none());
        assert_eq!(first.log.len(), 1);
        assert!(second.log.is_empty(), "said once: {:?}", second.log);
        let news = d.news().expect("news of the foreign commands");
        assert!(news.contains("0 commands over the rate limit"), "{news}");
        assert!(news.contains("2 put on another key"), "{news}");
        assert_eq!(d.news(), None, "said once");
    }

    #[test]
    fn a_flood_past_the_burst_is_dropped_unanswered_and_counted() {
        let mut d = desk();
        let burst = admission::COMMAND_BURST as usize;
        let answered = (0..burst + 10)
            .map(|i| {
                let cmd = format!(r#"{{"id":{i},"verb":"hold"}}"#);
                d.handle(KEY, cmd.as_bytes(), 10, 0.0)
            })
            .filter(|h| !h.say.is_empty())
            .count();
        assert_eq!(answered, burst);
        let news = d.news().unwrap();
        assert!(
            news.starts_with("10 commands over the rate limit"),
            "{news}"
        );
    }
}
