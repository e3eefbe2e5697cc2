//! `oats list` and `oats inspect`: see the meshes running on this machine, and attach to one
//! as a pure reader — lossy subscribers that never slow the loop — to show each topic's rate,
//! latest values and latencies, and each service's heartbeat; on a rendered mission, the camera's
//! frames (`frames.rs`).

mod frames;

use crate::stats::quantile;
use crate::sys::exit::Failure;
use crate::sys::registry::{self, Registration};
use clap::{Args, Subcommand};
use frames::{FrameWatch, FramesSeen};
use oats_shared::chain::{hop_us, ChainTimes};
use oats_shared::clock::monotonic_ns;
use oats_shared::pubsub::PolledReader;
use oats_shared::service_loop::{Flow, ServiceLoop};
use oats_shared::topic::*;
use oats_shared::wire::{
    Heartbeat, LinkEnd, LinkRequest, LogState, PredictionModel, Refusal, ServiceId,
};
use oats_shared::{Mesh, MeshId};
use std::collections::BTreeMap;
use std::io::Write;
use std::time::Duration;

#[derive(Args)]
pub struct ListArgs {
    #[arg(long)]
    json: bool,
}

pub fn list(a: ListArgs) -> Result<(), Failure> {
    let all = registry::running();
    if a.json {
        println!("{}", serde_json::to_string(&all).map_err(Failure::runtime)?);
        return Ok(());
    }
    if all.is_empty() {
        println!("no mesh is running");
    }
    for r in all {
        println!(
            "{}  mission {}  launcher pid {}  up {} s  run folder {}",
            r.mesh,
            r.mission,
            r.pid,
            registry::uptime_s(&r),
            r.run_dir.display()
        );
    }
    Ok(())
}

#[derive(Args)]
pub struct InspectArgs {
    /// Mesh id (the only running mesh when omitted)
    mesh: Option<String>,
    #[command(subcommand)]
    what: Option<InspectWhat>,
    /// Print one snapshot and exit (the default when standard output is not a terminal;
    /// on a terminal the default is the interactive view: arrows pick a topic, q quits)
    #[arg(long)]
    once: bool,
    /// Print the snapshot as one JSON object
    #[arg(long)]
    json: bool,
    /// Seconds to watch before the snapshot
    #[arg(long, default_value_t = 1.0)]
    window: f64,
}

#[derive(Subcommand)]
pub enum InspectWhat {
    /// Print each sample of a topic as it arrives
    Echo {
        /// vehicle_state, target_observation, target_truth, target_estimate, planner_setpoint,
        /// afcs_command or heartbeat
        topic: String,
    },
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| !s.contains(") Z "))
}

/// Per topic: what the inspector saw.
#[derive(Default)]
struct Seen {
    received: u64,
    dropped: u64,
    latest: Option<serde_json::Value>,
    latency_us: Vec<f64>,
    /// This topic's publish time minus its upstream topic's, same tick.
    hop_us: Vec<f64>,
}

/// Ticks of publish times kept per topic to pair with the next topic's samples.
const HOP_MEMORY: usize = 64;

/// One topic's polled reader, type-erased, so the watch list is the topic table.
trait Polled {
    fn topic(&self) -> LogTopic;
    fn take(&self) -> Result<Option<Record>, Failure>;
    fn stats(&self) -> oats_shared::pubsub::ReaderStats;
}

struct Poll<T: Topic>(PolledReader<T::Payload>);

impl<T: Topic> Polled for Poll<T> {
    fn topic(&self) -> LogTopic {
        T::KIND
    }
    fn take(&self) -> Result<Option<Record>, Failure> {
        Ok(self.0.take()?.map(T::record))
    }
    fn stats(&self) -> oats_shared::pubsub::ReaderStats {
        self.0.stats()
    }
}

/// Polled readers of every topic of the table but the launcher's control, in chain order.
fn watch_list(mesh: &Mesh) -> Result<Vec<Box<dyn Polled>>, Failure> {
    struct Open<'a>(&'a Mesh);
    impl PerTopic for Open<'_> {
        type Item = Box<dyn Polled>;
        type Error = oats_shared::MeshError;
        fn make<T: Topic>(&mut self) -> Result<Option<Box<dyn Polled>>, Self::Error> {
            if T::KIND == LogTopic::MissionControl {
                return Ok(None);
            }
            Ok(Some(Box::new(Poll::<T>(self.0.polled_reader::<T>()?))))
        }
    }
    Ok(per_topic(&mut Open(mesh))?
        .into_iter()
        .map(|(_, r)| r)
        .collect())
}

/// The latest sample of a topic, as the inspector shows it.
fn describe(r: &Record) -> serde_json::Value {
    match r {
        Record::VehicleState(s) => serde_json::json!({
            "tick": s.header.tick, "sim_time_s": s.header.sim_time_s,
            "position": [s.true_position.x, s.true_position.y, s.true_position.z],
        }),
        Record::TargetObservation(o) => serde_json::json!({
            "tick": o.header.tick, "visible": o.is_visible(), "position": [o.position.x, o.position.y],
        }),
        Record::TargetTruth(t) => serde_json::json!({
            "tick": t.header.tick, "position": [t.position.x, t.position.y],
        }),
        Record::TargetEstimate(e) => serde_json::json!({
            "tick": e.header.tick, "mode": e.mode().map(|m| m.name()), "position": [e.position.x, e.position.y],
            "generation": e.model_generation, "running_error": e.running_error,
            "model": e.chosen.map(|c| PredictionModel::from_code(c).map_or("?", |m| m.name())),
        }),
        Record::PlannerSetpoint(p) => serde_json::json!({
            "tick": p.header.tick, "behaviour": p.behaviour().map(|b| b.name()), "waypoints": p.waypoint_count,
        }),
        Record::AfcsCommand(c) => serde_json::json!({
            "tick": c.header.tick, "mode": c.mode().map(|m| m.name()), "velocity": [c.velocity.x, c.velocity.y, c.velocity.z],
        }),
        Record::AutopilotLink(l) => serde_json::json!({
            "tick": l.header.tick, "phase": l.phase().map(|p| p.name()),
            "request": l.request().filter(|r| *r != LinkRequest::None).map(|r| r.name()),
            "attempt": l.attempt, "refusal": l.refusal().filter(|r| *r != Refusal::None).map(|r| r.name()),
            "in_mode": l.in_mode == 1, "armed": l.armed == 1, "silent_s": l.silent_s,
            "frames": l.frames, "malformed": l.malformed, "foreign": l.foreign,
            "unsigned": l.unsigned_frames, "implausible": l.implausible(), "mavlink": l.mavlink_version,
            "losses": l.losses, "engagements": l.engagements, "clock_paused_s": l.paused_s,
            "end": l.end().filter(|e| *e != LinkEnd::None).map(|e| e.name()),
        }),
        other => serde_json::json!({ "tick": other.header().tick }),
    }
}

/// Moves this process off the cores the mission is pinned to (when it is pinned and another
/// core is free), so watching takes no CPU time from the loop.
fn stay_off_the_mission_cores(launcher: u32) {
    let Some(theirs) = crate::sys::cpu::allowed(launcher as i32) else {
        return;
    };
    let free: Vec<usize> = (0..crate::sys::cpu::online())
        .filter(|c| !theirs.contains(c))
        .collect();
    if !free.is_empty() {
        // Best effort: watching from the mission's own core only costs it a little.
        let _ = crate::sys::cpu::restrict_to(&free);
    }
}

pub fn inspect(a: InspectArgs) -> Result<(), Failure> {
    let reg = registry::find(a.mesh.as_deref())?;
    stay_off_the_mission_cores(reg.pid);
    let id = MeshId::new(&reg.mesh).map_err(Failure::usage)?;
    let mesh = Mesh::open(&id, "inspector")?;
    match a.what {
        Some(InspectWhat::Echo { topic }) => echo(&mesh, &reg, &topic),
        None if !a.once && !a.json && std::io::IsTerminal::is_terminal(&std::io::stdout()) => {
            interactive(&mesh, &reg)
        }
        None => snapshot(&mesh, &reg, &a),
    }
}

/// What one window saw.
struct Window {
    snapshot: serde_json::Value,
    /// How long it watched, s: the window, or less if the mesh ended.
    window_s: f64,
    /// The mesh ended before the window closed.
    ended: bool,
}

/// The inspector's readers, kept across windows.
struct Watch {
    readers: Vec<Box<dyn Polled>>,
    heartbeats: PolledReader<Heartbeat>,
    /// Each topic's newest sample, across windows: a topic slower than the window (the
    /// autopilot link reports once a second) still shows its last sample.
    latest: BTreeMap<LogTopic, serde_json::Value>,
    /// The camera's frames, on a rendered mission.
    frames: Option<FrameWatch>,
}

/// What one window gathered.
struct Gathered {
    seen: BTreeMap<LogTopic, Seen>,
    beats: BTreeMap<u32, Heartbeat>,
    frames: Option<FramesSeen>,
    /// The mesh ended before the window closed.
    ended: bool,
    /// When a sample was last taken.
    last_sample_ns: Option<u64>,
}

impl Watch {
    fn new(mesh: &Mesh, reg: &Registration) -> Result<Self, Failure> {
        let mut readers = watch_list(mesh)?;
        // Heartbeats are the services' table, not a topic row of the snapshot.
        readers.retain(|r| r.topic() != LogTopic::Heartbeat);
        Ok(Watch {
            readers,
            heartbeats: mesh.polled_reader::<HeartbeatTopic>()?,
            latest: BTreeMap::new(),
            frames: FrameWatch::open(mesh, &reg.run_dir)?,
        })
    }

    /// Watches for `window` seconds, or until the mesh ends: the snapshot of what it saw.
    fn window(&mut self, reg: &Registration, window: f64) -> Result<Window, Failure> {
        let counts = |r: oats_shared::pubsub::ReaderStats| r.received + r.dropped;
        let base: BTreeMap<LogTopic, u64> = self
            .readers
            .iter()
            .map(|r| (r.topic(), counts(r.stats())))
            .collect();
        let start = monotonic_ns();
        let Gathered {
            seen,
            beats,
            frames,
            ended,
            last_sample_ns,
        } = self.gather(reg, window)?;
        for (topic, s) in &seen {
            if let Some(l) = &s.latest {
                self.latest.insert(*topic, l.clone());
            }
        }
        // A mesh that ended: the rates are over the time it published (its launcher's wind-down
        // after the last tick sends nothing), not till the end was seen.
        let until = match (ended, last_sample_ns) {
            (true, Some(last)) => last,
            _ => monotonic_ns(),
        };
        let window_s = (until.saturating_sub(start) as f64 * 1e-9).max(1e-3);
        let snapshot = serde_json::json!({
            "mesh": reg.mesh, "mission": reg.mission, "launcher_pid": reg.pid,
            "uptime_s": registry::uptime_s(reg), "run_dir": reg.run_dir, "window_s": window_s,
            "mesh_ended": ended,
            "topics": self.topics_json(&seen, &base, window_s),
            "camera_frame": frames.map(|f| f.json(window_s)),
            "services": services_json(&beats, reg),
        });
        Ok(Window {
            snapshot,
            window_s,
            ended,
        })
    }

    /// What the topics and the heartbeats carried for `window` seconds, or until the mesh
    /// ended (then true), polled every 20 ms: the inspector attaches no wake-up to the mesh's
    /// topics, so it costs the loop nothing but the samples it copies.
    fn gather(&self, reg: &Registration, window: f64) -> Result<Gathered, Failure> {
        let mut seen: BTreeMap<LogTopic, Seen> = BTreeMap::new();
        let mut frames = self.frames.as_ref().map(|f| (f, f.window()));
        let mut beats: BTreeMap<u32, Heartbeat> = BTreeMap::new();
        let mut chain = ChainTimes::new(HOP_MEMORY);
        let until = monotonic_ns() + (window * 1e9) as u64;
        // When a sample was last taken (at this look's time: polled every 20 ms).
        let mut last_sample_ns = None;
        let mut poll = || -> Result<bool, Failure> {
            for r in &self.readers {
                let s = seen.entry(r.topic()).or_default();
                while let Some(rec) = r.take()? {
                    last_sample_ns = Some(monotonic_ns());
                    let h = rec.header();
                    s.latency_us.extend(hop_us(h.origin_ns, h.publish_ns));
                    s.hop_us.extend(chain.note(rec.topic(), h).hop_us);
                    s.latest = Some(describe(&rec));
                    if let (Some((_, f)), LogTopic::TargetObservation) = (&mut frames, rec.topic())
                    {
                        f.observation(h);
                    }
                }
                let st = r.stats();
                (s.received, s.dropped) = (st.received, st.dropped);
            }
            if let Some((watch, f)) = &mut frames {
                if watch.poll(f)? {
                    last_sample_ns = Some(monotonic_ns());
                }
            }
            while let Some(h) = self.heartbeats.take()? {
                beats.insert(h.service, h);
            }
            Ok(alive(reg.pid))
        };
        let mut ended = false;
        while monotonic_ns() < until {
            std::thread::sleep(Duration::from_millis(20));
            if oats_shared::shutdown::requested() || !poll()? {
                ended = !alive(reg.pid);
                break;
            }
        }
        Ok(Gathered {
            seen,
            beats,
            frames: frames.map(|(_, f)| f),
            ended,
            last_sample_ns,
        })
    }

    /// Each topic's row: its rate over the window, counts, latencies, its newest sample.
    fn topics_json(
        &self,
        seen: &BTreeMap<LogTopic, Seen>,
        base: &BTreeMap<LogTopic, u64>,
        window_s: f64,
    ) -> serde_json::Map<String, serde_json::Value> {
        seen.iter()
            .map(|(topic, s)| {
                let b = base.get(topic).copied().unwrap_or(0);
                (topic.name().to_string(), serde_json::json!({
                    "rate_hz": (s.received + s.dropped).saturating_sub(b) as f64 / window_s,
                    "received": s.received,
                    "dropped": s.dropped,
                    "latency_from_origin_us": { "p50": quantile(&s.latency_us, 0.5), "p99": quantile(&s.latency_us, 0.99) },
                    "hop_from": topic.upstream().map(|u| u.name()),
                    "hop_us": (!s.hop_us.is_empty()).then(|| serde_json::json!({ "p50": quantile(&s.hop_us, 0.5), "p99": quantile(&s.hop_us, 0.99) })),
                    "latest": self.latest.get(topic),
                }))
            })
            .collect()
    }
}

/// Each service's row, from its newest heartbeat: pid, age, state, counters, restarts.
fn services_json(
    beats: &BTreeMap<u32, Heartbeat>,
    reg: &Registration,
) -> serde_json::Map<String, serde_json::Value> {
    let now = monotonic_ns();
    // Restarts are the launcher's to count; it rewrites its registration at each.
    let restarts = registry::current(&reg.mesh)
        .map(|r| r.restarts)
        .unwrap_or_default();
    beats
        .values()
        .filter_map(|h| {
            let name = ServiceId::from_code(h.service)?.name().to_string();
            let age_ms = now.saturating_sub(h.header.publish_ns) as f64 / 1e6;
            let restarts = restarts.get(name.as_str()).copied().unwrap_or(0);
            Some((name, serde_json::json!({
                "pid": h.pid, "heartbeat_age_ms": age_ms, "loops": h.loops,
                "restarts": restarts,
                "state": if !alive(h.pid) { "restarting" } else if age_ms > 1000.0 { "stale" } else { "running" },
                "received": h.received, "rejected": h.rejected, "dropped": h.dropped, "deadline_misses": h.deadline_misses,
                "log": h.log_state().filter(|l| *l != LogState::NoLog).map(|l| l.name()),
                "log_good_to_tick": (h.log_state() == Some(LogState::Stopped)).then_some(h.log_good_to_tick),
            })))
        })
        .collect()
}

/// A snapshot's topics in the chain's order, upstream first.
fn chain_order(snap: &serde_json::Value) -> impl Iterator<Item = (&String, &serde_json::Value)> {
    let mut topics: Vec<_> = snap["topics"].as_object().into_iter().flatten().collect();
    topics.sort_by_key(|(name, _)| {
        LogTopic::from_name(name).map(|t| (t.chain_position().unwrap_or(usize::MAX), t))
    });
    topics.into_iter()
}

fn snapshot(mesh: &Mesh, reg: &Registration, a: &InspectArgs) -> Result<(), Failure> {
    if !(a.window.is_finite() && a.window > 0.0) {
        return Err(Failure::usage(format!(
            "--window: expected a number > 0, got {}",
            a.window
        )));
    }
    oats_shared::shutdown::install().map_err(Failure::runtime)?;
    let mut watch = Watch::new(mesh, reg)?;
    if !a.json {
        // Said at once: a long window is otherwise silent until it closes.
        println!("watching mesh {} for {} s", reg.mesh, a.window);
    }
    let Window {
        snapshot: out,
        window_s,
        ended,
    } = watch.window(reg, a.window)?;
    print_snapshot(&out, reg, a.json);
    if ended {
        // What it saw is printed: its rates over the time its samples came.
        return Err(Failure::with_code(
            1,
            format!(
                "mesh {} ended while attached, {window_s:.1} s into the {} s window: the \
                 figures above are over those {window_s:.1} s",
                reg.mesh, a.window
            ),
        ));
    }
    Ok(())
}

/// A snapshot as JSON (one line) or as the table a person reads.
fn print_snapshot(out: &serde_json::Value, reg: &Registration, json: bool) {
    if json {
        println!("{out}");
    } else {
        println!(
            "mesh {} (mission {}, launcher pid {}, up {} s)",
            reg.mesh,
            reg.mission,
            reg.pid,
            registry::uptime_s(reg)
        );
        for (name, t) in chain_order(out) {
            println!(
                "  {name:20} {:8.1} Hz  latency p50 {:7.1} µs  hop p50 {:>7} µs  latest {}",
                t["rate_hz"].as_f64().unwrap_or(0.0),
                t["latency_from_origin_us"]["p50"].as_f64().unwrap_or(0.0),
                t["hop_us"]["p50"]
                    .as_f64()
                    .map_or("-".into(), |v| format!("{v:.1}")),
                t["latest"]
            );
        }
        if let Some(line) = frames_line(&out["camera_frame"]) {
            println!("  {line}");
        }
        for (name, s) in out["services"].as_object().into_iter().flatten() {
            println!(
                "  {name:12} pid {:7}  {:10}  restarts {}  heartbeat {:6.1} ms ago",
                s["pid"],
                s["state"].as_str().unwrap_or(""),
                s["restarts"],
                s["heartbeat_age_ms"].as_f64().unwrap_or(0.0)
            );
        }
    }
}

/// The frames' line of a rendered mission: their rate, the render's latency from the tick's
/// origin, and the hop to the detector's observation of the same tick.
fn frames_line(f: &serde_json::Value) -> Option<String> {
    if f.is_null() {
        return None;
    }
    let us = |v: &serde_json::Value| v.as_f64().map_or("-".into(), |v| format!("{v:.1}"));
    Some(format!(
        "{:20} {:8.1} Hz  latency p50 {:>7} µs  to the detector's observation p50 {:>7} µs, \
         p99 {:>7} µs  dropped {}",
        "camera_frame",
        f["rate_hz"].as_f64().unwrap_or(0.0),
        us(&f["latency_from_origin_us"]["p50"]),
        us(&f["to_observation_us"]["p50"]),
        us(&f["to_observation_us"]["p99"]),
        f["dropped"]
    ))
}

fn echo(mesh: &Mesh, reg: &Registration, topic: &str) -> Result<(), Failure> {
    struct Echo<'a> {
        mesh: &'a Mesh,
        reg: &'a Registration,
        topic: &'a str,
        result: Option<Result<(), Failure>>,
    }
    impl TopicVisitor for Echo<'_> {
        fn visit<T: Topic>(&mut self) {
            if T::KIND.name() == self.topic && T::KIND != LogTopic::MissionControl {
                self.result = Some(echo_topic::<T>(self.mesh, self.reg));
            }
        }
    }
    let mut e = Echo {
        mesh,
        reg,
        topic,
        result: None,
    };
    visit_all(&mut e);
    e.result.unwrap_or_else(|| {
        Err(Failure::usage(format!(
            "unknown topic {topic:?}: one of {}",
            ALL_NAMES.join(", ").replace("oats/", "")
        )))
    })
}

/// Prints each sample of topic `T` as it arrives, until the mesh ends or stdout closes.
fn echo_topic<T: Topic>(mesh: &Mesh, reg: &Registration) -> Result<(), Failure> {
    let sub = mesh.polled_reader::<T>()?;
    let mut service = ServiceLoop::new(mesh, ServiceId::Probe)?;
    let mut gone = false;
    let mut out = std::io::stdout().lock();
    service.run(&[], Some(Duration::from_millis(10)), |_, _| {
        while let Some(s) = sub.take()? {
            // A closed pipe (`| head`) ends the echo quietly, as it ends `cat`.
            if writeln!(out, "{s:?}").and_then(|_| out.flush()).is_err() {
                return Ok(Flow::Stop);
            }
        }
        if !alive(reg.pid) {
            gone = true;
            return Ok(Flow::Stop);
        }
        Ok::<_, Failure>(Flow::Continue)
    })?;
    if gone {
        return Err(Failure::with_code(1, format!("mesh {} ended", reg.mesh)));
    }
    Ok(())
}

/// The interactive view: refreshes in place every quarter second.
fn interactive(mesh: &Mesh, reg: &Registration) -> Result<(), Failure> {
    use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind};
    oats_shared::shutdown::install().map_err(Failure::runtime)?;
    let mut watch = Watch::new(mesh, reg)?;
    let mut terminal = ratatui::init();
    let mut selected = 0usize;
    let result = 'view: loop {
        let snap = match watch.window(reg, 0.25) {
            Ok(w) if w.ended => {
                break Err(Failure::with_code(
                    1,
                    format!("mesh {} ended while attached", reg.mesh),
                ))
            }
            Ok(w) => w.snapshot,
            Err(e) => break Err(e),
        };
        if oats_shared::shutdown::requested() {
            break Ok(());
        }
        let topics: Vec<(String, serde_json::Value)> = chain_order(&snap)
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        selected = selected.min(topics.len().saturating_sub(1));
        if let Err(e) = terminal.draw(|f| render(f, &snap, &topics, selected)) {
            break Err(Failure::runtime(format!("terminal: {e}")));
        }
        while event::poll(Duration::ZERO).unwrap_or(false) {
            if let Ok(Event::Key(k)) = event::read() {
                if k.kind != KeyEventKind::Press {
                    continue;
                }
                match k.code {
                    KeyCode::Char('q') | KeyCode::Esc => break 'view Ok(()),
                    KeyCode::Up => selected = selected.saturating_sub(1),
                    KeyCode::Down => selected += 1,
                    _ => {}
                }
            }
        }
    };
    ratatui::restore();
    result
}

/// The live view: a head line, the topics (the selected one reversed), the selected topic's
/// latest sample, the services.
fn render(
    f: &mut ratatui::Frame,
    snap: &serde_json::Value,
    topics: &[(String, serde_json::Value)],
    selected: usize,
) {
    use ratatui::layout::{Constraint, Layout};
    use ratatui::widgets::{Block, Paragraph};
    let frames = frames_line(&snap["camera_frame"]);
    let [head, top, camera, detail, bottom] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(topics.len() as u16 + 3),
        Constraint::Length(u16::from(frames.is_some())),
        Constraint::Min(5),
        Constraint::Length(10),
    ])
    .areas(f.area());
    f.render_widget(
        Paragraph::new(format!(
            "mesh {}  mission {}  launcher pid {}  up {} s   (↑↓ topic, q quit)",
            snap["mesh"].as_str().unwrap_or(""),
            snap["mission"].as_str().unwrap_or(""),
            snap["launcher_pid"],
            snap["uptime_s"]
        )),
        head,
    );
    f.render_widget(topics_table(topics, selected), top);
    if let Some(line) = frames {
        f.render_widget(Paragraph::new(line), camera);
    }
    let fields = topics.get(selected).map_or(String::new(), |(name, t)| {
        let latest = serde_json::to_string_pretty(&t["latest"]).unwrap_or_default();
        format!("{name}\n{latest}")
    });
    f.render_widget(
        Paragraph::new(fields).block(Block::bordered().title("latest sample")),
        detail,
    );
    f.render_widget(services_table(snap), bottom);
}

/// The topics' table: rate, latency from the chain's origin, hop latency, drops, tick.
fn topics_table(
    topics: &[(String, serde_json::Value)],
    selected: usize,
) -> ratatui::widgets::Table<'static> {
    use ratatui::layout::Constraint;
    use ratatui::style::{Modifier, Style};
    use ratatui::widgets::{Block, Row, Table};
    let us = |v: &serde_json::Value| format!("{:.1}", v.as_f64().unwrap_or(0.0));
    let rows: Vec<Row> = topics
        .iter()
        .enumerate()
        .map(|(i, (name, t))| {
            let style = if i == selected {
                Style::default().add_modifier(Modifier::REVERSED)
            } else {
                Style::default()
            };
            Row::new(vec![
                name.clone(),
                us(&t["rate_hz"]),
                us(&t["latency_from_origin_us"]["p50"]),
                us(&t["latency_from_origin_us"]["p99"]),
                t["hop_us"]["p50"]
                    .as_f64()
                    .map_or("-".into(), |v| format!("{v:.1}")),
                t["dropped"].to_string(),
                t["latest"]["tick"].to_string(),
            ])
            .style(style)
        })
        .collect();
    let widths = [20, 10, 12, 12, 12, 9, 10].map(Constraint::Length);
    let header = [
        "topic",
        "rate Hz",
        "p50 µs",
        "p99 µs",
        "hop p50 µs",
        "dropped",
        "tick",
    ];
    Table::new(rows, widths)
        .header(Row::new(header).style(Style::default().add_modifier(Modifier::BOLD)))
        .block(Block::bordered().title(
            "topics (latency from the chain's origin; hop: from the topic above, same tick)",
        ))
}

/// The services' table: pid, state, restarts, heartbeat age, rejected samples, misses.
fn services_table(snap: &serde_json::Value) -> ratatui::widgets::Table<'static> {
    use ratatui::layout::Constraint;
    use ratatui::style::{Modifier, Style};
    use ratatui::widgets::{Block, Row, Table};
    let rows: Vec<Row> = snap["services"]
        .as_object()
        .into_iter()
        .flatten()
        .map(|(name, s)| {
            Row::new(vec![
                name.clone(),
                s["pid"].to_string(),
                // A launcher whose log stopped flies on: said where the state is.
                match s["log"].as_str() {
                    Some("stopped") => "log stopped".to_string(),
                    _ => s["state"].as_str().unwrap_or("").to_string(),
                },
                s["restarts"].to_string(),
                format!("{:.0}", s["heartbeat_age_ms"].as_f64().unwrap_or(0.0)),
                s["rejected"].to_string(),
                s["deadline_misses"].to_string(),
            ])
        })
        .collect();
    let widths = [12, 8, 11, 9, 14, 9, 10].map(Constraint::Length);
    let header = [
        "service",
        "pid",
        "state",
        "restarts",
        "heartbeat ms",
        "rejected",
        "misses",
    ];
    Table::new(rows, widths)
        .header(Row::new(header).style(Style::default().add_modifier(Modifier::BOLD)))
        .block(Block::bordered().title("services"))
}

impl crate::Run for ListArgs {
    fn run(self) -> Result<(), Failure> {
        list(self)
    }
}

impl crate::Run for InspectArgs {
    fn run(self) -> Result<(), Failure> {
        inspect(self)
    }
}
