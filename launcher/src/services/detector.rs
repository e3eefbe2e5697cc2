//! The detector process (`[camera] model = "rendered"`): it finds the target in each camera
//! frame, where the frame lies in shared memory, puts the blob's pixels back on the ground
//! through the frame's own pose and intrinsics, and publishes the fix as the tick's
//! `target_observation`, its noise figure from the pixel footprint. Between frames (a camera
//! slower than the tick rate) it publishes its last fix again, its noise figure grown by how far
//! the target can have gone since (`target.speed_mps` and its manoeuvres, as the predictor
//! bounds them): the predictor sees an observation every tick, as from the geometric model,
//! and never a hidden target that was only not looked at.
//!
//! The tick comes from the target's truth, whose content the detector never reads: on a tick
//! without a frame, the truth's arrival says the tick has begun (the tracker publishes it after
//! moving the target); on a frame's tick, the frame itself. A tick between frames waits for
//! the frame before it (in real time the next tick's truth can come first, and the frame must
//! not be dropped as stale).

use super::driver::{drive, Inputs, Ready, Step};
use super::Context;
use crate::sys::exit::Failure;
use nalgebra::{Point3, Quaternion, UnitQuaternion};
use oats_camera::detect::Detector;
use oats_camera::{Gate, Intrinsics, Pinhole};
use oats_shared::frame::FrameReader;
use oats_shared::journal::Entry;
use oats_shared::service_loop::Waitable;
use oats_shared::topic::{CameraFrameTopic, TargetObservationTopic, TargetTruthTopic};
use oats_shared::wire::{CameraFrame, Header, ServiceId, TargetObservation, TargetTruth, Vec2};
use oats_shared::{MeshSubscriber, ReaderKind};
use std::cell::RefCell;

/// What the detector made of one tick, as journaled: a frame's detection, or no frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Sighting {
    header: Header,
    /// A frame was exposed at this tick.
    exposed: bool,
    /// The fix found in it: ground x, y and its standard deviation, metres.
    fix: Option<[f64; 3]>,
}

impl Entry for Sighting {
    // The header's five words, two flags, the fix's three floats.
    const LEN: usize = 10 * 8;
    fn write_to(&self, out: &mut Vec<u8>) {
        let h = &self.header;
        for w in [
            h.tick,
            h.sim_time_s.to_bits(),
            h.origin_ns,
            h.publish_ns,
            h.sequence,
        ] {
            out.extend_from_slice(&w.to_le_bytes());
        }
        out.extend_from_slice(&u64::from(self.exposed).to_le_bytes());
        out.extend_from_slice(&u64::from(self.fix.is_some()).to_le_bytes());
        for v in self.fix.unwrap_or_default() {
            out.extend_from_slice(&v.to_bits().to_le_bytes());
        }
    }
    fn read_from(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != Self::LEN {
            return None;
        }
        let w = |i: usize| u64::from_le_bytes(bytes[i * 8..][..8].try_into().expect("8 bytes"));
        let flag = |i: usize| match w(i) {
            0 => Some(false),
            1 => Some(true),
            _ => None,
        };
        let header = Header {
            tick: w(0),
            sim_time_s: f64::from_bits(w(1)),
            origin_ns: w(2),
            publish_ns: w(3),
            sequence: w(4),
        };
        let fix = [7, 8, 9].map(|i| f64::from_bits(w(i)));
        Some(Sighting {
            header,
            exposed: flag(5)?,
            fix: flag(6)?.then_some(fix),
        })
    }
}

/// The camera a frame was exposed with, from the frame itself.
fn camera_of(f: &CameraFrame) -> Pinhole {
    let [w, x, y, z] = f.attitude;
    Pinhole {
        k: Intrinsics {
            fx: f.fx,
            fy: f.fy,
            cx: f.cx,
            cy: f.cy,
            width: f.width,
            height: f.height,
        },
        position: Point3::new(f.position.x, f.position.y, f.position.z),
        rotation: UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)).to_rotation_matrix(),
    }
}

/// The frames, and the ticks between them.
struct Frames {
    /// The tick's clock (its content unread).
    ticks: MeshSubscriber<TargetTruth>,
    frames: FrameReader<CameraFrameTopic>,
    /// Ticks from one frame to the next.
    every: u64,
    detector: RefCell<Detector>,
    gate: Gate,
    /// Ticks between frames whose frame has not been handled yet, oldest first.
    waiting: RefCell<std::collections::VecDeque<Header>>,
}

impl Frames {
    /// The sighting in frame `f`.
    fn look(&self, f: &CameraFrame) -> Sighting {
        let cam = camera_of(f);
        let found = self
            .detector
            .borrow_mut()
            .detect(&f.pixels, &cam, &self.gate);
        Sighting {
            header: Header::derived_from(&f.header),
            exposed: true,
            fix: found.map(|d| [d.ground.x, d.ground.y, d.sigma_m]),
        }
    }

    /// The frames waiting, looked at (a frame of a tick already handled is not: its
    /// observation is cached, and a repeat is answered from it). A frame at a tick that is no
    /// frame's (a camera of another rate) is skipped.
    fn frames(&self, handled: Option<u64>) -> Result<Vec<Ready<Sighting>>, Failure> {
        let mut ready = Vec::new();
        loop {
            let seen = self.frames.read_next(|f| {
                let k = f.header.tick;
                if !k.is_multiple_of(self.every) {
                    return None;
                }
                let sighting = if handled.is_some_and(|h| k <= h) {
                    Sighting {
                        header: Header::derived_from(&f.header),
                        exposed: true,
                        fix: None,
                    }
                } else {
                    self.look(f)
                };
                Some(Ready {
                    header: sighting.header,
                    inputs: sighting,
                    repeat: handled == Some(k),
                })
            })?;
            match seen {
                Some(Some(r)) => ready.push(r),
                Some(None) => {}
                None => return Ok(ready),
            }
        }
    }
}

impl Inputs for Frames {
    type In = Sighting;
    fn waitables(&self) -> Vec<&dyn Waitable> {
        vec![&self.ticks, &self.frames]
    }
    fn take(&self, handled: Option<u64>) -> Result<Vec<Ready<Sighting>>, Failure> {
        let mut waiting = self.waiting.borrow_mut();
        let mut repeats = Vec::new();
        while let Some(t) = self.ticks.take()? {
            let k = t.header.tick;
            // A frame's tick is the frame's to start.
            if k.is_multiple_of(self.every) {
                continue;
            }
            if handled.is_some_and(|h| k <= h) {
                repeats.push(Header::derived_from(&t.header));
            } else {
                waiting.push_back(Header::derived_from(&t.header));
            }
        }
        let mut ready = self.frames(handled)?;
        // The newest frame tick handled or about to be: ticks after it may go.
        let framed = ready.iter().map(|r| r.header.tick).chain(handled).max();
        while let Some(h) = waiting.front().copied() {
            let its_frame = h.tick - h.tick % self.every;
            if framed.is_none_or(|f| f < its_frame) {
                break;
            }
            waiting.pop_front();
            ready.push(Ready {
                header: h,
                inputs: Sighting {
                    header: h,
                    ..Sighting::default()
                },
                repeat: false,
            });
        }
        ready.extend(repeats.into_iter().map(|h| Ready {
            header: h,
            inputs: Sighting {
                header: h,
                ..Sighting::default()
            },
            repeat: handled == Some(h.tick),
        }));
        ready.sort_by_key(|r| r.header.tick);
        Ok(ready)
    }
}

/// The detector's memory: the last frame's observation, held between frames.
struct Hold {
    last: Option<TargetObservation>,
    /// How far the target can move in a tick, m: a held fix's noise figure grows by this each
    /// tick it is held.
    reach_per_tick_m: f64,
}

impl Step for Hold {
    type In = Sighting;
    type Out = TargetObservation;
    fn step(&mut self, s: &Sighting) -> Result<TargetObservation, Failure> {
        let observed = |visible: bool, [x, y, sigma]: [f64; 3]| TargetObservation {
            header: s.header,
            visible: u32::from(visible),
            _reserved: 0,
            position: Vec2::new(x, y),
            noise_std_m: sigma,
        };
        let obs = match (s.exposed, s.fix) {
            (true, Some(fix)) => observed(true, fix),
            (true, None) => observed(false, [0.0; 3]),
            (false, _) => match self.last {
                Some(last) => {
                    let age = s.header.tick.saturating_sub(last.header.tick) as f64;
                    TargetObservation {
                        header: s.header,
                        noise_std_m: last.noise_std_m
                            + f64::from(last.visible) * age * self.reach_per_tick_m,
                        ..last
                    }
                }
                None => observed(false, [0.0; 3]),
            },
        };
        if s.exposed {
            self.last = Some(obs);
        }
        Ok(obs)
    }
}

pub fn run(ctx: Context) -> Result<(), Failure> {
    let m = &ctx.mission;
    let every = m.camera.frame_every(m.timing.dt_s.0).ok_or_else(|| {
        Failure::usage("camera.rate_hz does not divide the tick rate (the mission check)")
    })?;
    let k = Intrinsics::from_fov(
        oats_shared::wire::FRAME_WIDTH,
        oats_shared::wire::FRAME_HEIGHT,
        m.camera.fov_deg.0.to_radians(),
    );
    let inputs = Frames {
        ticks: ctx
            .mesh
            .subscriber::<TargetTruthTopic>(ReaderKind::Lossless)?,
        frames: FrameReader::<CameraFrameTopic>::open(&ctx.mesh)?,
        every,
        detector: RefCell::new(Detector::default()),
        waiting: RefCell::default(),
        gate: Gate::new(
            &k,
            oats_tracker::camera::CAR_TOP_M,
            m.target.all()[0].size_m.0,
            m.camera.min_target_px.0,
        ),
    };
    let observations = ctx.mesh.publisher::<TargetObservationTopic>()?;
    let publish = |o: &TargetObservation| {
        let header = observations.publish(*o)?;
        Ok(TargetObservation { header, ..*o })
    };
    drive(
        &ctx,
        "detector",
        ServiceId::Detector,
        Hold {
            last: None,
            reach_per_tick_m: m.reach_speed_mps() * m.timing.dt_s.0,
        },
        inputs,
        publish,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(tick: u64) -> Header {
        Header {
            tick,
            sim_time_s: tick as f64 * 0.05,
            origin_ns: 7 + tick,
            ..Header::default()
        }
    }

    #[test]
    fn a_sighting_reads_back_as_written() {
        for s in [
            Sighting::default(),
            Sighting {
                header: at(12),
                exposed: true,
                fix: Some([1.5, -2.25, 0.03]),
            },
            Sighting {
                header: at(13),
                exposed: true,
                fix: None,
            },
        ] {
            let mut bytes = Vec::new();
            s.write_to(&mut bytes);
            assert_eq!(bytes.len(), Sighting::LEN);
            assert_eq!(Sighting::read_from(&bytes), Some(s));
        }
        let mut bad = vec![0u8; Sighting::LEN];
        bad[5 * 8] = 2;
        assert_eq!(Sighting::read_from(&bad), None, "a flag of 2");
    }

    #[test]
    fn between_frames_the_last_fix_is_held_and_a_miss_is_not_visible() {
        let mut hold = Hold {
            last: None,
            reach_per_tick_m: 0.25,
        };
        let between = |k| Sighting {
            header: at(k),
            ..Sighting::default()
        };
        let first = hold.step(&between(1)).unwrap();
        assert!(!first.is_visible(), "nothing seen yet");
        let seen = hold
            .step(&Sighting {
                header: at(2),
                exposed: true,
                fix: Some([4.0, 5.0, 0.1]),
            })
            .unwrap();
        assert!(seen.is_visible() && seen.position == Vec2::new(4.0, 5.0));
        let held = hold.step(&between(3)).unwrap();
        assert_eq!(held.header.tick, 3);
        assert!(held.is_visible() && held.position == seen.position);
        assert!(
            (held.noise_std_m - 0.35).abs() < 1e-12,
            "grown by a tick's reach"
        );
        let missed = hold
            .step(&Sighting {
                header: at(4),
                exposed: true,
                fix: None,
            })
            .unwrap();
        assert!(!missed.is_visible());
        assert!(!hold.step(&between(5)).unwrap().is_visible());
    }
}
