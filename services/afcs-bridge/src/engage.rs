//! The engage sequence with a real autopilot, and who has authority over the vehicle, as a
//! pure state machine (the caller passes the time and what the autopilot said; it says what to
//! send): wait for the autopilot's heartbeat, stream setpoints for a while (PX4 refuses
//! OFFBOARD before), ask for the mode (PX4: OFFBOARD; ArduPilot: GUIDED), arm, and on
//! ArduPilot take off. Each request waits for its COMMAND_ACK and for the state in a following
//! heartbeat.
//!
//! Once engaged, the vehicle's word is final, as MAVSDK and mavros treat it:
//! - seen disarmed (a kill switch, a crash detector, a pilot): never armed again — the
//!   sequence [`End`]s, and the mission with it;
//! - out of the mode while the link was fine (a pilot on the RC, the autopilot's own
//!   failsafe): never asked back — it ends;
//! - out of the mode after the link itself was interrupted (the autopilot silent, or this
//!   process restarted: our setpoints stopped, so the autopilot left the mode because of us):
//!   the mode is asked for again, at most `reengage_max` times over the mission.
//!
//! A refusal is an answer: a temporary one (MAV_RESULT_TEMPORARILY_REJECTED, e.g. PX4 before
//! the stream is long enough) is retried a bounded number of times; any other ends the sequence
//! at once with the autopilot's result. A vehicle found already in the mode and armed (a
//! bridge restarted in flight) is engaged at once, never disarmed.

/// The autopilot on the other end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Autopilot {
    /// PX4 flying in OFFBOARD mode: the sequence is set mode, then arm.
    Px4,
    /// ArduPilot flying in GUIDED mode: the sequence is set mode, arm, then take off.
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
    /// The request in words, for messages and logs ("set mode", "arm", "takeoff").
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
    Heartbeat {
        /// In OFFBOARD (PX4) or GUIDED (ArduPilot), the mode the bridge flies in.
        in_mode: bool,
        /// Armed: the motors are live.
        armed: bool,
    },
    /// A COMMAND_ACK of `request`: its MAV_RESULT (0 accepted, anything else a refusal) and
    /// the autopilot's reason in words.
    Ack {
        /// The request acknowledged.
        request: Request,
        /// Its MAV_RESULT: `ACCEPTED`, `TEMPORARILY_REJECTED`, `IN_PROGRESS` or a refusal.
        result: u8,
        /// The autopilot's reason in words (may be empty).
        reason: String,
    },
}

/// MAV_RESULT_ACCEPTED.
pub const ACCEPTED: u8 = 0;
/// MAV_RESULT_TEMPORARILY_REJECTED: try again later.
pub const TEMPORARILY_REJECTED: u8 = 1;
/// MAV_RESULT_IN_PROGRESS: accepted, the result comes later.
pub const IN_PROGRESS: u8 = 5;

/// The timings and limits of the engage sequence; `new` gives the defaults for an autopilot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngageParams {
    /// The autopilot on the other end, which fixes the sequence of requests.
    pub autopilot: Autopilot,
    /// Setpoints streamed before the mode is asked for, s (PX4 wants more than 1 s).
    pub stream_before_s: f64,
    /// How long a request waits for its answer before it is sent again, s.
    pub answer_timeout_s: f64,
    /// Times a request is sent before the sequence gives up.
    pub attempts: u32,
    /// Time a heartbeat may take to show a request's effect, s, counted from the request.
    /// Heartbeats come at 1 Hz: one lost on a lossy link must not end the mission (an accepted
    /// arm is never sent again), so the wait spans two of them after a prompt ACK.
    pub heartbeat_timeout_s: f64,
    /// Silence (no frame at all) after which the autopilot counts as lost, s.
    pub silence_timeout_s: f64,
    /// Times the mode may be asked for again after a link interruption, over the mission.
    pub reengage_max: u32,
    /// A gap in our own setpoint stream longer than this interrupts the link (PX4 leaves
    /// OFFBOARD when the stream stops for COM_OF_LOSS_T, 0.5-1 s: a shorter gap of ours cannot
    /// have cost the mode), s. It also breaks the stream PX4 wants before OFFBOARD.
    pub stream_gap_s: f64,
}

impl EngageParams {
    /// The defaults for `autopilot`: 1.2 s of stream, 1 s answer timeout, 3 attempts.
    pub fn new(autopilot: Autopilot) -> Self {
        EngageParams {
            autopilot,
            stream_before_s: 1.2,
            answer_timeout_s: 1.0,
            attempts: 3,
            heartbeat_timeout_s: 2.5,
            silence_timeout_s: 1.5,
            reengage_max: 1,
            stream_gap_s: 0.5,
        }
    }

    fn sequence(&self) -> &'static [Request] {
        match self.autopilot {
            Autopilot::Px4 => &[Request::SetMode, Request::Arm],
            Autopilot::ArduPilot => &[Request::SetMode, Request::Arm, Request::Takeoff],
        }
    }
}

/// Why the bridge gave the vehicle back. Final: the mission ends, failed, and the bridge is
/// not restarted for it. Times are the caller's clock.
#[derive(Debug, Clone, PartialEq)]
pub enum End {
    /// Seen disarmed after it was engaged.
    Disarmed {
        /// When it was seen disarmed, s on the caller's clock.
        at: f64,
    },
    /// Out of the mode while the link was fine: someone else chose another mode.
    ModeTaken {
        /// When it was seen out of the mode, s on the caller's clock.
        at: f64,
    },
    /// Out of the mode after a link interruption once more than `reengage_max` allows.
    ReengageSpent {
        /// When it was seen out of the mode, s on the caller's clock.
        at: f64,
        /// The `reengage_max` that was spent.
        max: u32,
    },
    /// The autopilot refused a request: its MAV_RESULT and words, after `attempts` requests.
    Refused {
        /// The request refused.
        request: Request,
        /// The MAV_RESULT of the refusal (neither accepted, in progress nor temporarily rejected).
        result: u8,
        /// The autopilot's reason in words.
        reason: String,
        /// Times the request had been sent.
        attempts: u32,
    },
    /// No answer after `attempts` requests, or (`acked`) accepted but no heartbeat showed it.
    Unanswered {
        /// The request left without its answer.
        request: Request,
        /// Times the request had been sent.
        attempts: u32,
        /// Whether it was accepted: then the heartbeat never showed its effect.
        acked: bool,
    },
}

impl End {
    /// The reason in words, `at` being the time to name (the mission's, say).
    pub fn describe(&self, at: f64) -> String {
        match self {
            End::Disarmed { .. } => format!("autopilot disarmed in flight at {at:.1} s: never armed again by the bridge"),
            End::ModeTaken { .. } => format!(
                "the vehicle left the bridge's mode at {at:.1} s while the link was fine (a pilot or the autopilot's failsafe): not asked back"
            ),
            End::ReengageSpent { max, .. } => format!(
                "the vehicle left the bridge's mode at {at:.1} s after a link loss, and afcs.reengage_max = {max} re-engagements are spent"
            ),
            End::Refused {
                request,
                result,
                reason,
                attempts,
            } => format!(
                "autopilot refused {} with MAV_RESULT {result} ({reason}) after {attempts} request(s)",
                request.name()
            ),
            End::Unanswered {
                request,
                attempts,
                acked: true,
            } => format!(
                "autopilot accepted {} but its heartbeat never showed it ({attempts} request(s))",
                request.name()
            ),
            End::Unanswered {
                request, attempts, ..
            } => format!(
                "autopilot never answered {} ({attempts} request(s))",
                request.name()
            ),
        }
    }

    /// The MAV_RESULT of a refusal.
    pub fn refusal(&self) -> Option<u8> {
        match self {
            End::Refused { result, .. } => Some(*result),
            _ => None,
        }
    }
}

/// Where the sequence is.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    /// Waiting for the first heartbeat of the autopilot.
    WaitHeartbeat,
    /// Streaming setpoints since `since`.
    Streaming {
        /// When streaming began, s on the caller's clock.
        since: f64,
    },
    /// Step `step` of the sequence sent `attempt` times, last at `sent_at`.
    Requesting {
        /// Index of the request in the autopilot's sequence.
        step: usize,
        /// Times this request has been sent so far (0 before the first send).
        attempt: u32,
        /// When it was last sent, s on the caller's clock (`-inf` before the first send).
        sent_at: f64,
        /// Whether the autopilot accepted it, so only a heartbeat showing its effect is awaited.
        acked: bool,
    },
    /// In the mode and armed: the bridge has authority over the vehicle.
    Engaged,
    /// Over for good: the vehicle is handed back, and the mission ends with this reason.
    Ended(End),
}

/// What outlives a bridge process (the caller keeps it in the run's restart folder): whether
/// this mission had engaged the vehicle, and the re-engagements and engagements spent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Authority {
    /// Whether this mission had engaged the vehicle at least once.
    pub engaged_before: bool,
    /// Re-engagements after a link interruption spent so far, against `reengage_max`.
    pub reengagements: u32,
    /// Times the vehicle was engaged over the mission, each re-engagement counting.
    pub engagements: u64,
}

/// The engage sequence and authority over the vehicle, as a pure state machine: feed it what
/// the autopilot said with the time, and poll it for what to send.
#[derive(Debug, Clone)]
pub struct Engage {
    params: EngageParams,
    phase: Phase,
    /// When the autopilot's last frame (of any kind) arrived.
    last_heard: Option<f64>,
    in_mode: bool,
    armed: bool,
    /// The autopilot's MAV_RESULT and reason for the last temporary refusal of the step.
    refused: Option<(u8, String)>,
    authority: Authority,
    /// Whether the vehicle was armed when the sequence began: it is flying, so it needs no
    /// arm and no takeoff (a re-engagement after the link was interrupted).
    flying_at_start: bool,
    /// The link was interrupted (the autopilot silent, our stream stopped, or this process
    /// new) since a heartbeat last showed the vehicle engaged: a mode left now was left because
    /// of us.
    interrupted: bool,
    /// When our last setpoint went out, and when the unbroken stream it ends began.
    last_streamed: Option<f64>,
    stream_began: Option<f64>,
}

impl Engage {
    /// A new sequence, waiting for the heartbeat, for a mission that has not engaged yet.
    pub fn new(params: EngageParams) -> Self {
        Self::resumed(params, Authority::default())
    }

    /// A sequence that goes on from `prior` (a restarted bridge): if the mission had engaged
    /// the vehicle, our setpoints stopped while this process was away.
    pub fn resumed(params: EngageParams, prior: Authority) -> Self {
        Engage {
            params,
            phase: Phase::WaitHeartbeat,
            last_heard: None,
            in_mode: false,
            armed: false,
            refused: None,
            authority: prior,
            flying_at_start: false,
            interrupted: prior.engaged_before,
            last_streamed: None,
            stream_began: None,
        }
    }

    /// Where the sequence is now.
    pub fn phase(&self) -> &Phase {
        &self.phase
    }

    /// Whether the bridge has authority over the vehicle now (in the mode and armed).
    pub fn engaged(&self) -> bool {
        self.phase == Phase::Engaged
    }

    /// Why the sequence ended, once it has.
    pub fn end(&self) -> Option<&End> {
        match &self.phase {
            Phase::Ended(e) => Some(e),
            _ => None,
        }
    }

    /// What to keep for a restarted bridge.
    pub fn authority(&self) -> Authority {
        self.authority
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

    /// A frame of the autopilot arrived at `now` (whatever it said). After a silence longer
    /// than the timeout the link counts as interrupted.
    pub fn heard(&mut self, now: f64) {
        if self
            .last_heard
            .is_some_and(|t| now - t > self.params.silence_timeout_s)
        {
            self.interrupted = true;
        }
        self.last_heard = Some(now);
    }

    /// A setpoint went out at `now`. After a gap in the stream longer than `stream_gap_s` the
    /// link counts as interrupted: the autopilot may have left the mode because of us.
    pub fn streamed(&mut self, now: f64) {
        let broken = self
            .last_streamed
            .is_none_or(|t| now - t > self.params.stream_gap_s);
        if broken && self.last_streamed.is_some() {
            self.interrupted = true;
        }
        if broken {
            self.stream_began = Some(now);
        }
        self.last_streamed = Some(now);
    }

    /// Seconds our setpoints have streamed without a gap, at `now` (0 if not streaming).
    pub fn streamed_for(&self, now: f64) -> f64 {
        match (self.stream_began, self.last_streamed) {
            (Some(b), Some(l)) if now - l <= self.params.stream_gap_s => now - b,
            _ => 0.0,
        }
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

    /// The MAV_RESULT of the last refusal of the current step, or of the one that ended it.
    pub fn refusal(&self) -> Option<u8> {
        match &self.phase {
            Phase::Ended(e) => e.refusal(),
            _ => self.refused.as_ref().map(|(r, _)| *r),
        }
    }

    /// What the autopilot's last heartbeat showed: in the mode, armed.
    pub fn vehicle(&self) -> (bool, bool) {
        (self.in_mode, self.armed)
    }

    /// Times the vehicle was engaged over the mission (each re-engagement counts).
    pub fn engagements(&self) -> u64 {
        self.authority.engagements
    }

    fn engaged_now(&mut self, counted: bool) {
        self.phase = Phase::Engaged;
        self.interrupted = false;
        self.authority.engaged_before = true;
        if counted {
            self.authority.engagements += 1;
        }
    }

    fn finish(&mut self, end: End) {
        self.phase = Phase::Ended(end);
    }

    /// Takes what the autopilot said at time `now` (s).
    pub fn on_event(&mut self, e: &Event, now: f64) {
        if matches!(self.phase, Phase::Ended(_)) {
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
        let before = self.authority.engaged_before;
        match self.phase.clone() {
            // Already in the mode and armed (a restarted bridge): engaged, nothing to send. A
            // vehicle that never left the mode is not engaged anew.
            Phase::WaitHeartbeat if flying => self.engaged_now(!before),
            Phase::Streaming { .. } if flying => self.engaged_now(true),
            // Disarmed after this mission engaged it: final, whatever the sequence was doing.
            _ if before && !self.armed => self.finish(End::Disarmed { at: now }),
            Phase::WaitHeartbeat if before => self.reengage(now),
            Phase::WaitHeartbeat => self.phase = Phase::Streaming { since: now },
            Phase::Requesting { step, .. } if self.satisfied(step) => self.next(step + 1),
            // Out of the mode again while arming or taking off: someone else chose it.
            Phase::Requesting { step, .. }
                if !self.in_mode && self.params.sequence()[step] != Request::SetMode =>
            {
                self.finish(End::ModeTaken { at: now })
            }
            Phase::Engaged if !self.in_mode && self.interrupted => self.reengage(now),
            Phase::Engaged if !self.in_mode => self.finish(End::ModeTaken { at: now }),
            // The heartbeat shows the vehicle engaged: the link is whole again.
            Phase::Engaged => self.interrupted = false,
            _ => {}
        }
    }

    /// The vehicle left the mode because the link was interrupted: ask for it again if the
    /// mission has re-engagements left.
    fn reengage(&mut self, now: f64) {
        if self.authority.reengagements >= self.params.reengage_max {
            return self.finish(End::ReengageSpent {
                at: now,
                max: self.params.reengage_max,
            });
        }
        self.authority.reengagements += 1;
        self.phase = Phase::Streaming { since: now };
    }

    /// Whether a step has nothing to do: an armed vehicle needs no arm, a flying one no
    /// takeoff.
    fn needless(&self, r: Request) -> bool {
        match r {
            Request::SetMode => false,
            Request::Arm => self.armed,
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
        match result {
            ACCEPTED | IN_PROGRESS => {
                self.phase = Phase::Requesting {
                    step,
                    attempt,
                    sent_at,
                    acked: true,
                };
                if request == Request::Takeoff && result == ACCEPTED {
                    self.next(step + 1);
                }
            }
            TEMPORARILY_REJECTED => {
                self.refused = Some((result, reason.to_string()));
                // Sent again an answer timeout after the last request ("not yet" needs time),
                // within the attempts.
                self.phase = Phase::Requesting {
                    step,
                    attempt,
                    sent_at,
                    acked: false,
                };
            }
            _ => self.finish(End::Refused {
                request,
                result,
                reason: reason.to_string(),
                attempts: attempt,
            }),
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
            self.engaged_now(true);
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
            Phase::Ended(end) => format!("ended: {}", end.describe(self.end_time())),
        }
    }

    fn end_time(&self) -> f64 {
        match &self.phase {
            Phase::Ended(
                End::Disarmed { at } | End::ModeTaken { at } | End::ReengageSpent { at, .. },
            ) => *at,
            _ => self.last_heard.unwrap_or(0.0),
        }
    }

    /// What to send at time `now`, if anything; advances the streaming wait and the retries.
    pub fn poll(&mut self, now: f64) -> Option<Request> {
        match self.phase.clone() {
            // PX4 takes OFFBOARD only after a stream of setpoints: ours, measured, not assumed.
            Phase::Streaming { since }
                if now - since >= self.params.stream_before_s
                    && self.streamed_for(now) >= self.params.stream_before_s =>
            {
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
                // An accepted arm or takeoff is never sent again: a vehicle that does not show
                // it (a pilot's kill switch between the ACK and the heartbeat) is not armed or
                // launched a second time.
                if acked && request != Request::SetMode {
                    self.finish(End::Unanswered {
                        request,
                        attempts: attempt,
                        acked,
                    });
                    return None;
                }
                if request == Request::Arm && self.authority.engaged_before {
                    // Unreachable by the rules above (a disarmed vehicle ends the sequence
                    // first); kept as the one place that would otherwise arm it again.
                    self.finish(End::Disarmed { at: now });
                    return None;
                }
                if attempt >= self.params.attempts {
                    let refused = self.refused.take();
                    self.finish(match refused {
                        Some((result, reason)) => End::Refused {
                            request,
                            result,
                            reason,
                            attempts: attempt,
                        },
                        None => End::Unanswered {
                            request,
                            attempts: attempt,
                            acked,
                        },
                    });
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
    use proptest::prelude::*;

    fn beat(in_mode: bool, armed: bool) -> Event {
        Event::Heartbeat { in_mode, armed }
    }

    fn answer(request: Request, result: u8) -> Event {
        Event::Ack {
            request,
            result,
            reason: format!("MAV_RESULT {result}"),
        }
    }

    fn ack(request: Request, accepted: bool) -> Event {
        answer(
            request,
            if accepted {
                ACCEPTED
            } else {
                TEMPORARILY_REJECTED
            },
        )
    }

    /// Our setpoints streamed every 50 ms over [from, to].
    fn stream(e: &mut Engage, from: f64, to: f64) {
        let mut t = from;
        while t <= to + 1e-9 {
            e.streamed(t);
            t += 0.05;
        }
    }

    /// A PX4 sequence engaged at 2.6 s.
    fn engaged_px4() -> Engage {
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        e.on_event(&beat(false, false), 0.0);
        stream(&mut e, 0.0, 2.6);
        assert_eq!(e.poll(1.3), Some(Request::SetMode));
        e.on_event(&beat(true, false), 2.5);
        assert_eq!(e.poll(2.5), Some(Request::Arm));
        e.on_event(&beat(true, true), 2.6);
        assert!(e.engaged());
        e
    }

    #[test]
    fn px4_streams_then_switches_to_offboard_then_arms() {
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        assert_eq!(e.poll(0.0), None);
        e.on_event(&beat(false, false), 0.0);
        assert_eq!(e.poll(1.3), None, "nothing streamed yet: no request");
        stream(&mut e, 0.1, 1.0);
        assert_eq!(e.poll(1.0), None, "streams for more than a second first");
        stream(&mut e, 1.05, 3.0);
        assert_eq!(
            e.poll(1.25),
            None,
            "1.2 s of our own stream (from 0.1 s), not of the heartbeat's age"
        );
        assert_eq!(e.poll(1.35), Some(Request::SetMode));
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
    fn ardupilot_also_takes_off_and_after_a_silence_gets_guided_back_without_a_second_takeoff() {
        let mut e = Engage::new(EngageParams::new(Autopilot::ArduPilot));
        e.on_event(&beat(false, false), 0.0);
        stream(&mut e, 0.0, 2.3);
        assert_eq!(e.poll(2.0), Some(Request::SetMode));
        e.on_event(&beat(true, false), 2.1);
        assert_eq!(e.poll(2.1), Some(Request::Arm));
        e.on_event(&beat(true, true), 2.2);
        assert_eq!(e.poll(2.2), Some(Request::Takeoff));
        e.on_event(&ack(Request::Takeoff, true), 2.3);
        assert!(e.engaged());
        // Silent for 2.7 s, then out of GUIDED: the link's doing, so the mode again, once; no
        // arm, no second takeoff.
        e.on_event(&beat(false, true), 5.0);
        stream(&mut e, 5.0, 6.4);
        assert_eq!(e.poll(6.3), Some(Request::SetMode));
        e.on_event(&beat(true, true), 6.4);
        assert!(e.engaged());
        assert_eq!(e.poll(7.0), None);
        assert_eq!(e.authority().reengagements, 1);
    }

    #[test]
    fn a_temporary_refusal_is_retried_then_ends_with_the_autopilots_result() {
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        e.on_event(&beat(false, false), 0.0);
        let mut sent = Vec::new();
        for k in 0..200 {
            let t = k as f64 * 0.05;
            e.streamed(t);
            if e.poll(t) == Some(Request::SetMode) {
                sent.push(t);
                e.on_event(&ack(Request::SetMode, false), t + 0.01);
            }
        }
        assert_eq!(sent.len(), 3, "{sent:?}");
        // "Not yet" is given time: each request an answer timeout after the last.
        assert!(
            sent.windows(2).all(|w| w[1] - w[0] >= 1.0 - 1e-9),
            "{sent:?}"
        );
        let end = e.end().expect("ended");
        assert_eq!(end.refusal(), Some(TEMPORARILY_REJECTED));
        assert!(
            end.describe(1.0)
                .contains("refused set mode with MAV_RESULT 1"),
            "{end:?}"
        );
    }

    #[test]
    fn a_denial_is_an_answer_ending_the_sequence_at_the_first_request() {
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        e.on_event(&beat(false, false), 0.0);
        stream(&mut e, 0.0, 1.4);
        assert_eq!(e.poll(1.3), Some(Request::SetMode));
        e.on_event(&beat(true, false), 1.4);
        assert_eq!(e.poll(1.4), Some(Request::Arm));
        e.on_event(&answer(Request::Arm, 2), 1.45);
        assert_eq!(
            e.end(),
            Some(&End::Refused {
                request: Request::Arm,
                result: 2,
                reason: "MAV_RESULT 2".into(),
                attempts: 1
            })
        );
        assert_eq!(e.refusal(), Some(2));
        for k in 0..20 {
            assert_eq!(e.poll(2.0 + k as f64), None, "one request, never again");
        }
    }

    #[test]
    fn silence_is_retried_after_the_timeout_and_then_ends_unanswered() {
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        e.on_event(&beat(false, false), 0.0);
        stream(&mut e, 0.0, 4.2);
        assert_eq!(e.poll(1.2), Some(Request::SetMode));
        assert_eq!(e.poll(1.7), None, "not before the answer timeout");
        assert_eq!(e.poll(2.2), Some(Request::SetMode));
        assert_eq!(e.poll(3.2), Some(Request::SetMode));
        assert_eq!(e.poll(4.2), None);
        assert!(matches!(
            e.end(),
            Some(End::Unanswered {
                request: Request::SetMode,
                attempts: 3,
                acked: false
            })
        ));
    }

    #[test]
    fn a_vehicle_already_flying_is_engaged_without_a_request() {
        // A bridge restarted mid-flight: the autopilot is in offboard and armed.
        let mut e = Engage::resumed(
            EngageParams::new(Autopilot::Px4),
            Authority {
                engaged_before: true,
                reengagements: 0,
                engagements: 1,
            },
        );
        e.on_event(&beat(true, true), 10.0);
        assert!(e.engaged());
        assert_eq!(e.engagements(), 1, "it never left: not engaged anew");
        assert_eq!(
            e.poll(11.0),
            None,
            "nothing sent: never a disarm, never a mode change"
        );
    }

    #[test]
    fn a_disarm_in_flight_is_final() {
        let mut e = engaged_px4();
        e.on_event(&beat(true, false), 10.0);
        assert_eq!(e.end(), Some(&End::Disarmed { at: 10.0 }));
        // Whatever the autopilot says or does next, nothing is ever asked of it.
        e.on_event(&beat(false, false), 11.0);
        e.on_event(&beat(true, true), 12.0);
        for k in 0..30 {
            assert_eq!(e.poll(12.0 + k as f64 * 0.5), None);
        }
        assert!(e.describe().contains("disarmed in flight at 10.0 s"));
    }

    #[test]
    fn a_disarm_during_a_link_loss_is_final_too() {
        let mut e = engaged_px4();
        e.on_event(&beat(false, false), 8.0);
        assert!(matches!(e.end(), Some(End::Disarmed { .. })));
    }

    #[test]
    fn a_mode_chosen_by_someone_else_while_the_link_was_fine_is_respected() {
        let mut e = engaged_px4();
        for k in 0..10 {
            let t = 3.0 + k as f64 * 0.05;
            e.heard(t);
            e.streamed(t);
        }
        e.on_event(&beat(false, true), 3.5);
        assert_eq!(e.end(), Some(&End::ModeTaken { at: 3.5 }));
        assert_eq!(e.poll(10.0), None, "never asked back");
    }

    #[test]
    fn a_gap_in_our_own_stream_lets_the_mode_be_asked_back_once() {
        let mut e = engaged_px4();
        e.heard(3.0);
        e.streamed(3.0);
        e.heard(3.4);
        e.streamed(3.8); // 0.8 s without a setpoint: PX4 may have left OFFBOARD for it
        e.on_event(&beat(false, true), 3.9);
        assert!(matches!(e.phase(), Phase::Streaming { .. }));
        stream(&mut e, 3.85, 5.3);
        assert_eq!(e.poll(5.2), Some(Request::SetMode));
        e.on_event(&beat(true, true), 5.3);
        assert!(e.engaged());
        assert_eq!(e.engagements(), 2);
        // The budget (1) is spent: the next loss that costs the mode ends it.
        e.on_event(&beat(false, true), 8.0);
        assert_eq!(e.end(), Some(&End::ReengageSpent { at: 8.0, max: 1 }));
    }

    #[test]
    fn a_restarted_bridge_asks_for_the_mode_only_and_never_arms() {
        let prior = Authority {
            engaged_before: true,
            reengagements: 0,
            engagements: 1,
        };
        let mut e = Engage::resumed(EngageParams::new(Autopilot::Px4), prior);
        e.on_event(&beat(false, true), 20.0);
        stream(&mut e, 20.0, 21.4);
        assert_eq!(e.poll(21.3), Some(Request::SetMode));
        e.on_event(&beat(true, true), 21.4);
        assert!(e.engaged());
        let mut e = Engage::resumed(EngageParams::new(Autopilot::Px4), prior);
        e.on_event(&beat(false, false), 20.0);
        assert!(matches!(e.end(), Some(End::Disarmed { .. })), "{e:?}");
    }

    #[test]
    fn leaving_the_mode_during_arming_is_someone_elses_choice() {
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        e.on_event(&beat(false, false), 0.0);
        stream(&mut e, 0.0, 1.9);
        assert_eq!(e.poll(1.3), Some(Request::SetMode));
        e.on_event(&beat(true, false), 1.4);
        assert_eq!(e.poll(1.4), Some(Request::Arm));
        e.on_event(&beat(false, false), 1.9);
        assert!(matches!(e.end(), Some(End::ModeTaken { .. })));
    }

    #[test]
    fn a_refusal_keeps_the_autopilots_result_until_the_step_is_done() {
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        e.on_event(&beat(false, false), 0.0);
        stream(&mut e, 0.0, 2.4);
        assert_eq!(e.poll(1.3), Some(Request::SetMode));
        e.on_event(&ack(Request::SetMode, false), 1.4);
        assert_eq!(e.refusal(), Some(TEMPORARILY_REJECTED));
        assert_eq!(e.poll(1.5), None, "not at once: a second later");
        assert_eq!(e.poll(2.35), Some(Request::SetMode));
        e.on_event(&beat(true, false), 2.4);
        assert_eq!(e.refusal(), None);
        assert_eq!(e.request(), Some(Request::Arm));
    }

    /// A PX4 sequence whose arm was sent at 1.4 s and accepted at 1.45 s (in the mode, not
    /// yet shown armed).
    fn arm_accepted_at_1_45() -> Engage {
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        e.on_event(&beat(false, false), 0.0);
        stream(&mut e, 0.0, 6.0);
        assert_eq!(e.poll(1.3), Some(Request::SetMode));
        e.on_event(&beat(true, false), 1.4);
        assert_eq!(e.poll(1.4), Some(Request::Arm));
        e.on_event(&ack(Request::Arm, true), 1.45);
        e
    }

    #[test]
    fn an_accepted_arm_shown_only_by_the_second_heartbeat_engages() {
        // A lossy link (the PX4 peer's --drop 0.1): the heartbeat a second after the ACK is
        // lost; the one after it shows the vehicle armed. Until 2.5 s this ended the mission
        // ("accepted arm but its heartbeat never showed it"), one flight in ten or so.
        let mut e = arm_accepted_at_1_45();
        for k in 0..20 {
            assert_eq!(
                e.poll(1.5 + k as f64 * 0.1),
                None,
                "waiting for a heartbeat"
            );
            assert!(
                e.end().is_none(),
                "still waiting at {}",
                1.5 + k as f64 * 0.1
            );
        }
        e.on_event(&beat(true, true), 3.4);
        assert!(e.engaged(), "{:?}", e.phase());
    }

    #[test]
    fn an_accepted_arm_the_vehicle_never_shows_is_not_sent_again() {
        let mut e = arm_accepted_at_1_45();
        // A pilot's kill switch between the ACK and the heartbeat: still disarmed.
        e.on_event(&beat(true, false), 2.4);
        for k in 0..40 {
            assert_ne!(e.poll(1.5 + k as f64 * 0.1), Some(Request::Arm));
        }
        assert!(matches!(
            e.end(),
            Some(End::Unanswered {
                request: Request::Arm,
                acked: true,
                ..
            })
        ));
    }

    #[test]
    fn silence_is_a_lost_link() {
        let mut e = Engage::new(EngageParams::new(Autopilot::Px4));
        assert_eq!(e.silent_s(0.0), None);
        e.on_event(&beat(true, true), 0.0);
        assert!(e.link_alive(1.0) && !e.link_alive(1.6));
        // Any frame keeps the link alive: heartbeats come only once a second.
        e.heard(1.4);
        assert!(e.link_alive(2.8));
        assert_eq!(e.silent_s(2.0), Some(0.6000000000000001));
    }

    /// What the autopilot may say, at random.
    fn any_event() -> impl Strategy<Value = (u8, f64)> {
        (0u8..8, 0.0f64..2.0)
    }

    proptest! {
        /// Whatever the autopilot says after the first engagement, in whatever order and with
        /// whatever silences, the bridge never asks to arm again, and once it has seen the
        /// vehicle disarmed it asks nothing at all.
        #[test]
        fn never_armed_again(events in proptest::collection::vec(any_event(), 1..80)) {
            let mut e = engaged_px4();
            let mut t = 3.0;
            let mut disarmed = false;
            for (kind, wait) in events {
                t += wait;
                match kind {
                    0 => e.on_event(&beat(true, true), t),
                    1 => e.on_event(&beat(false, true), t),
                    2 => { e.on_event(&beat(true, false), t); disarmed = true; }
                    3 => { e.on_event(&beat(false, false), t); disarmed = true; }
                    4 => e.on_event(&ack(Request::SetMode, true), t),
                    5 => e.on_event(&ack(Request::Arm, true), t),
                    6 => e.streamed(t),
                    _ => e.heard(t),
                }
                let asked = e.poll(t);
                prop_assert_ne!(asked, Some(Request::Arm));
                if disarmed {
                    // Ended: for the disarm, or for what came before it.
                    prop_assert!(e.end().is_some(), "{:?}", e);
                    prop_assert_eq!(asked, None);
                }
                prop_assert!(e.authority().reengagements <= 1);
            }
        }
    }
}
