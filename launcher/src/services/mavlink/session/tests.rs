//! The session flown without a socket: a simulated autopilot's frames in, passes at the
//! tick's period, and the effects read back.

use super::*;
use oats_afcs_bridge::engage::{Autopilot, EngageParams, Event};
use oats_shared::wire::{LinkEnd, MAX_WAYPOINTS};
use std::path::Path;

/// The monotonic instant of the bridge's time 0.
const T0_NS: u64 = 5_000_000_000;
const DT: f64 = 0.05;
/// Where the vehicle hovers, ENU.
const HERE: [f64; 3] = [0.0, 0.0, 10.0];

fn mission() -> MissionConfig {
    MissionConfig::parse(Path::new("<default mission>"), oats_shared::DEFAULT_MISSION)
        .expect("the default mission parses")
}

/// A session and its clock, a pass every `DT`.
struct Sim {
    s: Session,
    t: f64,
    /// Every effect, with the time of its pass.
    log: Vec<(f64, Effect)>,
}

impl Sim {
    /// A bridge of a vehicle already flying (a bridge before it engaged it): one heartbeat of
    /// the vehicle in offboard and armed engages it without a request.
    fn engaged() -> Sim {
        let prior = Authority {
            engaged_before: true,
            reengagements: 0,
            engagements: 1,
        };
        let mut sim = Sim::with(Engage::resumed(EngageParams::new(Autopilot::Px4), prior));
        sim.hear(true, true);
        assert!(sim.s.engage.engaged());
        sim
    }

    /// A bridge that has not engaged the vehicle.
    fn cold() -> Sim {
        Sim::with(Engage::new(EngageParams::new(Autopilot::Px4)))
    }

    fn with(engage: Engage) -> Sim {
        let m = mission();
        Sim {
            s: Session::new(&m, Bridge::new(&m), engage, None, T0_NS),
            t: 0.0,
            log: Vec::new(),
        }
    }

    fn now_ns(&self) -> u64 {
        T0_NS + (self.t * 1e9).round() as u64
    }

    /// The autopilot's heartbeat and a fix where the vehicle hovers.
    fn hear(&mut self, in_mode: bool, armed: bool) {
        self.s
            .on_frame(Inbound::Engage(Event::Heartbeat { in_mode, armed }), self.t);
        self.fix(Vector3::from(HERE));
    }

    fn fix(&mut self, position: Vector3<f64>) {
        let inbound = Inbound::Position {
            position,
            velocity: Vector3::zeros(),
        };
        self.s.on_frame(inbound, self.t);
    }

    fn run(&mut self, total_ticks: u64) {
        let c = MissionControl {
            command: ControlCommand::Run.code(),
            total_ticks,
            ..Default::default()
        };
        assert!(!self.s.on_control(&c), "Run is not Stop");
    }

    /// One pass at the current time; its effects.
    fn pass(&mut self) -> Vec<Effect> {
        self.s.on_pass(self.t, self.now_ns(), LinkFacts::default());
        self.effects()
    }

    fn effects(&mut self) -> Vec<Effect> {
        let e = self.s.take_effects();
        self.log.extend(e.iter().map(|x| (self.t, x.clone())));
        e
    }

    /// Passes every `DT` for `seconds`, the autopilot heard each pass if `talking`.
    fn fly(&mut self, seconds: f64, talking: bool) {
        let end = self.t + seconds;
        while self.t + 1e-9 < end {
            self.t += DT;
            if talking {
                self.hear(true, true);
            }
            self.pass();
        }
    }

    /// The planner's setpoint toward `waypoint`, made at the last state's time.
    fn setpoint(&mut self, waypoint: [f64; 3]) -> Vec<Effect> {
        let at = self.s.last_state.expect("a state was published").header;
        let mut sp = PlannerSetpoint {
            header: Header {
                tick: at.tick,
                sim_time_s: at.sim_time_s,
                ..Default::default()
            },
            waypoint_count: 1,
            waypoints: [Vec3::default(); MAX_WAYPOINTS],
            ..Default::default()
        };
        sp.waypoints[0] = Vec3::from(Vector3::from(waypoint));
        self.s.on_setpoint(&sp, self.t);
        self.effects()
    }

    fn states(&self) -> Vec<u64> {
        self.log
            .iter()
            .filter_map(|(_, e)| match e {
                Effect::State(s) => Some(s.header.tick),
                _ => None,
            })
            .collect()
    }

    fn said(&self, part: &str) -> Vec<(f64, String)> {
        self.log
            .iter()
            .filter_map(|(t, e)| match e {
                Effect::Say(line) if line.contains(part) => Some((*t, line.clone())),
                _ => None,
            })
            .collect()
    }
}

fn sends(effects: &[Effect]) -> Vec<Message> {
    effects
        .iter()
        .filter_map(|e| match e {
            Effect::Send(m) => Some(*m),
            _ => None,
        })
        .collect()
}

fn count(effects: &[Effect], f: impl Fn(&Effect) -> bool) -> usize {
    effects.iter().filter(|e| f(e)).count()
}

#[test]
fn nothing_ticks_before_run_and_the_first_run_starts_a_persisted_clock() {
    let mut sim = Sim::engaged();
    sim.fly(0.5, true);
    assert!(sim.states().is_empty(), "no state before Run");
    sim.run(100);
    sim.t += DT;
    sim.hear(true, true);
    let e = sim.pass();
    let saved: Vec<_> = e
        .iter()
        .filter_map(|x| match x {
            Effect::SaveClock(c) => Some(*c),
            _ => None,
        })
        .collect();
    assert_eq!(saved.len(), 1, "the new clock is persisted once: {e:?}");
    assert_eq!(saved[0].origin_ns(), sim.now_ns());
    assert_eq!(sim.states(), vec![0]);
}

#[test]
fn a_setpoint_while_engaged_is_published_and_sent_at_once() {
    let mut sim = Sim::engaged();
    sim.run(1000);
    sim.fly(0.2, true);
    let e = sim.setpoint([3.0, 1.0, 10.0]);
    assert!(
        matches!(e[0], Effect::Command(c) if c.mode() == Some(CommandMode::Track)),
        "the guarded command first, for the recorder: {e:?}"
    );
    match sends(&e)[..] {
        [Message::Setpoint {
            position, velocity, ..
        }] => {
            assert!(velocity.x > 0.0, "moving toward it: {velocity:?}");
            // The position target is a tick of that velocity from where the vehicle is, not
            // the waypoint: the autopilot's position loop pulls towards what the guard checked.
            let want = Vector3::from(HERE) + velocity * DT;
            assert!(
                (position - want).norm() < 1e-9,
                "a tick of the command from here: {position:?}, not {want:?}"
            );
        }
        ref other => panic!("one setpoint sent at once, not {other:?}"),
    }
}

#[test]
fn a_setpoint_before_the_first_state_is_dropped() {
    let mut sim = Sim::engaged();
    let sp = PlannerSetpoint::default();
    sim.s.on_setpoint(&sp, sim.t);
    assert!(sim.effects().is_empty(), "nothing to guard from");
}

#[test]
fn a_silent_autopilot_stops_the_clock_and_the_setpoints_are_then_only_recorded() {
    let mut sim = Sim::engaged();
    sim.run(1000);
    sim.fly(1.0, true);
    let published = sim.states().len();
    // Silent: no fix for afcs.stale_after_s (0.5 s) loses the link, before the 1.5 s of
    // silence would.
    sim.fly(2.0, false);
    let lost = sim.said("autopilot silent for");
    assert_eq!(lost.len(), 1, "one loss, told once: {lost:?}");
    let (at, line) = &lost[0];
    assert!(
        (at - 1.5).abs() < 0.06,
        "lost 0.5 s after the last frame, at {at}"
    );
    assert!(line.contains("the mission's clock stops at tick"), "{line}");
    assert_eq!(sim.s.losses(), 1);
    assert!(sim.s.clock.is_some_and(|c| c.paused()));
    let stopped_at = sim.states().len();
    assert!(stopped_at > published, "ticks went on until the loss");
    // While paused: no tick, and a setpoint is recorded but not sent.
    sim.fly(0.5, false);
    assert_eq!(
        sim.states().len(),
        stopped_at,
        "no tick while the clock stops"
    );
    let e = sim.setpoint([3.0, 1.0, 10.0]);
    assert_eq!(count(&e, |x| matches!(x, Effect::Command(_))), 1);
    assert!(
        sends(&e).is_empty(),
        "not sent while the clock stops: {e:?}"
    );
    // What is streamed is a standstill at the last good fix (no fix for longer than the
    // timeout: the position is in doubt), each period.
    sim.t += DT;
    let streamed = sends(&sim.pass());
    assert!(
        streamed
            .iter()
            .any(|m| matches!(m, Message::Standstill { .. })),
        "the stream goes on during the hold: {streamed:?}"
    );
    for m in streamed {
        assert!(
            matches!(m, Message::Standstill { position, .. } if position == Vector3::from(HERE))
                || m == Message::Heartbeat,
            "a standstill at the last fix, not {m:?}"
        );
    }
}

#[test]
fn a_link_whole_again_starts_the_clock_where_it_stopped() {
    let mut sim = Sim::engaged();
    sim.run(1000);
    sim.fly(1.0, true);
    sim.fly(2.5, false);
    assert!(sim.s.clock.is_some_and(|c| c.paused()));
    let before = sim.states();
    sim.t += DT;
    sim.hear(true, true);
    let e = sim.pass();
    let saved = e.iter().find_map(|x| match x {
        Effect::SaveClock(c) => Some(*c),
        _ => None,
    });
    assert!(
        saved.is_some_and(|c| !c.paused()),
        "the running clock persisted: {e:?}"
    );
    assert_eq!(sim.said("the link is whole again after").len(), 1);
    // The tick that was due when the clock stopped is due now: not a pause ago (a burst of
    // ticks to catch up), nor a period or more from now.
    let wake = e
        .iter()
        .find_map(|x| match x {
            Effect::WakeAt(at) => Some(*at),
            _ => None,
        })
        .expect("a wake for the next tick");
    let dt_ns = (DT * 1e9) as i64;
    let early = sim.now_ns() as i64 - wake as i64;
    assert!(
        (0..dt_ns).contains(&early),
        "woken at {wake}, now {}",
        sim.now_ns()
    );
    sim.fly(1.0, true);
    let ticks = sim.states();
    assert!(ticks.len() > before.len() + 15, "ticks go on: {ticks:?}");
    let consecutive = ticks.windows(2).all(|w| w[1] == w[0] + 1);
    assert!(consecutive, "no tick skipped or repeated: {ticks:?}");
    assert_eq!(sim.s.losses(), 1);
}

#[test]
fn a_setpoint_gone_stale_turns_the_stream_into_a_hold_where_the_vehicle_is() {
    let mut sim = Sim::engaged();
    sim.run(1000);
    sim.fly(0.2, true);
    let sent = sends(&sim.setpoint([3.0, 1.0, 10.0]));
    let toward = |m: &Message| matches!(m, Message::Setpoint { velocity, .. } if velocity.x > 0.0 && velocity.y > 0.0);
    assert!(sent.iter().any(toward), "tracked at first: {sent:?}");
    // No setpoint for longer than afcs.stale_after_s (0.5 s): the stream fills with holds.
    sim.fly(1.0, true);
    let holds: Vec<_> = sim
        .log
        .iter()
        .filter(|(t, _)| *t > 0.2 + 0.6)
        .filter_map(|(_, e)| match e {
            Effect::Send(Message::Setpoint {
                position, velocity, ..
            }) => Some((*position, *velocity)),
            _ => None,
        })
        .collect();
    assert!(!holds.is_empty(), "the stream goes on");
    for (p, v) in holds {
        assert_eq!(p, Vector3::from(HERE), "held where the vehicle was");
        assert_eq!(v, Vector3::zeros());
    }
}

#[test]
fn an_implausible_fix_is_told_once_per_run_and_makes_the_stream_a_standstill() {
    let mut sim = Sim::engaged();
    sim.run(1000);
    sim.fly(0.5, true);
    for _ in 0..3 {
        sim.t += DT;
        sim.fix(Vector3::new(400.0, 0.0, 10.0));
        sim.pass();
    }
    assert_eq!(sim.said("implausible position").len(), 1, "told once");
    let last = sim.log.iter().rev().find_map(|(_, e)| match e {
        Effect::Send(m) => Some(*m),
        _ => None,
    });
    assert!(
        matches!(last, Some(Message::Standstill { position, .. }) if position == Vector3::from(HERE)),
        "a standstill at the last good fix, not {last:?}"
    );
    // Good fixes again: setpoints carry a position again, and a new bad run is told again.
    sim.fly(0.2, true);
    let from = sim.t;
    // While the mesh flies the vehicle the stream's own period is a period and a half.
    sim.fly(0.1, true);
    let streamed: Vec<Message> = sim
        .log
        .iter()
        .filter(|(t, _)| *t > from)
        .filter_map(|(_, e)| match e {
            Effect::Send(m) => Some(*m),
            _ => None,
        })
        .collect();
    assert!(
        matches!(streamed.last(), Some(Message::Setpoint { .. })),
        "a position setpoint again: {streamed:?}"
    );
    sim.t += DT;
    sim.fix(Vector3::new(f64::NAN, 0.0, 10.0));
    sim.pass();
    assert_eq!(sim.said("implausible position").len(), 2);
}

#[test]
fn a_cold_px4_is_streamed_to_then_asked_for_offboard_then_to_arm() {
    let mut sim = Sim::cold();
    sim.run(1000);
    // Heard but not in offboard: the stream runs before any request.
    let mut asked = Vec::new();
    while sim.t < 4.0 && !sim.s.engage.engaged() {
        sim.t += DT;
        let in_mode = asked.contains(&Request::SetMode);
        let armed = asked.contains(&Request::Arm);
        sim.hear(in_mode, armed);
        for m in sends(&sim.pass()) {
            if let Message::Request { request, .. } = m {
                asked.push(request);
            }
        }
    }
    assert_eq!(asked, vec![Request::SetMode, Request::Arm]);
    assert!(sim.s.engage.engaged(), "engaged by {}", sim.t);
    let first_request = sim
        .log
        .iter()
        .find(|(_, e)| matches!(e, Effect::Send(Message::Request { .. })))
        .map(|(t, _)| *t)
        .expect("a request");
    assert!(
        first_request >= 1.2,
        "streamed 1.2 s first: {first_request}"
    );
    assert!(
        sim.log
            .iter()
            .any(|(t, e)| *t < first_request && matches!(e, Effect::Send(Message::Setpoint { .. }))),
        "setpoints streamed before the request"
    );
    assert!(
        sim.log
            .iter()
            .any(|(_, e)| matches!(e, Effect::Send(Message::Heartbeat))),
        "our heartbeat"
    );
    // The mesh hears of the engagement.
    let phases: Vec<u32> = sim
        .log
        .iter()
        .filter_map(|(_, e)| match e {
            Effect::Report(r) => Some(r.phase),
            _ => None,
        })
        .collect();
    assert_eq!(phases.last(), Some(&LinkPhase::Engaged.code()));
}

#[test]
fn a_disarm_in_flight_ends_the_session_with_a_last_report() {
    let mut sim = Sim::engaged();
    sim.run(1000);
    sim.fly(0.5, true);
    assert_eq!(sim.s.ended(sim.t, sim.now_ns(), LinkFacts::default()), None);
    sim.t += DT;
    sim.hear(true, false);
    let why = sim
        .s
        .ended(sim.t, sim.now_ns(), LinkFacts::default())
        .expect("ended");
    assert!(why.contains("disarm"), "{why}");
    let e = sim.effects();
    match &e[..] {
        [Effect::Report(r)] => assert_eq!(r.end, LinkEnd::Disarmed.code()),
        other => panic!("one last report, not {other:?}"),
    }
}

#[test]
fn stop_ends_the_loop() {
    let mut sim = Sim::engaged();
    let stop = MissionControl {
        command: ControlCommand::Stop.code(),
        ..Default::default()
    };
    assert!(sim.s.on_control(&stop));
}

#[test]
fn a_loss_with_nothing_heard_since_the_last_fix_is_the_radio() {
    assert_eq!(loss_reason(1.6, 1.6, 0.0), "autopilot silent for 1.6 s");
    // Heard a moment after the last fix, still the radio (0.1 s of slack).
    assert_eq!(loss_reason(1.55, 1.6, 0.0), "autopilot silent for 1.6 s");
}

#[test]
fn a_loss_while_the_autopilot_talks_is_the_navigation() {
    assert_eq!(
        loss_reason(0.02, 2.0, 1.5),
        "positions implausible for 1.5 s (no good fix for 2.0 s)"
    );
    assert_eq!(
        loss_reason(0.02, 2.0, 0.0),
        "no position for 2.0 s while the autopilot's other messages come"
    );
}

#[test]
fn the_stream_fills_gaps_only_while_the_mesh_flies_the_vehicle() {
    assert_eq!(stream_period_s(true, 0.05), 0.07500000000000001);
    assert_eq!(stream_period_s(false, 0.05), 0.05);
}

#[test]
fn an_autopilot_never_heard_is_waited_for_and_a_silent_one_is_lost() {
    let mut e = Engage::resumed(EngageParams::new(Autopilot::Px4), Authority::default());
    assert_eq!(link_phase(&e, false, 0.0), LinkPhase::WaitHeartbeat);
    e.heard(1.0);
    assert_eq!(link_phase(&e, true, 1.0), LinkPhase::WaitHeartbeat);
    assert_eq!(link_phase(&e, false, 5.0), LinkPhase::Lost);
}
