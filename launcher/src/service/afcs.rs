//! The AFCS bridge process: waypoints to velocity commands within the vehicle's limits, and
//! a fail-safe hover when the setpoints or the state go stale.

use super::{keep_newest, stop_requested, Context, TickCache, IDLE_WAKE};
use crate::exit::Failure;
use nalgebra::Point3;
use oats_afcs_bridge::{command, BridgeParams, Decision};
use oats_shared::service_loop::{Flow, Input, LoopEvent, ServiceLoop};
use oats_shared::topic::{AfcsCommandTopic, PlannerSetpointTopic, VehicleStateTopic};
use oats_shared::wire::{
    AfcsCommand, CommandMode, Header, PlannerSetpoint, ServiceId, Vec3, VehicleState,
};
use oats_shared::ReaderKind;

pub fn run(ctx: Context) -> Result<(), Failure> {
    let m = &ctx.mission;
    let params = BridgeParams {
        max_speed: m.plant.max_speed_mps.0,
        max_climb: m.plant.max_climb_mps.0,
        arrival_radius: m.afcs.arrival_radius_m.0,
        stale_after: m.afcs.stale_after_s.0,
        gain: 1.5,
    };
    let control = ctx.control()?;
    let states = ctx
        .mesh
        .subscriber::<VehicleStateTopic>(ReaderKind::Lossless)?;
    let setpoints = ctx
        .mesh
        .subscriber::<PlannerSetpointTopic>(ReaderKind::Lossless)?;
    let commands = ctx.mesh.publisher::<AfcsCommandTopic>()?;
    let mut service = ServiceLoop::new(&ctx.mesh, ServiceId::AfcsBridge)?;
    let mut cache: TickCache<AfcsCommand> = TickCache::new();
    let (mut state, mut setpoint): (Option<VehicleState>, Option<PlannerSetpoint>) = (None, None);
    let inputs = [
        Input::new(&control),
        Input::new(&states),
        Input::new(&setpoints),
    ];
    service.run(&inputs, Some(IDLE_WAKE), |svc, event| {
        if event == LoopEvent::Input(0) && stop_requested(&control)? {
            return Ok(Flow::Stop);
        }
        let repeated = keep_newest(&states, &mut state, &cache)?
            | keep_newest(&setpoints, &mut setpoint, &cache)?;
        let Some(s) = state else {
            return Ok(Flow::Continue);
        };
        // Keyed by the setpoint's tick, flown from the newest state (in real time it may be
        // newer than the setpoint: its age is what makes the bridge hover).
        let Some(sp) = setpoint else {
            return Ok(Flow::Continue);
        };
        let k = sp.header.tick;
        if s.header.tick < k {
            return Ok(Flow::Continue);
        }
        if cache.done(k) {
            if repeated {
                commands.publish(cache.output.expect("cached"))?;
            }
            return Ok(Flow::Continue);
        }
        svc.current = sp.header;
        let here = Point3::new(s.gps_position.x, s.gps_position.y, s.gps_position.z);
        let waypoints: Vec<Point3<f64>> = sp
            .waypoints()
            .iter()
            .map(|w| Point3::new(w.x, w.y, w.z))
            .collect();
        let age = s.header.sim_time_s - sp.header.sim_time_s;
        let mut cmd = AfcsCommand {
            header: Header::derived_from(&sp.header),
            ..Default::default()
        };
        match command(&params, &here, &waypoints, age, 0.0) {
            Decision::Track(v) => {
                cmd.mode = CommandMode::Track.code();
                cmd.velocity = Vec3::new(v.x, v.y, v.z);
            }
            Decision::Hover(_) => cmd.mode = CommandMode::Hover.code(),
        }
        let h = commands.publish(cmd)?;
        cache.store(k, AfcsCommand { header: h, ..cmd });
        Ok::<_, Failure>(Flow::Continue)
    })?;
    Ok(())
}
