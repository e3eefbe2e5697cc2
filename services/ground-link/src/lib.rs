//! `oats-ground-link`: what crosses between the vehicle and the ground, and the decisions the
//! ground link makes, without the network (the process shell owns the Zenoh session).
//!
//! Its main types are [`messages::Message`] (what is sent) and [`desk::Desk`] (what the
//! ground's commands come to).
//!
//! - [`messages`]: the versioned JSON messages (`schema = "oats.ground/1"`), one type for all,
//!   with its JSON Schema for ground stations in any language;
//! - [`command`]: a command from the ground, parsed and validated against the world, with the
//!   reason when it is refused;
//! - [`events`]: the mission's events (start, retrain, occlusion, lost, reacquired) from the
//!   stream of estimates;
//! - [`rate`]: at most so many messages a second;
//! - [`admission`]: what reaches the parser at all (exact key, size, rate, no duplicate keys);
//! - [`desk`]: the command desk: each put admitted, parsed, numbered and answered, a repeat
//!   answered again and applied once.

pub mod admission;
pub mod command;
pub mod desk;
pub mod events;
pub mod messages;
pub mod rate;

/// Every key of a vehicle: `oats/<vehicle>/<topic>`.
pub fn key(vehicle: &str, topic: &str) -> String {
    format!("oats/{vehicle}/{topic}")
}
