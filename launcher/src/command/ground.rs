//! `oats ground`: the ground station's side, in the terminal. It joins the vehicles' Zenoh
//! network (connecting to a locator, multicast scouting off unless asked for), shows the
//! vehicles it hears — state, target, planner, health, as `oats inspect` does onboard — and
//! sends them commands, printing each reply.

use crate::services::zenoh_link::{self, LinkConfig};
use crate::sys::exit::Failure;
use clap::{Args, Subcommand};
use oats_ground_link::messages::{json_schema, Body, Message};
use oats_shared::config::{Locator, VehicleName};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use zenoh::Wait;

#[derive(Args)]
pub struct GroundArgs {
    /// Zenoh locator of a vehicle (or router) to connect to; repeat for several
    #[arg(long, value_parser = parse_locator, default_value = "tcp/127.0.0.1:7447")]
    connect: Vec<Locator>,
    /// Find vehicles by Zenoh's multicast scouting as well
    #[arg(long)]
    scout: bool,
    /// A Zenoh configuration file (JSON5) to start from: TLS, user/password
    #[arg(long)]
    zenoh_config: Option<std::path::PathBuf>,
    #[command(subcommand)]
    what: Option<GroundWhat>,
}

#[derive(Subcommand)]
enum GroundWhat {
    /// The vehicles heard, live (the default); `--once` prints one snapshot
    Watch(WatchArgs),
    /// Fly VEHICLE to X,Y,Z and hold there (planned around the world's boxes)
    Goto {
        #[arg(value_parser = parse_vehicle)]
        vehicle: VehicleName,
        /// X,Y,Z in metres (ENU)
        #[arg(value_parser = parse_xyz::<3>, allow_hyphen_values = true)]
        point: [f64; 3],
    },
    /// Track the target nearest to the ground point X,Y
    Track {
        #[arg(value_parser = parse_vehicle)]
        vehicle: VehicleName,
        #[arg(value_parser = parse_xyz::<2>, allow_hyphen_values = true)]
        point: [f64; 2],
    },
    /// Hold where the vehicle is
    Hold {
        #[arg(value_parser = parse_vehicle)]
        vehicle: VehicleName,
    },
    /// Back to the mission's own task
    Resume {
        #[arg(value_parser = parse_vehicle)]
        vehicle: VehicleName,
    },
    /// Fly to the start point and hold
    Abort {
        #[arg(value_parser = parse_vehicle)]
        vehicle: VehicleName,
    },
    /// Print the messages' JSON Schema (`schema = "oats.ground/1"`)
    Schema,
}

#[derive(Args, Default)]
struct WatchArgs {
    /// Listen this long, print one snapshot, and end
    #[arg(long)]
    once: bool,
    /// Seconds to listen for a snapshot (with --once)
    #[arg(long, default_value_t = 2.0)]
    seconds: f64,
    /// The snapshot as JSON
    #[arg(long)]
    json: bool,
}

fn parse_locator(s: &str) -> Result<Locator, String> {
    Locator::parse(s)
}

fn parse_vehicle(s: &str) -> Result<VehicleName, String> {
    VehicleName::parse(s)
}

fn parse_xyz<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let bad = || {
        format!(
            "expected {N} comma-separated numbers, e.g. 10,5{}, got {s:?}",
            if N == 3 { ",12" } else { "" }
        )
    };
    if parts.len() != N {
        return Err(bad());
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(bad)?;
    }
    Ok(out)
}

/// How long a command waits for its reply.
const REPLY_TIMEOUT: Duration = Duration::from_secs(5);

pub fn run(a: GroundArgs) -> Result<(), Failure> {
    if let Some(GroundWhat::Schema) = a.what {
        crate::say!(
            "{}",
            serde_json::to_string_pretty(&json_schema()).map_err(Failure::runtime)?
        );
        return Ok(());
    }
    oats_shared::shutdown::install().map_err(Failure::runtime)?;
    let session = zenoh_link::open(&LinkConfig {
        listen: &[],
        connect: &a.connect,
        multicast_scouting: a.scout,
        zenoh_config: a.zenoh_config.as_deref(),
    })?;
    let result = match a.what {
        None => watch(&session, &WatchArgs::default()),
        Some(GroundWhat::Watch(w)) => watch(&session, &w),
        Some(GroundWhat::Goto {
            vehicle,
            point: [x, y, z],
        }) => command(
            &session,
            &vehicle,
            serde_json::json!({"verb": "goto", "x": x, "y": y, "z": z}),
        ),
        Some(GroundWhat::Track {
            vehicle,
            point: [x, y],
        }) => command(
            &session,
            &vehicle,
            serde_json::json!({"verb": "track", "x": x, "y": y}),
        ),
        Some(GroundWhat::Hold { vehicle }) => {
            command(&session, &vehicle, serde_json::json!({"verb": "hold"}))
        }
        Some(GroundWhat::Resume { vehicle }) => {
            command(&session, &vehicle, serde_json::json!({"verb": "resume"}))
        }
        Some(GroundWhat::Abort { vehicle }) => {
            command(&session, &vehicle, serde_json::json!({"verb": "abort"}))
        }
        Some(GroundWhat::Schema) => Ok(()),
    };
    let _ = session.close().wait();
    result
}

/// Sends `body` (with a fresh id) to `vehicle` and prints its reply.
fn command(
    session: &zenoh::Session,
    vehicle: &VehicleName,
    mut body: serde_json::Value,
) -> Result<(), Failure> {
    let z = |e: zenoh::Error| Failure::runtime(format!("zenoh: {e}"));
    let id = format!(
        "oats-ground-{}-{}",
        std::process::id(),
        zenoh_link::wall_ns()
    );
    body["id"] = id.clone().into();
    let v = &vehicle.0;
    let replies = session
        .declare_subscriber(oats_ground_link::key(v, "cmd/reply"))
        .wait()
        .map_err(z)?;
    // The subscription must reach the vehicle before the command does, or the reply is lost:
    // retry the command until a reply comes (the link answers each; ids tell them apart).
    let deadline = Instant::now() + REPLY_TIMEOUT;
    let mut next_send = Instant::now();
    while Instant::now() < deadline {
        if oats_shared::shutdown::requested() {
            return Err(Failure::with_code(130, String::new()));
        }
        if Instant::now() >= next_send {
            session
                .put(
                    oats_ground_link::key(v, "cmd"),
                    serde_json::to_vec(&body).map_err(Failure::runtime)?,
                )
                .wait()
                .map_err(z)?;
            next_send = Instant::now() + Duration::from_secs(1);
        }
        if let Ok(Some(sample)) = replies.recv_timeout(Duration::from_millis(50)) {
            let Ok(m) = serde_json::from_slice::<Message>(&sample.payload().to_bytes()) else {
                continue;
            };
            if let Body::Reply {
                id: got,
                accepted,
                reason,
                applies_at_tick,
            } = m.body
            {
                if got.as_str() != Some(id.as_str()) {
                    continue;
                }
                if accepted {
                    crate::say!(
                        "{v}: accepted {}; the planner takes it at tick {}",
                        body["verb"].as_str().unwrap_or("?"),
                        applies_at_tick.map_or("?".to_string(), |t| t.to_string())
                    );
                    return Ok(());
                }
                return Err(Failure::with_code(
                    1,
                    format!("{v}: refused: {}", reason.unwrap_or_default()),
                ));
            }
        }
    }
    Err(Failure::with_code(
        1,
        format!(
            "no reply from {v} within {} s: is it on this Zenoh network (oats ground --connect …)?",
            REPLY_TIMEOUT.as_secs()
        ),
    ))
}

/// What a vehicle last said, by kind.
#[derive(Default, Clone, serde::Serialize)]
struct Vehicle {
    state: Option<Message>,
    target: Option<Message>,
    planner: Option<Message>,
    health: Option<Message>,
    last_event: Option<Message>,
    messages: u64,
}

fn watch(session: &zenoh::Session, w: &WatchArgs) -> Result<(), Failure> {
    let z = |e: zenoh::Error| Failure::runtime(format!("zenoh: {e}"));
    let sub = session.declare_subscriber("oats/*/**").wait().map_err(z)?;
    let mut vehicles: BTreeMap<String, Vehicle> = BTreeMap::new();
    let start = Instant::now();
    let mut next_print = Instant::now() + Duration::from_secs(1);
    loop {
        if oats_shared::shutdown::requested() {
            return Ok(());
        }
        if let Ok(Some(sample)) = sub.recv_timeout(Duration::from_millis(50)) {
            if let Ok(m) = serde_json::from_slice::<Message>(&sample.payload().to_bytes()) {
                let v = vehicles.entry(m.vehicle.clone()).or_default();
                v.messages += 1;
                match m.body {
                    Body::State { .. } => v.state = Some(m),
                    Body::Target { .. } => v.target = Some(m),
                    Body::Planner { .. } => v.planner = Some(m),
                    Body::Health { .. } => v.health = Some(m),
                    Body::Event { .. } => v.last_event = Some(m),
                    Body::Reply { .. } => {}
                }
            }
        }
        if w.once {
            if start.elapsed().as_secs_f64() >= w.seconds {
                if w.json {
                    crate::say!(
                        "{}",
                        serde_json::to_string_pretty(&vehicles).map_err(Failure::runtime)?
                    );
                } else {
                    print_vehicles(&vehicles);
                }
                return Ok(());
            }
        } else if Instant::now() >= next_print {
            next_print += Duration::from_secs(1);
            print_vehicles(&vehicles);
        }
    }
}

fn print_vehicles(vehicles: &BTreeMap<String, Vehicle>) {
    if vehicles.is_empty() {
        crate::say!("no vehicle heard yet");
        return;
    }
    for (name, v) in vehicles {
        let state = match v.state.as_ref().map(|m| (&m.body, m.tick, m.sim_time_s)) {
            Some((Body::State { position: p, .. }, tick, t)) => {
                format!(
                    "tick {tick:6} t {t:6.1} s  at ({:6.1},{:6.1},{:5.1})",
                    p[0], p[1], p[2]
                )
            }
            _ => "no state".to_string(),
        };
        let target = match v.target.as_ref().map(|m| &m.body) {
            Some(Body::Target {
                mode, position: p, ..
            }) => format!("target {mode} ({:.1},{:.1})", p[0], p[1]),
            _ => String::new(),
        };
        let planner = match v.planner.as_ref().map(|m| &m.body) {
            Some(Body::Planner {
                behaviour,
                directive,
                ..
            }) => format!("planner {behaviour} ({directive})"),
            _ => String::new(),
        };
        let health = match v.health.as_ref().map(|m| &m.body) {
            Some(Body::Health { services }) => {
                let bad: Vec<&str> = services
                    .iter()
                    .filter(|(_, h)| h.state != "running")
                    .map(|(n, _)| n.as_str())
                    .collect();
                if bad.is_empty() {
                    format!("{} services running", services.len())
                } else {
                    format!("not running: {}", bad.join(", "))
                }
            }
            _ => String::new(),
        };
        crate::say!("{name}: {state}  {target}  {planner}  {health}");
    }
}

impl crate::Run for GroundArgs {
    fn run(self) -> Result<(), Failure> {
        run(self)
    }
}
