//! The planner process: the incremental planner towards the estimated target (track missions,
//! at cruise altitude) or a fixed goal (go-to missions); the next waypoints every tick.

use super::{keep_newest, stop_requested, Context, TickCache, IDLE_WAKE};
use crate::exit::Failure;
use nalgebra::{Point2, Point3, Vector2, Vector3};
use oats_afcs_bridge::navigation::{NavFilter, DEFAULT_GAIN};
use oats_planner::viewpoint::viewpoint;
use oats_planner::{IncrementalPlanner, Planner};
use oats_shared::config::MissionKind;
use oats_shared::service_loop::{Flow, Input, LoopEvent, ServiceLoop};
use oats_shared::topic::{PlannerSetpointTopic, TargetEstimateTopic, VehicleStateTopic};
use oats_shared::wire::{
    Behaviour, EstimateMode, Header, PlannerSetpoint, ServiceId, TargetEstimate, Vec3,
    VehicleState, MAX_WAYPOINTS,
};
use oats_shared::ReaderKind;

/// Speed along the search spiral, m/s, and its starting radius, m.
const SEARCH_SPEED: f64 = 4.0;
const SEARCH_R0: f64 = 3.0;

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
    let mut lost_since: Option<u64> = None;
    // The camera footprint at cruise altitude, less a fifth for overlap.
    let footprint = 0.8 * cruise * (m.camera.fov_deg.0.to_radians() / 2.0).tan();
    let dt = m.timing.dt_s.0;
    let mut nav = NavFilter::new(DEFAULT_GAIN);
    let inputs = [
        Input::new(&control),
        Input::new(&states),
        Input::new(&estimates),
    ];
    service.run(&inputs, Some(IDLE_WAKE), |svc, event| {
        if event == LoopEvent::Input(0) && stop_requested(&control)? {
            return Ok(Flow::Stop);
        }
        let repeated = keep_newest(&states, &mut state, &cache)?
            | keep_newest(&estimates, &mut estimate, &cache)?;
        let (Some(s), Some(e)) = (state, estimate) else {
            return Ok(Flow::Continue);
        };
        // Keyed by the estimate's tick, planned from the newest state: in lockstep that is the
        // state of the same tick; in real time the state may already be newer.
        let k = e.header.tick;
        if s.header.tick < k {
            return Ok(Flow::Continue);
        }
        if cache.done(k) {
            if repeated {
                setpoints.publish(cache.output.expect("cached"))?;
            }
            return Ok(Flow::Continue);
        }
        svc.current = e.header;
        let here = nav.update(
            s.header.tick,
            Point3::new(s.gps_position.x, s.gps_position.y, s.gps_position.z),
            Vector3::from(s.gps_velocity),
            dt,
        );
        if fixed_goal.is_none() {
            // Where to look: the estimate, or, once the target is lost, a point moving along
            // the search pattern round it.
            let mut centre = Point2::new(e.position.x, e.position.y);
            if e.mode() == Some(EstimateMode::Lost) {
                // Search (paper ref. [2]): an Archimedean spiral r = r0 + b·θ round the last
                // estimate, flown at a constant `SEARCH_SPEED`, its turns `footprint` apart so
                // the camera's footprint sweeps the ground without gaps.
                let since = *lost_since.get_or_insert(k);
                let travelled = (k - since) as f64 * dt * SEARCH_SPEED;
                let b = footprint / std::f64::consts::TAU;
                let theta = ((SEARCH_R0 * SEARCH_R0 + 2.0 * b * travelled).sqrt() - SEARCH_R0) / b;
                let r = SEARCH_R0 + b * theta;
                centre += Vector2::new(theta.cos(), theta.sin()) * r;
            } else {
                lost_since = None;
            }
            // Watch from the tracking offset, turned round the target where that point is
            // inside a building's envelope or has no line of sight; with no viewpoint that can
            // be planned to at all, keep the last goal.
            if let Some(v) = viewpoint(
                inc.planner(),
                centre,
                oats_tracker::camera::CAR_TOP_M,
                Vector2::from(m.mission.tracking_offset.0),
                cruise,
                here,
            ) {
                goal = Some(v.position);
            }
        }
        let mut sp = PlannerSetpoint {
            header: Header::derived_from(&e.header),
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
                        // At the goal: hold it; stuck: hold here.
                        sp.waypoint_count = 1;
                        sp.waypoints[0] = if w.at_goal {
                            Vec3::new(g.x, g.y, g.z)
                        } else {
                            Vec3::new(here.x, here.y, here.z.max(cruise.min(here.z + 1.0)))
                        };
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
