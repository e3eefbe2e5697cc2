//! The planner process: the incremental planner towards the estimated target (track missions,
//! at cruise altitude) or a fixed goal (go-to missions); the next waypoints every tick.

use super::{stop_requested, Context, TickCache, IDLE_WAKE};
use crate::exit::Failure;
use nalgebra::Point3;
use oats_planner::{IncrementalPlanner, Planner};
use oats_shared::config::MissionKind;
use oats_shared::service_loop::{Flow, Input, LoopEvent, ServiceLoop};
use oats_shared::topic::{PlannerSetpointTopic, TargetEstimateTopic, VehicleStateTopic};
use oats_shared::wire::{
    Behaviour, Header, PlannerSetpoint, ServiceId, TargetEstimate, Vec3, VehicleState,
    MAX_WAYPOINTS,
};
use oats_shared::ReaderKind;

pub fn run(ctx: Context) -> Result<(), Failure> {
    let m = &ctx.mission;
    let planner = Planner::new(m.world.world(), m.planner)
        .map_err(|e| Failure::usage(format!("{}: {e}", ctx.args.mission.display())))?;
    let cruise = m.planner.cruise_altitude.0;
    let fixed_goal = match m.mission.kind {
        MissionKind::Goto => m.mission.goal.map(|g| Point3::from(g.0)),
        MissionKind::Track => None,
    };
    let mut inc = IncrementalPlanner::new(planner);
    let control = ctx.control()?;
    let states = ctx
        .mesh
        .subscriber::<VehicleStateTopic>(ReaderKind::Lossless)?;
    let estimates = ctx
        .mesh
        .subscriber::<TargetEstimateTopic>(ReaderKind::Lossless)?;
    let setpoints = ctx.mesh.publisher::<PlannerSetpointTopic>()?;
    let mut service = ServiceLoop::new(&ctx.mesh, ServiceId::Planner)?;
    let mut cache: TickCache<PlannerSetpoint> = TickCache::new();
    let (mut state, mut estimate): (Option<VehicleState>, Option<TargetEstimate>) = (None, None);
    let mut goal: Option<Point3<f64>> = fixed_goal;
    let inputs = [
        Input::new(&control),
        Input::new(&states),
        Input::new(&estimates),
    ];
    service.run(&inputs, Some(IDLE_WAKE), |svc, event| {
        if event == LoopEvent::Input(0) && stop_requested(&control)? {
            return Ok(Flow::Stop);
        }
        let mut repeated = false;
        while let Some(s) = states.take()? {
            repeated |= cache.done(s.header.tick);
            state = Some(s);
        }
        while let Some(e) = estimates.take()? {
            repeated |= cache.done(e.header.tick);
            estimate = Some(e);
        }
        let (Some(s), Some(e)) = (state, estimate) else {
            return Ok(Flow::Continue);
        };
        let k = s.header.tick;
        if e.header.tick != k {
            return Ok(Flow::Continue);
        }
        if cache.done(k) {
            if repeated {
                setpoints.publish(cache.output.expect("cached"))?;
            }
            return Ok(Flow::Continue);
        }
        svc.current = s.header;
        if fixed_goal.is_none() {
            let wanted = Point3::new(e.position.x, e.position.y, cruise);
            // A goal inside an envelope (the target beside a building) cannot be planned
            // to: keep flying to the last one that could.
            if inc.planner().check_goal(&wanted).is_ok() {
                goal = Some(wanted);
            }
        }
        let here = Point3::new(s.gps_position.x, s.gps_position.y, s.gps_position.z);
        let mut sp = PlannerSetpoint {
            header: Header::derived_from(&s.header),
            ..Default::default()
        };
        if let Some(g) = goal {
            sp.goal = Vec3::new(g.x, g.y, g.z);
            match inc.update(here, g, MAX_WAYPOINTS) {
                Ok(w) => {
                    sp.behaviour = w.behaviour.code();
                    sp.waypoint_count = w.points.len() as u32;
                    for (slot, p) in sp.waypoints.iter_mut().zip(&w.points) {
                        *slot = Vec3::new(p.x, p.y, p.z);
                    }
                    if w.points.is_empty() {
                        // At the goal (or stuck): hold here.
                        sp.waypoint_count = 1;
                        sp.waypoints[0] =
                            Vec3::new(here.x, here.y, here.z.max(cruise.min(here.z + 1.0)));
                    }
                }
                Err(err) => {
                    eprintln!("planner: tick {k}: {err}; holding position");
                    sp.behaviour = Behaviour::Ppb.code();
                }
            }
        }
        let h = setpoints.publish(sp)?;
        cache.store(k, PlannerSetpoint { header: h, ..sp });
        Ok::<_, Failure>(Flow::Continue)
    })?;
    Ok(())
}
