//! The `AutopilotLink` sample: what the bridge knows of the link now, for the recorder, the
//! inspector and the launcher's verdict.

use super::link::Counts;
use oats_afcs_bridge::engage::{End, Engage, Request};
use oats_afcs_bridge::plausibility::{Implausible, Plausibility};
use oats_afcs_bridge::tick_clock::TickClock;
use oats_shared::wire::{AutopilotLink, Header, LinkEnd, LinkPhase, LinkRequest, Refusal};

pub struct LinkReport<'a> {
    pub phase: LinkPhase,
    pub engage: &'a Engage,
    /// What the link took and refused.
    pub counts: Counts,
    /// The MAVLink version spoken (0 before the autopilot is known).
    pub version: u32,
    pub plausibility: &'a Plausibility,
    pub clock: Option<&'a TickClock>,
    pub losses: u64,
    pub unsafe_setpoints: u64,
    pub tick: u64,
    pub dt: f64,
}

fn request(r: Option<Request>) -> LinkRequest {
    match r {
        None => LinkRequest::None,
        Some(Request::SetMode) => LinkRequest::SetMode,
        Some(Request::Arm) => LinkRequest::Arm,
        Some(Request::Takeoff) => LinkRequest::Takeoff,
    }
}

fn end(e: Option<&End>) -> LinkEnd {
    match e {
        None => LinkEnd::None,
        Some(End::Disarmed { .. }) => LinkEnd::Disarmed,
        Some(End::ModeTaken { .. }) => LinkEnd::ModeTaken,
        Some(End::ReengageSpent { .. }) => LinkEnd::ReengageSpent,
        Some(End::Refused { .. }) => LinkEnd::Refused,
        Some(End::Unanswered { .. }) => LinkEnd::Unanswered,
    }
}

impl LinkReport<'_> {
    pub fn sample(&self, now: f64, now_ns: u64) -> AutopilotLink {
        let e = self.engage;
        let (in_mode, armed) = e.vehicle();
        let c = &self.counts;
        let p = self.plausibility;
        let ended = e.end();
        // An ended sequence names the request it ended on.
        let asked = match ended {
            Some(End::Refused { request, .. } | End::Unanswered { request, .. }) => Some(*request),
            _ => e.request(),
        };
        AutopilotLink {
            header: Header {
                tick: self.tick,
                sim_time_s: self.tick as f64 * self.dt,
                origin_ns: now_ns,
                ..Default::default()
            },
            phase: self.phase.code(),
            request: request(asked).code(),
            attempt: match ended {
                Some(End::Refused { attempts, .. } | End::Unanswered { attempts, .. }) => *attempts,
                _ => e.attempt(),
            },
            // MAV_RESULT's numbers are the wire's; one the wire does not know shows as failed.
            refusal: e.refusal().map_or(0, |r| {
                Refusal::from_code(r as u32)
                    .unwrap_or(Refusal::Failed)
                    .code()
            }),
            in_mode: in_mode as u32,
            armed: armed as u32,
            end: end(ended).code(),
            mavlink_version: self.version,
            silent_s: e.silent_s(now).unwrap_or(0.0),
            frames: c.frames,
            malformed: c.malformed,
            foreign: c.foreign_address + c.foreign_system,
            losses: self.losses,
            engagements: e.engagements(),
            paused_s: self.clock.map_or(0.0, |c| c.paused_s(now_ns)),
            end_s: if ended.is_some() {
                self.tick as f64 * self.dt
            } else {
                0.0
            },
            foreign_address: c.foreign_address,
            foreign_system: c.foreign_system,
            unsigned_frames: c.unsigned,
            implausible_nonfinite: p.rejected(Implausible::NonFinite),
            implausible_area: p.rejected(Implausible::OutsideArea),
            implausible_jump: p.rejected(Implausible::Jump),
            unsafe_setpoints: self.unsafe_setpoints,
        }
    }
}
