//! The AFCS bridge process: waypoints to velocity commands within the vehicle's limits, every
//! command checked by the safety guard (and the gust flown out), and a fail-safe hover when
//! the setpoints or the state go stale.

use super::driver::{drive, Keyed, Step};
use super::{plant, Context};
use crate::sys::exit::Failure;
use nalgebra::{Point3, Vector3};
use oats_afcs_bridge::guard::{self, guard, GuardParams};
use oats_afcs_bridge::gust::GustObserver;
use oats_afcs_bridge::navigation::{NavFilter, DEFAULT_GAIN};
use oats_afcs_bridge::{command, BridgeParams, Decision};
use oats_shared::journal::Pair;
use oats_shared::topic::{AfcsCommandTopic, PlannerSetpointTopic, VehicleStateTopic};
use oats_shared::wire::{
    AfcsCommand, CommandMode, Header, Intervention, PlannerSetpoint, ServiceId, Vec3, VehicleState,
};

/// Longest guard prediction, seconds (a stop from full speed takes ~3 s here).
const GUARD_HORIZON_S: f64 = 8.0;

/// The bridge's state in flight: its navigation filter and gust observer.
pub struct Bridge {
    params: BridgeParams,
    guard: Option<GuardParams>,
    response: oats_plant::PlantParams,
    world: oats_shared::world::World,
    dt: f64,
    nav: NavFilter,
    gusts: GustObserver,
}

impl Bridge {
    pub fn new(m: &oats_shared::config::MissionConfig) -> Self {
        let response = plant::params(&m.plant);
        let dt = m.timing.dt_s.0;
        let lockstep = m.timing.speed.0 == 0.0;
        Bridge {
            params: BridgeParams {
                max_speed: m.plant.max_speed_mps.0,
                max_climb: m.plant.max_climb_mps.0,
                arrival_radius: m.afcs.arrival_radius_m.0,
                stale_after: m.afcs.stale_after_s.0,
                gain: 1.5,
                braking: 0.5 * m.plant.max_accel_mps2.0,
            },
            guard: m.afcs.guard.then_some(GuardParams {
                response,
                required: m.planner.safety_margin.0 + m.guard_buffer(),
                // In real time a command may be flown one tick longer than meant (it arrives
                // late).
                reaction_s: if lockstep { dt } else { 2.0 * dt },
                dt,
                horizon_s: GUARD_HORIZON_S,
            }),
            response,
            world: m.world.world(),
            dt,
            nav: NavFilter::new(DEFAULT_GAIN),
            gusts: GustObserver::new(response),
        }
    }

    /// The command of setpoint `sp`'s tick, flown from the state `s`.
    pub fn command(&mut self, s: &VehicleState, sp: &PlannerSetpoint) -> AfcsCommand {
        let ground_velocity = Vector3::from(s.gps_velocity);
        let here = self.nav.update(
            s.header.tick,
            Point3::from(Vector3::from(s.gps_position)),
            ground_velocity,
            self.dt,
        );
        let gust = self.gusts.update(s.header.tick, ground_velocity, self.dt);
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
        match command(&self.params, &here, &waypoints, age, 0.0) {
            Decision::Track(wanted) => {
                let (ground, intervention) = match &self.guard {
                    Some(g) => {
                        let v = guard(&self.world, g, &here, &ground_velocity, &wanted);
                        (v.velocity, v.intervention)
                    }
                    None => (wanted, guard::Intervention::None),
                };
                // Fly the gust out: the AFCS flies its command plus the air's motion.
                let flown = self.response.limit(&(ground - gust));
                cmd.mode = CommandMode::Track.code();
                cmd.velocity = Vec3::from(flown);
                cmd.intervention = wire_intervention(intervention).code();
                self.gusts.commanded(flown);
            }
            Decision::Hover(_) => {
                cmd.mode = CommandMode::Hover.code();
                self.gusts.commanded(Vector3::zeros());
            }
        }
        cmd
    }
}

impl Step for Bridge {
    type In = Pair<VehicleState, PlannerSetpoint>;
    type Out = AfcsCommand;
    /// Keyed by the setpoint's tick, flown from the newest state (in real time it may be
    /// newer than the setpoint: its age is what makes the bridge hover).
    fn step(&mut self, Pair(s, sp): &Self::In) -> Result<AfcsCommand, Failure> {
        Ok(self.command(s, sp))
    }
}

pub fn run(ctx: Context) -> Result<(), Failure> {
    if ctx.mission.afcs.link == oats_shared::config::AfcsLink::Mavlink {
        let bridge = Bridge::new(&ctx.mission);
        return super::mavlink::run(ctx, bridge);
    }
    let bridge = Bridge::new(&ctx.mission);
    let inputs = Keyed::<VehicleStateTopic, PlannerSetpointTopic>::open(&ctx.mesh)?;
    let commands = ctx.mesh.publisher::<AfcsCommandTopic>()?;
    let publish = |c: &AfcsCommand| {
        let header = commands.publish(*c)?;
        Ok(AfcsCommand { header, ..*c })
    };
    drive(
        &ctx,
        "afcs-bridge",
        ServiceId::AfcsBridge,
        bridge,
        inputs,
        publish,
    )
}

/// The guard's reason on the wire.
fn wire_intervention(i: guard::Intervention) -> Intervention {
    match i {
        guard::Intervention::None => Intervention::None,
        guard::Intervention::Slow => Intervention::Slow,
        guard::Intervention::Stop => Intervention::Stop,
        guard::Intervention::Climb => Intervention::Climb,
        guard::Intervention::Escape => Intervention::Escape,
    }
}
