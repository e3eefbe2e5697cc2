//! The engage sequence with a real autopilot, as a pure state machine (the caller passes the
//! time and what the autopilot said; it says what to send): wait for the autopilot's
//! heartbeat, stream setpoints for a while (PX4 refuses OFFBOARD before), ask for the mode
//! (PX4: OFFBOARD; ArduPilot: GUIDED), arm, and on ArduPilot take off. Each request waits for
//! its COMMAND_ACK and for the state in a following heartbeat; a refusal is kept with the
//! autopilot's reason and the request retried a bounded number of times, then the sequence
//! fails with that reason. A vehicle found already in the mode and armed (a bridge restarted in
//! flight) is engaged at once, never disarmed.

/// The autopilot on the other end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Autopilot {
    Px4,
    ArduPilot,
}

/// A request the bridge makes of the autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    /// PX4: MAV_CMD_DO_SET_MODE to OFFBOARD; ArduPilot: to GUIDED.
    SetMode,
    /// MAV_CMD_COMPONENT_ARM_DISARM, arm.
    Arm,
    /// MAV_CMD_NAV_TAKEOFF (ArduPilot only; PX4 offboard climbs on the setpoints).
    Takeoff,
}

impl Request {
    pub fn name(self) -> &'static str {
        match self {
            Request::SetMode => "set mode",
            Request::Arm => "arm",
            Request::Takeoff => "takeoff",
        }
    }
}

/// What the autopilot said.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A HEARTBEAT: whether it is in the mode the bridge flies in, and armed.
    Heartbeat { in_mode: bool, armed: bool },
    /// A COMMAND_ACK of `request`: its MAV_RESULT (0 accepted, anything else a refusal) and
    /// the autopilot's reason in words.
    Ack {
        request: Request,
        result: u8,
        reason: String,
    },
}

/// MAV_RESULT_ACCEPTED.
pub const ACCEPTED: u8 = 0;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngageParams {
    pub autopilot: Autopilot,
    /// Setpoints streamed before the mode is asked for, s (PX4 wants more than 1 s).
    pub stream_before_s: f64,
    /// How long a request waits for its answer before it is sent again, s.
    pub answer_timeout_s: f64,
    /// Times a request is sent before the sequence gives up.
    pub attempts: u32,
    /// Time a heartbeat may take to show a request's effect, s (heartbeats come at 1 Hz).
    pub heartbeat_timeout_s: f64,
    /// Silence (no frame at all) after which the autopilot counts as lost, s.
    pub silence_timeout_s: f64,
}

impl EngageParams {
    pub fn new(autopilot: Autopilot) -> Self {
        EngageParams {
            autopilot,
            stream_before_s: 1.2,
            answer_timeout_s: 1.0,
            attempts: 3,
            heartbeat_timeout_s: 1.5,
            silence_timeout_s: 1.5,
        }
    }

    fn sequence(&self) -> &'static [Request] {
        match self.autopilot {
            Autopilot::Px4 => &[Request::SetMode, Request::Arm],
            Autopilot::ArduPilot => &[Request::SetMode, Request::Arm, Request::Takeoff],
        }
    }
}

/// Where the sequence is.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    WaitHeartbeat,
    /// Streaming setpoints since `since`.
    Streaming {
        since: f64,
    },
    /// Step `step` of the sequence sent `attempt` times, last at `sent_at`.
    Requesting {
        step: usize,
        attempt: u32,
        sent_at: f64,
        acked: bool,
    },
    Engaged,
    Failed(String),
}

#[derive(Debug, Clone)]
pub struct Engage {
    params: EngageParams,
    phase: Phase,
    /// When the autopilot's last frame (of any kind) arrived.
    last_heard: Option<f64>,
    in_mode: bool,
    armed: bool,
    /// The autopilot's MAV_RESULT and reason for the last refusal of the current step.
    refused: Option<(u8, String)>,
    engagements: u64,
    /// Whether the vehicle was armed when the sequence began: it is flying, so it needs no
    /// arm and no takeoff (a re-engagement after the link or the mode was lost).
    flying_at_start: bool,
}

impl Engage {
    pub fn new(params: EngageParams) -> Self {
        Engage {
            params,
            phase: Phase::WaitHeartbeat,
            last_heard: None,
            in_mode: false,
            armed: false,
            refused: None,
            engagements: 0,
            flying_at_start: false,
        }
    }

    pub fn phase(&self) -> &Phase {
        &self.phase
    }

    pub fn engaged(&self) -> bool {
        self.phase == Phase::Engaged
    }

    /// Whether the autopilot was heard (any frame) within the silence timeout.
    pub fn link_alive(&self, now: f64) -> bool {
        self.silent_s(now)
            .is_some_and(|s| s <= self.params.silence_timeout_s)
    }

    /// Seconds since the autopilot's last frame; `None` if it was never heard.
    pub fn silent_s(&self, now: f64) -> Option<f64> {
        self.last_heard.map(|t| (now - t).max(0.0))
    }

    /// A frame of the autopilot arrived at `now` (whatever it said).
    pub fn heard(&mut self, now: f64) {
        self.last_heard = Some(now);
    }

    /// The request of the current step, while one is being made.
    pub fn request(&self) -> Option<Request> {
        match self.phase {
            Phase::Requesting { step, .. } => Some(self.params.sequence()[step]),
            _ => None,
        }
    }

    /// Times the current request was sent (0 outside a request).
    pub fn attempt(&self) -> u32 {
        match self.phase {
            Phase::Requesting { attempt, .. } => attempt,
            _ => 0,
        }
    }

    /// The MAV_RESULT of the last refusal of the current step.
    pub fn refusal(&self) -> Option<u8> {
        self.refused.as_ref().map(|(r, _)| *r)
    }

    /// What the autopilot's last heartbeat showed: in the mode, armed.
    pub fn vehicle(&self) -> (bool, bool) {
        (self.in_mode, self.armed)
    }

    /// Times the vehicle was engaged (each re-engagement counts).
    pub fn engagements(&self) -> u64 {
        self.engagements
    }

    fn engaged_now(&mut self) {
        self.phase = Phase::Engaged;
        self.engagements += 1;
    }

    /// Takes what the autopilot said at time `now` (s).
    pub fn on_event(&mut self, e: &Event, now: f64) {
        if matches!(self.phase, Phase::Failed(_)) {
            return;
        }
        match e {
            Event::Heartbeat { in_mode, armed } => {
                self.heard(now);
                (self.in_mode, self.armed) = (*in_mode, *armed);
                self.on_state(now);
            }
            Event::Ack {
                request,
                result,
                reason,
            } => {
                self.heard(now);
                self.on_ack(*request, *result, reason)
            }
        }
    }

    fn on_state(&mut self, now: f64) {
        let flying = self.in_mode && self.armed;
        match self.phase.clone() {
            // Already in the mode and armed (a restarted bridge): engaged, nothing to send.
            Phase::WaitHeartbeat | Phase::Streaming { .. } if flying => self.engaged_now(),
            Phase::WaitHeartbeat => self.phase = Phase::Streaming { since: now },
            Phase::Requesting { step, .. } if self.satisfied(step) => self.next(step + 1),
            // The autopilot left the mode or disarmed: engage again.
            Phase::Engaged if !flying => self.phase = Phase::Streaming { since: now },
            _ => {}
        }
    }

    /// Whether a step has nothing to do: an armed vehicle needs no arm, a flying one no
    /// takeoff.
    fn needless(&self, r: Request) -> bool {
        match r {
            Request::SetMode => false,
            Request::Arm => self.in_mode && self.armed,
            Request::Takeoff => self.flying_at_start,
        }
    }

    /// Whether the state shows step `step` done (a takeoff shows only in its ACK).
    fn satisfied(&self, step: usize) -> bool {
        match self.params.sequence()[step] {
            Request::SetMode => self.in_mode,
            Request::Arm => self.in_mode && self.armed,
            Request::Takeoff => matches!(self.phase, Phase::Requesting { acked: true, .. }),
        }
    }

    fn on_ack(&mut self, request: Request, result: u8, reason: &str) {
        let Phase::Requesting {
            step,
            attempt,
            sent_at,
            ..
        } = self.phase
        else {
            return;
        };
        if self.params.sequence()[step] != request {
            return;
        }
        if result == ACCEPTED {
            self.phase = Phase::Requesting {
                step,
                attempt,
                sent_at,
                acked: true,
            };
            if request == Request::Takeoff {
                self.next(step + 1);
            }
        } else {
            self.refused = Some((result, reason.to_string()));
            // Sent again at the next poll.
            self.phase = Phase::Requesting {
                step,
                attempt,
                sent_at: f64::NEG_INFINITY,
                acked: false,
            };
        }
    }

    fn next(&mut self, mut step: usize) {
        self.refused = None;
        if step == 0 {
            self.flying_at_start = self.armed;
        }
        let sequence = self.params.sequence();
        while step < sequence.len() && self.needless(sequence[step]) {
            step += 1;
        }
        if step >= sequence.len() {
            self.engaged_now();
        } else {
            self.phase = Phase::Requesting {
                step,
                attempt: 0,
                sent_at: f64::NEG_INFINITY,
                acked: false,
            };
        }
    }

    /// How long a request waits before it is sent again: for its ACK, or, once acknowledged,
    /// for a heartbeat to show its effect (heartbeats come only once a second).
    fn answer_timeout(&self, acked: bool) -> f64 {
        if acked {
            self.params.heartbeat_timeout_s
        } else {
            self.params.answer_timeout_s
        }
    }

    /// What the sequence is doing, in words.
    pub fn describe(&self) -> String {
        match &self.phase {
            Phase::WaitHeartbeat => "waiting for the autopilot's heartbeat".into(),
            Phase::Streaming { .. } => "streaming setpoints".into(),
            Phase::Requesting { step, .. } => {
                format!("asking to {}", self.params.sequence()[*step].name())
            }
            Phase::Engaged => "engaged".into(),
            Phase::Failed(why) => format!("failed: {why}"),
        }
    }

    /// What to send at time `now`, if anything; advances the streaming wait and the retries.
    pub fn poll(&mut self, now: f64) -> Option<Request> {
        match self.phase.clone() {
            Phase::Streaming { since } if now - since >= self.params.stream_before_s => {
                self.next(0);
                self.poll(now)
            }
            Phase::Requesting {
                step,
                attempt,
                sent_at,
                acked,
            } if now - sent_at >= self.answer_timeout(acked) => {
                let request = self.params.sequence()[step];
                if attempt >= self.params.attempts {
                    let why = match &self.refused {
                        Some((_, reason)) => format!("refused: {reason}"),
                        None if acked => "accepted, but the state never showed it".to_string(),
                        None => "no answer".to_string(),
                    };
                    self.phase = Phase::Failed(format!(
                        "autopilot: {} {why} ({attempt} attempts)",
                        request.name()
                    ));
                    return None;
                }
                self.phase = Phase::Requesting {
                    step,
                    attempt: attempt + 1,
                    sent_at: now,
                    acked,
                };
                Some(request)
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn beat(in_mode: bool, armed: bool) -> Event {
        Event::Heartbeat { in_mode, armed }
    }

    fn ack(request: Request, accepted: bool) -> Event {
        Event::Ack {
            request,
            result: if accepted { ACCEPTED } else { 2 },
            reason: if accepted { "" } else { "denied: no setpoints" }.into(),
        }
    }

    #[test]
    fn px4_streams_then_switches_to_offboard_then_arms() {
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        assert_eq!(e.poll(0.0), None);
        e.on_event(&beat(false, false), 0.0);
        assert_eq!(e.poll(1.0), None, "streams for more than a second first");
        assert_eq!(e.poll(1.3), Some(Request::SetMode));
        e.on_event(&ack(Request::SetMode, true), 1.35);
        assert_eq!(e.poll(1.4), None, "waits for the mode in a heartbeat");
        assert_eq!(
            e.poll(2.4),
            None,
            "an acknowledged request waits a heartbeat period longer"
        );
        assert_eq!(e.describe(), "asking to set mode");
        e.on_event(&beat(true, false), 2.5);
        assert_eq!(e.poll(2.5), Some(Request::Arm));
        e.on_event(&ack(Request::Arm, true), 2.55);
        e.on_event(&beat(true, true), 2.6);
        assert!(e.engaged());
        assert_eq!(e.engagements(), 1);
        assert_eq!(e.poll(5.0), None);
    }

    #[test]
    fn ardupilot_also_takes_off() {
        let mut e = Engage::new(EngageParams::new(Autopilot::ArduPilot));
        e.on_event(&beat(false, false), 0.0);
        assert_eq!(e.poll(2.0), Some(Request::SetMode));
        e.on_event(&beat(true, false), 2.1);
        assert_eq!(e.poll(2.1), Some(Request::Arm));
        e.on_event(&beat(true, true), 2.2);
        assert_eq!(e.poll(2.2), Some(Request::Takeoff));
        e.on_event(&ack(Request::Takeoff, true), 2.3);
        assert!(e.engaged());
        // Out of GUIDED in flight, then back: the mode again, no arm, no second takeoff.
        e.on_event(&beat(false, true), 5.0);
        assert_eq!(e.poll(6.3), Some(Request::SetMode));
        e.on_event(&beat(true, true), 6.4);
        assert!(e.engaged());
        assert_eq!(e.poll(7.0), None);
    }

    #[test]
    fn a_refusal_is_retried_then_fails_with_the_autopilots_reason() {
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        e.on_event(&beat(false, false), 0.0);
        let mut sent = 0;
        for k in 0..50 {
            let t = 1.5 + k as f64 * 0.5;
            if e.poll(t) == Some(Request::SetMode) {
                sent += 1;
                e.on_event(&ack(Request::SetMode, false), t + 0.01);
            }
        }
        assert_eq!(sent, 3);
        match e.phase() {
            Phase::Failed(why) => {
                assert!(
                    why.contains("set mode refused: denied: no setpoints"),
                    "{why}"
                )
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn silence_is_retried_after_the_timeout_and_then_fails() {
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        e.on_event(&beat(false, false), 0.0);
        assert_eq!(e.poll(1.2), Some(Request::SetMode));
        assert_eq!(e.poll(1.7), None, "not before the answer timeout");
        assert_eq!(e.poll(2.2), Some(Request::SetMode));
        assert_eq!(e.poll(3.2), Some(Request::SetMode));
        assert_eq!(e.poll(4.2), None);
        assert!(matches!(e.phase(), Phase::Failed(why) if why.contains("no answer")));
    }

    #[test]
    fn a_vehicle_already_flying_is_engaged_without_a_request() {
        // A bridge restarted mid-flight: the autopilot is in offboard and armed.
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        e.on_event(&beat(true, true), 10.0);
        assert!(e.engaged());
        assert_eq!(
            e.poll(11.0),
            None,
            "nothing sent: never a disarm, never a mode change"
        );
    }

    #[test]
    fn leaving_the_mode_starts_the_sequence_again_and_silence_is_a_lost_link() {
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        assert_eq!(e.silent_s(0.0), None);
        e.on_event(&beat(true, true), 0.0);
        assert!(e.link_alive(1.0) && !e.link_alive(1.6));
        // Any frame keeps the link alive: heartbeats come only once a second.
        e.heard(1.4);
        assert!(e.link_alive(2.8));
        assert_eq!(e.silent_s(2.0), Some(0.6000000000000001));
        e.on_event(&beat(false, true), 2.0);
        assert_eq!(e.phase(), &Phase::Streaming { since: 2.0 });
        assert_eq!(e.poll(3.3), Some(Request::SetMode));
        assert_eq!((e.request(), e.attempt()), (Some(Request::SetMode), 1));
        e.on_event(&beat(true, true), 3.4);
        assert!(e.engaged(), "still armed: no arm request");
        assert_eq!(e.engagements(), 2, "a re-engagement counts");
    }

    #[test]
    fn a_refusal_keeps_the_autopilots_result_until_the_step_is_done() {
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        e.on_event(&beat(false, false), 0.0);
        assert_eq!(e.poll(1.3), Some(Request::SetMode));
        e.on_event(&ack(Request::SetMode, false), 1.4);
        assert_eq!(e.refusal(), Some(2));
        assert_eq!(e.poll(1.5), Some(Request::SetMode));
        e.on_event(&beat(true, false), 1.6);
        assert_eq!(e.refusal(), None);
        assert_eq!(e.request(), Some(Request::Arm));
    }
}
