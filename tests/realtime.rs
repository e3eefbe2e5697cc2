//! Real-time scheduling of the chain: SCHED_FIFO as a mission option (and its refusal), and
//! polling ahead of a periodic input, on real processes at `--speed`.

use crate::common;

use crate::common::{run, services, summary, Proc};
use std::path::PathBuf;
use std::time::{Duration, Instant};

const CHAIN: [&str; 5] = ["plant", "tracker", "predictor", "planner", "afcs-bridge"];

fn scratch(name: &str) -> PathBuf {
    common::scratch("realtime-test", name)
}

/// The default mission, `seconds` simulated seconds, with `timing` lines added.
fn mission(name: &str, seconds: u32, timing: &str) -> String {
    let mut m = common::mission().duration(seconds.into());
    for line in timing.lines() {
        let (key, value) = line
            .split_once(" = ")
            .expect("timing lines are key = value");
        m = m.put("timing", key, value);
    }
    m.write(scratch(&format!("{name}.toml")))
        .to_string_lossy()
        .into_owned()
}

/// (policy, real-time priority) of a thread or process, from its `stat` (fields 41 and 40).
fn policy(stat_path: &str) -> Option<(u32, u32)> {
    let stat = std::fs::read_to_string(stat_path).ok()?;
    let after = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = after.split(' ').collect();
    // Counted from field 3 (state): rt_priority is field 40, policy 41.
    Some((f.get(38)?.parse().ok()?, f.get(37)?.parse().ok()?))
}

#[test]
fn fifo_runs_the_chain_under_sched_fifo_and_nothing_else() {
    let dir = scratch("fifo");
    let m = mission("fifo", 8, "scheduler = \"fifo\"\nfifo_priority = 40");
    let d = dir.to_string_lossy().into_owned();
    let mut launcher = Proc::start(&["start", &m, "--speed", "2", "--out", &d]);
    let until = Instant::now() + Duration::from_secs(20);
    let chain = loop {
        let s = services(launcher.pid());
        if s.len() == CHAIN.len() {
            break s;
        }
        assert!(Instant::now() < until, "the services did not start: {s:?}");
        std::thread::sleep(Duration::from_millis(50));
    };
    launcher.wait_for("a progress line", Duration::from_secs(20), |l| {
        l.contains("tick")
    });
    for (name, pid) in &chain {
        assert_eq!(
            policy(&format!("/proc/{pid}/stat")),
            Some((libc::SCHED_FIFO as u32, 40)),
            "{name}"
        );
        // Its other threads (the signal thread, the predictor's training) start under the
        // default policy: nothing but the loop runs ahead of the machine.
        for t in std::fs::read_dir(format!("/proc/{pid}/task"))
            .unwrap()
            .flatten()
        {
            let tid = t.file_name().to_string_lossy().into_owned();
            if tid == pid.to_string() {
                continue;
            }
            if let Some(p) = policy(&format!("/proc/{pid}/task/{tid}/stat")) {
                assert_eq!(p, (libc::SCHED_OTHER as u32, 0), "{name} thread {tid}");
            }
        }
    }
    assert_eq!(
        policy(&format!("/proc/{}/stat", launcher.pid())),
        Some((libc::SCHED_OTHER as u32, 0)),
        "the launcher keeps the default policy"
    );
    let (status, _, stderr) = launcher.wait(Duration::from_secs(60));
    assert!(status.success(), "{stderr}");
    assert!(
        stderr.contains("the chain runs under SCHED_FIFO at priority 40"),
        "{stderr}"
    );
    assert_eq!(summary(&dir)["ticks"], 160);
}

#[test]
fn fifo_refused_exits_3_before_anything_starts_and_says_what_would_allow_it() {
    let dir = scratch("refused");
    let m = mission("refused", 2, "scheduler = \"fifo\"\nfifo_priority = 30");
    let mut cmd = common::oats();
    cmd.args(["start", &m, "--speed", "1", "--out", &dir.to_string_lossy()]);
    // SAFETY: runs between fork and exec; prctl and setrlimit are async-signal-safe. Without
    // CAP_SYS_NICE in the bounding set (and no real-time rlimit) not even root may use
    // SCHED_FIFO, as for an ordinary user.
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(|| {
            const CAP_SYS_NICE: libc::c_ulong = 23;
            libc::prctl(libc::PR_CAPBSET_DROP, CAP_SYS_NICE, 0, 0, 0);
            let none = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            libc::setrlimit(libc::RLIMIT_RTPRIO, &none);
            Ok(())
        });
    }
    let out = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    for needle in [
        "timing.scheduler = \"fifo\"",
        "SCHED_FIFO at priority 30 refused",
        "CAP_SYS_NICE",
        "ulimit -r 30",
    ] {
        assert!(stderr.contains(needle), "{needle:?} in {stderr}");
    }
    assert!(!dir.exists(), "nothing was started, no run folder made");
}

#[test]
fn fifo_in_lockstep_says_it_applies_in_real_time_only() {
    let dir = scratch("lockstep");
    let m = mission("lockstep", 2, "scheduler = \"fifo\"");
    let (code, _, stderr) = run(&["start", &m, "--quiet", "--out", &dir.to_string_lossy()]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains("applies in real time only"), "{stderr}");
}

#[test]
fn polling_ahead_finds_the_inputs_in_their_windows_and_stays_cheap() {
    let dir = scratch("poll");
    let m = mission("poll", 6, "poll_ahead_us = 200");
    let (code, _, stderr) = run(&[
        "start",
        &m,
        "--speed",
        "1",
        "--quiet",
        "--out",
        &dir.to_string_lossy(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    let s = summary(&dir);
    assert_eq!(s["ticks"], 120);
    for name in ["tracker", "predictor", "planner", "afcs-bridge"] {
        let windows = s["poll_windows"][name].as_u64().unwrap();
        let hits = s["poll_hits"][name].as_u64().unwrap();
        // Windows are opened for the ticks that are due, at most one a tick, and inputs are
        // found in them. (How many ticks come inside a window rather than before it opens is
        // the machine's timing, not a behaviour: measured with `oats bench mission`, not
        // asserted. On this VM it varies from run to run between 10 and 50 of 120.)
        assert!((1..=130).contains(&windows), "{name}: {windows} windows");
        assert!(
            (1..=windows).contains(&hits),
            "{name}: {hits} of {windows} windows hit"
        );
    }
    // The plant is driven by its timer, not by an input: it never polls. Its timer keeps the
    // period (a WaitSet's would round each wait up to a whole millisecond).
    assert_eq!(s["poll_windows"]["plant"], 0);
    // Paced by the clock: the typical tick is the 50-ms period, not faster, and not a
    // multiple of it (a plant timer that slipped to 100 ms). How close to 50 ms on a loaded
    // machine is a measurement (`oats bench mission`), not asserted.
    let p50 = s["tick_interval"]["p50_us"].as_f64().unwrap();
    assert!(
        (45_000.0..=75_000.0).contains(&p50),
        "tick interval p50 {p50} µs: not the 50-ms tick"
    );
    let wall = s["wall_s"].as_f64().unwrap();
    assert!(wall >= 5.9, "120 ticks of 50 ms flown in {wall} s");
    for name in CHAIN {
        let pct = s["core_percent"][name].as_f64().unwrap();
        assert!(pct > 0.0, "{name}: {pct} % of a core: it did not run");
    }
}
