//! The ground link over Zenoh, real processes, TCP (and TLS) on 127.0.0.1 (a port per test,
//! multicast scouting off): a ground station written with the eclipse-zenoh Python package
//! (`tests/peers/ground_client.py`, pinned in `tests/peers/requirements.txt`), `oats ground`,
//! a ground side that leaves and comes back, two vehicles on one network, TLS with
//! user/password, and several targets.

use crate::common;

use crate::common::{summary, Proc};

use std::path::{Path, PathBuf};
use std::time::Duration;

fn scratch(name: &str) -> PathBuf {
    common::scratch("ground-test", name)
}

/// A TCP port free now on 127.0.0.1 (each test its own, so parallel tests never collide).
fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The default mission with the ground link on: `[ground]` lines `ground`, at `speed`
/// (0: lockstep).
fn ground_text(speed: f64, ground: &str) -> common::Mission {
    common::mission()
        .speed(speed)
        .table("ground", &format!("enabled = true\n{ground}"))
}

/// [`ground_text`] in the file `name`.
fn ground_mission(name: &str, speed: f64, ground: &str) -> PathBuf {
    ground_text(speed, ground).write(scratch(name))
}

/// Waits until `oats ground` connected to `port` hears `vehicle` (its services start first).
/// (Not a bare TCP probe: Zenoh's listener would hold a connection that never speaks for its
/// whole open timeout, and the next peers wait behind it.)
fn wait_heard(port: u16, vehicle: &str) {
    common::eventually(
        &format!("{vehicle} heard on {port}"),
        Duration::from_secs(40),
        || {
            let (_, stdout, _) = ground(port, &["watch", "--once", "--json", "--seconds", "1"]);
            let v: serde_json::Value = serde_json::from_str(&stdout).unwrap_or_default();
            v[vehicle]["state"].is_object().then_some(())
        },
    )
}

fn listen_on(port: u16) -> String {
    format!("listen = [\"tcp/127.0.0.1:{port}\"]")
}

/// The link's JSON Schema, as `oats ground schema` prints it, in a file.
fn schema_file() -> PathBuf {
    let (code, stdout, stderr) = common::run(&["ground", "schema"]);
    assert_eq!(code, Some(0), "{stderr}");
    let path = scratch("schema.json");
    std::fs::write(&path, stdout).unwrap();
    path
}

/// The JSON object a peer's stdout ends with, after a clean exit.
fn verdict(p: Proc) -> serde_json::Value {
    let (code, stdout, stderr) = p.finish();
    assert_eq!(code, Some(0), "{stderr}");
    serde_json::from_str(stdout.lines().last().unwrap_or(""))
        .unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

/// Makes the Python peers' environment (on a fresh machine, minutes of pip) before a
/// real-time mission starts, so that the mission is not over before its station runs.
fn peers_ready() {
    common::python::python();
}

/// The Python ground station `tests/peers/ground_client.py` with `args`.
fn client(args: &[&str]) -> Proc {
    Proc::peer("ground_client.py", args)
}

/// Runs `oats ground ARGS` until it ends: (exit code, stdout, stderr).
fn ground(port: u16, args: &[&str]) -> (Option<i32>, String, String) {
    let connect = format!("tcp/127.0.0.1:{port}");
    let mut all = vec!["ground", "--connect", &connect];
    all.extend_from_slice(args);
    common::run(&all)
}

/// A real-time mission of `seconds` with the ground link into `dir`, and the Python station
/// against it for `station_s` with `extra` arguments: the station's verdict, the launcher's
/// exit code and stderr.
fn station_against_mission(
    name: &str,
    dir: &Path,
    seconds: &str,
    station_s: &str,
    extra: &[&str],
) -> (serde_json::Value, Option<i32>, String) {
    let port = free_tcp_port();
    let mission = ground_mission(name, 1.0, &listen_on(port));
    let schema = schema_file();
    peers_ready();
    let launcher = Proc::start(&[
        "start",
        "--quiet",
        "--duration",
        seconds,
        "--out",
        dir.to_str().unwrap(),
        mission.to_str().unwrap(),
    ]);
    let connect = format!("tcp/127.0.0.1:{port}");
    let mut args = vec![
        "--connect",
        &connect,
        "--schema",
        schema.to_str().unwrap(),
        "--duration",
        station_s,
    ];
    args.extend_from_slice(extra);
    let v = verdict(client(&args));
    let (code, _, stderr) = launcher.finish();
    (v, code, stderr)
}

#[test]
fn a_python_ground_station_hears_the_vehicle_and_flies_it_somewhere_else() {
    let dir = scratch("python-run");
    let (v, code, stderr) = station_against_mission(
        "python.toml",
        &dir,
        // The station's 14 s start at the first state it hears, a few seconds in.
        "22",
        "14",
        &[
            "--bad-at",
            "2",
            "--goto",
            "10,5,12",
            "--goto-at",
            "3",
            // A hold for another vehicle, on its key: ours neither answers nor applies it.
            "--other-vehicle",
            "heli9",
        ],
    );
    assert_eq!(code, Some(0), "{stderr}");
    let s = summary(&dir);
    assert_eq!(s["outcome"], "completed", "{s}");
    // Every message read against the published schema.
    assert_eq!(v["invalid_count"], 0, "{v}");
    assert_eq!(v["vehicles"], serde_json::json!(["heli1"]), "{v}");
    for kind in ["state", "target", "planner", "health"] {
        assert!(v["counts"][kind].as_u64().unwrap_or(0) > 5, "{kind}: {v}");
    }
    // The state comes at the configured rate: never faster, and not starved (how close to
    // 10 Hz on a loaded machine is a measurement, not asserted here).
    let rate = v["state_rate_hz"].as_f64().unwrap();
    assert!(
        (2.0..=11.0).contains(&rate),
        "state at {rate} Hz (10 configured): {v}"
    );
    // The malformed commands: each refused with its reason.
    let replies = v["replies"].as_array().unwrap();
    let reason = |id: serde_json::Value| {
        let r = replies
            .iter()
            .find(|r| r["id"] == id)
            .unwrap_or_else(|| panic!("no reply to {id}: {v}"));
        assert_eq!(r["accepted"], false, "{r}");
        r["reason"].as_str().unwrap().to_string()
    };
    assert!(reason(serde_json::Value::Null).starts_with("not JSON"));
    assert!(reason("bad-verb".into()).contains("unknown verb"));
    assert!(reason("inside".into()).contains("max_altitude_m"));
    assert!(reason("far".into()).contains("outside the area"));
    // The goto: accepted, recorded, and flown to.
    let goto = replies
        .iter()
        .find(|r| r["id"] == 42)
        .expect("a reply to the goto");
    assert_eq!(goto["accepted"], true, "{goto}");
    assert!(goto["applies_at_tick"].as_u64().is_some(), "{goto}");
    assert!(
        v["goto_reached_after_s"].as_f64().is_some(),
        "never reached 10,5,12: {v}"
    );
    assert_eq!(s["ground_commands"], 1, "the goto alone: {s}");
    assert!(
        !replies.iter().any(|r| r["id"] == "theirs"),
        "answered another vehicle's command: {v}"
    );
    assert!(
        v["events"]
            .as_array()
            .unwrap()
            .iter()
            .any(|e| e == "command"),
        "{v}"
    );
    eprintln!("telemetry latency (ms): {}", v["latency_ms"]);
}

#[test]
fn oats_ground_lists_the_vehicle_its_state_advances_and_commands_are_answered() {
    let port = free_tcp_port();
    let mission = ground_mission("cli.toml", 1.0, &listen_on(port));
    let dir = scratch("cli-run");
    let launcher = Proc::start(&[
        "start",
        "--quiet",
        "--duration",
        "15",
        "--out",
        dir.to_str().unwrap(),
        mission.to_str().unwrap(),
    ]);
    wait_heard(port, "heli1");
    let snapshot = || {
        let (code, stdout, stderr) =
            ground(port, &["watch", "--once", "--json", "--seconds", "1.5"]);
        assert_eq!(code, Some(0), "{stderr}");
        let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        v["heli1"]["state"]["tick"]
            .as_u64()
            .unwrap_or_else(|| panic!("heli1 not heard: {v}"))
    };
    let first = snapshot();
    let second = snapshot();
    assert!(second > first, "tick {first} then {second}");
    let (code, stdout, stderr) = ground(port, &["hold", "heli1"]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stdout.contains("heli1: accepted hold"), "{stdout}");
    let (code, _, stderr) = ground(port, &["goto", "heli1", "0,0,-5"]);
    assert_eq!(code, Some(1));
    assert!(
        stderr.contains("refused") && stderr.contains("max_altitude_m"),
        "{stderr}"
    );
    let (code, _, stderr) = ground(port, &["resume", "heli1"]);
    assert_eq!(code, Some(0), "{stderr}");
    // A vehicle no one flies: no reply, a clear message.
    let (code, _, stderr) = ground(port, &["hold", "nobody"]);
    assert_eq!(code, Some(1));
    assert!(stderr.contains("no reply from nobody"), "{stderr}");
    let (code, _, _) = launcher.finish();
    assert_eq!(code, Some(0));
    assert_eq!(summary(&dir)["ground_commands"], 2);
    // Bad arguments are usage errors.
    let (code, _, stderr) = ground(port, &["goto", "heli1", "1,2"]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("3 comma-separated numbers"), "{stderr}");
    let (code, _, stderr) = common::run(&["ground", "--connect", "tcp/nowhere", "watch"]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("PROTOCOL/HOST:PORT"), "{stderr}");
}

#[test]
fn a_ground_side_that_leaves_and_comes_back_changes_nothing_onboard() {
    // Lockstep; the mission is held at tick 1000 while a ground station comes and goes, so
    // its length need only reach past the hold (it flew 48,000 ticks, twice, before the hold
    // existed: 52 s of the suite).
    let port = free_tcp_port();
    let plain = common::mission().speed(0.0).write(scratch("plain.toml"));
    let linked = ground_mission("linked.toml", 0.0, &listen_on(port));
    let fly = |mission: &Path, name: &str, with_ground: bool| {
        let dir = scratch(name);
        let args = [
            "start",
            "--quiet",
            "--duration",
            "120",
            "--out",
            dir.to_str().unwrap(),
            mission.to_str().unwrap(),
        ];
        if !with_ground {
            let launcher = Proc::start(&args);
            let (code, _, stderr) = launcher.finish();
            assert_eq!(code, Some(0), "{stderr}");
            return summary(&dir);
        }
        // Held at tick 1000 while the stations come and go (lockstep would not wait for
        // them); the link goes on telling the newest state meanwhile.
        let launcher = common::Proc::held_at(1000, &args);
        // A station that hears the vehicle, is killed, and another that comes back and hears
        // it again.
        wait_heard(port, "heli1");
        let connect = format!("tcp/127.0.0.1:{port}");
        let mut first = Proc::start(&["ground", "--connect", &connect, "watch"]);
        first.wait_for(
            "the first station hearing heli1",
            Duration::from_secs(30),
            |l| l.starts_with("heli1"),
        );
        first.signal(libc::SIGKILL);
        drop(first);
        let (code, stdout, stderr) = ground(port, &["watch", "--once", "--json", "--seconds", "1"]);
        assert_eq!(code, Some(0), "{stderr}");
        let back: serde_json::Value = serde_json::from_str(&stdout).unwrap_or_default();
        assert!(
            back["heli1"]["state"]["tick"].as_u64() >= Some(999),
            "the returning station did not hear the held vehicle: {stdout}"
        );
        launcher.release();
        let (status, _, stderr) = launcher.wait(Duration::from_secs(120));
        assert_eq!(status.code(), Some(0), "{stderr}");
        summary(&dir)
    };
    let without = fly(&plain, "plain-run", false);
    let with = fly(&linked, "linked-run", true);
    assert_eq!(without["outcome"], "completed");
    assert_eq!(with["outcome"], "completed");
    assert_eq!(with["ticks"], without["ticks"]);
    assert_eq!(
        with["digest"], without["digest"],
        "the link changed the flight"
    );
    assert_eq!(with["restarts"]["ground-link"], 0, "{}", with["restarts"]);
    eprintln!(
        "ticks/s without the link {}, with it {} (one run each; see `oats bench` for figures)",
        without["ticks_per_s"], with["ticks_per_s"]
    );
}

#[test]
fn two_vehicles_on_one_network_answer_only_their_own_commands() {
    // heli2 joins through heli1; the ground station, connected to heli1 only, learns heli2's
    // own locator by Zenoh's gossip (peers do not relay for each other).
    let (port, port2) = (free_tcp_port(), free_tcp_port());
    let one = ground_mission("heli1.toml", 1.0, &listen_on(port));
    let two = ground_mission(
        "heli2.toml",
        1.0,
        &format!(
            "vehicle = \"heli2\"\n{}\nconnect = [\"tcp/127.0.0.1:{port}\"]",
            listen_on(port2)
        ),
    );
    let (dir1, dir2) = (scratch("heli1-run"), scratch("heli2-run"));
    let start = |m: &Path, d: &Path| {
        Proc::start(&[
            "start",
            "--quiet",
            "--duration",
            "12",
            "--out",
            d.to_str().unwrap(),
            m.to_str().unwrap(),
        ])
    };
    let first = start(&one, &dir1);
    wait_heard(port, "heli1");
    let second = start(&two, &dir2);
    wait_heard(port, "heli2");
    // Gossip: a ground station connected to heli1 alone learns heli2's locator through it,
    // and hears both.
    common::eventually(
        "both vehicles heard through heli1's locator",
        Duration::from_secs(20),
        || {
            let (_, stdout, _) = ground(port, &["watch", "--once", "--json", "--seconds", "1.5"]);
            let v: serde_json::Value = serde_json::from_str(&stdout).unwrap_or_default();
            (v["heli1"]["state"].is_object() && v["heli2"]["state"].is_object()).then_some(())
        },
    );
    let (code, stdout, stderr) = ground(port, &["hold", "heli2"]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stdout.contains("heli2: accepted hold"), "{stdout}");
    let (code, _, stderr) = ground(port, &["abort", "heli1"]);
    assert_eq!(code, Some(0), "{stderr}");
    let (c1, _, e1) = first.finish();
    let (c2, _, e2) = second.finish();
    assert_eq!((c1, c2), (Some(0), Some(0)), "{e1}\n{e2}");
    // Each took its own command only.
    assert_eq!(summary(&dir1)["ground_commands"], 1);
    assert_eq!(summary(&dir2)["ground_commands"], 1);
}

#[test]
fn wildcard_keys_a_huge_command_duplicate_keys_and_a_flood_are_refused_or_counted() {
    let dir = scratch("hostile-run");
    let (v, code, stderr) = station_against_mission(
        "hostile.toml",
        &dir,
        "20",
        "12",
        &["--hostile-at", "2", "--flood-s", "4"],
    );
    assert_eq!(code, Some(0), "{stderr}");
    let s = summary(&dir);
    // Nothing the hostile station sent was applied: the wildcard holds, the duplicate-key
    // "goto", the flood of unknown verbs.
    assert_eq!(s["ground_commands"], 0, "{s}");
    let replies = v["replies"].as_array().unwrap();
    assert!(
        replies.iter().all(|r| r["id"] != "wild"),
        "a command on a wildcard key was answered: {v}"
    );
    let reply = |id: &str| {
        replies
            .iter()
            .find(|r| r["id"] == id)
            .unwrap_or_else(|| panic!("no reply to {id}"))
    };
    assert_eq!(reply("dup")["accepted"], false);
    assert!(reply("dup")["reason"]
        .as_str()
        .unwrap()
        .contains("appears twice"));
    let big = replies
        .iter()
        .find(|r| {
            r["reason"]
                .as_str()
                .is_some_and(|t| t.contains("bytes: at most 4096"))
        })
        .unwrap_or_else(|| panic!("no reply to the 100 KB command: {v}"));
    assert_eq!(big["accepted"], false, "{big}");
    // The flood: mostly dropped, and said so; the telemetry kept its rate.
    let sent = v["flood"]["sent"].as_u64().unwrap();
    let answered = replies
        .iter()
        .filter(|r| r["id"].as_str().is_some_and(|id| id.starts_with('f')))
        .count() as u64;
    assert!(
        sent > 1000 && answered * 10 < sent,
        "{sent} sent, {answered} answered"
    );
    assert!(
        v["events"]
            .as_array()
            .unwrap()
            .iter()
            .any(|e| e == "commands_dropped"),
        "{v}"
    );
    let rate = v["flood"]["state_rate_hz"]
        .as_f64()
        .expect("a flood window");
    assert!(rate >= 8.0, "state at {rate} Hz during the flood: {v}");
    println!("flood: {}", v["flood"]);
}

#[test]
fn a_replaced_ground_link_says_it_restarts_and_only_the_real_end_is_announced() {
    // The link is stopped (SIGSTOP) while a station listens: the supervisor replaces it, and
    // the old one, woken to end, must not tell the ground the mission is over.
    let port = free_tcp_port();
    let mission = ground_mission("replaced.toml", 1.0, &listen_on(port));
    let schema = schema_file();
    peers_ready();
    let dir = scratch("replaced-run");
    let launcher = Proc::start(&[
        "start",
        "--quiet",
        "--duration",
        "14",
        "--out",
        dir.to_str().unwrap(),
        mission.to_str().unwrap(),
    ]);
    let connect = format!("tcp/127.0.0.1:{port}");
    // The station listens until the end is announced (the real one, it is asserted).
    let mut station = client(&[
        "--connect",
        &connect,
        "--schema",
        schema.to_str().unwrap(),
        "--duration",
        "60",
        "--until-end",
    ]);
    station.wait_for(
        "the station hearing the vehicle",
        Duration::from_secs(60),
        |l| l.contains("heard"),
    );
    let link = common::services(launcher.pid())
        .into_iter()
        .find(|(name, _)| name == "ground-link")
        .expect("a ground-link process")
        .1;
    // SAFETY: the PID of the launcher's child, alive (the station hears it).
    unsafe { libc::kill(link, libc::SIGSTOP) };
    let (code, _, stderr) = launcher.finish();
    assert_eq!(code, Some(0), "{stderr}");
    let s = summary(&dir);
    assert_eq!(s["restarts"]["ground-link"], 1, "{}", s["restarts"]);
    let v = verdict(station);
    let events: Vec<&str> = v["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|e| e.as_str())
        .collect();
    let restart = events.iter().position(|e| *e == "restart");
    let ends: Vec<usize> = (0..events.len()).filter(|i| events[*i] == "end").collect();
    assert!(
        restart.is_some(),
        "the replaced link said nothing: {events:?}"
    );
    assert_eq!(ends.len(), 1, "one end, the mission's: {events:?}");
    assert!(restart < Some(ends[0]), "{events:?}");
}

/// A test CA, and a certificate it signed for 127.0.0.1: (ca.pem, cert.pem, key.pem) in `dir`.
fn test_pki(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    use rcgen::{BasicConstraints, CertificateParams, DnType, IsCa, KeyPair, SanType};
    let mut ca_params = CertificateParams::new(Vec::<String>::new()).unwrap();
    ca_params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca_params
        .distinguished_name
        .push(DnType::CommonName, "oats test CA");
    let ca_key = KeyPair::generate().unwrap();
    let ca = ca_params.self_signed(&ca_key).unwrap();
    let mut params = CertificateParams::new(vec!["localhost".to_string()]).unwrap();
    params
        .subject_alt_names
        .push(SanType::IpAddress(std::net::Ipv4Addr::LOCALHOST.into()));
    params.distinguished_name.push(DnType::CommonName, "heli1");
    let key = KeyPair::generate().unwrap();
    let cert = params.signed_by(&key, &ca, &ca_key).unwrap();
    let files = (
        dir.join("ca.pem"),
        dir.join("cert.pem"),
        dir.join("key.pem"),
    );
    std::fs::write(&files.0, ca.pem()).unwrap();
    std::fs::write(&files.1, cert.pem()).unwrap();
    std::fs::write(&files.2, key.serialize_pem()).unwrap();
    files
}

/// A Zenoh configuration file `name` in `dir`: TLS trusting `ca` (listening with `listen`'s
/// certificate and key, if given) and user/password `user` against the `dictionary`.
fn zenoh_file(
    dir: &Path,
    name: &str,
    ca: Option<&Path>,
    listen: Option<(&Path, &Path)>,
    user: (&str, &str),
    dictionary: &Path,
) -> PathBuf {
    let mut tls = serde_json::Map::new();
    if let Some(ca) = ca {
        tls.insert("root_ca_certificate".into(), ca.to_str().unwrap().into());
    }
    if let Some((cert, key)) = listen {
        tls.insert("listen_certificate".into(), cert.to_str().unwrap().into());
        tls.insert("listen_private_key".into(), key.to_str().unwrap().into());
    }
    let config = serde_json::json!({
        "transport": {
            "link": { "tls": tls },
            "auth": { "usrpwd": {
                "user": user.0,
                "password": user.1,
                "dictionary_file": dictionary.to_str().unwrap(),
            } },
        },
    });
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_string_pretty(&config).unwrap()).unwrap();
    path
}

#[test]
fn over_tls_with_a_password_only_a_station_with_the_ca_and_its_password_hears_the_vehicle() {
    let work = scratch("tls");
    std::fs::create_dir_all(&work).unwrap();
    let (ca, cert, key) = test_pki(&work);
    let dictionary = work.join("credentials.txt");
    std::fs::write(&dictionary, "heli1:heli1-secret\nground:ground-secret\n").unwrap();
    let onboard = zenoh_file(
        &work,
        "onboard.json5",
        Some(&ca),
        Some((&cert, &key)),
        ("heli1", "heli1-secret"),
        &dictionary,
    );
    let ground_side = |name: &str, ca: Option<&Path>, password: &str| {
        zenoh_file(&work, name, ca, None, ("ground", password), &dictionary)
    };
    let good = ground_side("ground.json5", Some(&ca), "ground-secret");
    let wrong_password = ground_side("wrong-password.json5", Some(&ca), "guess");
    let unknown_ca = ground_side("no-ca.json5", None, "ground-secret");

    let port = free_tcp_port();
    let tls = format!("tls/127.0.0.1:{port}");
    let mission = ground_text(0.0, &format!("listen = [\"{tls}\"]"))
        .add(
            "ground",
            "zenoh_config",
            &format!("{:?}", onboard.to_str().unwrap()),
        )
        .write(work.join("tls.toml"));
    let dir = work.join("run");
    // Held while the stations try (the link goes on telling the newest state).
    let launcher = Proc::held_at(
        400,
        &[
            "start",
            "--quiet",
            "--duration",
            "30",
            "--out",
            dir.to_str().unwrap(),
            mission.to_str().unwrap(),
        ],
    );
    // The eclipse-zenoh station, over TLS with its password: it hears the vehicle and every
    // message meets the schema.
    let schema = schema_file();
    let v = verdict(client(&[
        "--connect",
        &tls,
        "--zenoh-config",
        good.to_str().unwrap(),
        "--schema",
        schema.to_str().unwrap(),
        "--duration",
        "2",
    ]));
    assert_eq!(v["vehicles"], serde_json::json!(["heli1"]), "{v}");
    assert!(v["counts"]["state"].as_u64().unwrap_or(0) > 0, "{v}");
    assert_eq!(v["invalid_count"], 0, "{v}");
    // `oats ground` with the same file commands it.
    let (code, stdout, stderr) = common::run(&[
        "ground",
        "--connect",
        &tls,
        "--zenoh-config",
        good.to_str().unwrap(),
        "hold",
        "heli1",
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stdout.contains("heli1: accepted hold"), "{stdout}");
    // Without TLS, with a wrong password, or not trusting the vehicle's CA: nothing heard.
    let plain = format!("tcp/127.0.0.1:{port}");
    for (what, connect, file) in [
        ("plain TCP", &plain, None),
        ("a wrong password", &tls, Some(&wrong_password)),
        ("no trust in the CA", &tls, Some(&unknown_ca)),
    ] {
        let mut args = vec!["ground", "--connect", connect];
        if let Some(f) = file {
            args.extend(["--zenoh-config", f.to_str().unwrap()]);
        }
        args.extend(["watch", "--once", "--json", "--seconds", "3"]);
        // Each lacks what the station that heard it had (TLS, the password, the CA); the watch
        // itself ran (exit 0, a snapshot) and heard no one.
        let (code, stdout, stderr) = common::run(&args);
        assert_eq!(code, Some(0), "{what}: {stderr}");
        let heard: serde_json::Value =
            serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{what}: {e}: {stdout}"));
        assert_eq!(heard, serde_json::json!({}), "{what}: heard: {stderr}");
    }
    launcher.release();
    let (status, _, stderr) = launcher.wait(Duration::from_secs(120));
    assert_eq!(status.code(), Some(0), "{stderr}");
    assert_eq!(summary(&dir)["ground_commands"], 1, "the hold alone");
}

/// The default mission in lockstep with two targets (the car, and a figure of eight far off in
/// the open), held at tick 400 while `oats ground` tells it to follow the second, with
/// `fault` (`OATS_FAULT_KILL`): its summary and the launcher's stderr.
fn two_targets_told_to_follow_the_second(name: &str, fault: &str) -> (serde_json::Value, String) {
    let port = free_tcp_port();
    let mission = ground_text(0.0, &listen_on(port))
        .replace("[target]\n", "[[target]]\n")
        .replace(
            "\n[ground]\n",
            "\n[[target]]\nbehaviour = \"figure8\"\nstart = [36.0, 26.0]\nspeed_mps = 0.5\n\n[ground]\n",
        )
        .write(scratch(&format!("{name}.toml")));
    let dir = scratch(&format!("{name}-run"));
    let launcher = Proc::held_at_with(
        400,
        &[
            "start",
            "--quiet",
            "--out",
            dir.to_str().unwrap(),
            mission.to_str().unwrap(),
        ],
        &[("OATS_FAULT_KILL", fault)],
    );
    wait_heard(port, "heli1");
    let (code, stdout, stderr) = ground(port, &["track", "heli1", "35,25"]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stdout.contains("accepted track"), "{stdout}");
    launcher.release();
    let (status, _, stderr) = launcher.wait(Duration::from_secs(120));
    assert_eq!(status.code(), Some(0), "{stderr}");
    (summary(&dir), stderr)
}

#[test]
fn track_follows_the_target_nearest_to_a_ground_point_and_a_killed_tracker_keeps_following_it() {
    let (unkilled, stderr) = two_targets_told_to_follow_the_second("two-unkilled", "");
    assert!(stderr.contains("following target 2"), "{stderr}");
    let p = unkilled["final_position"].as_array().unwrap();
    let (x, y) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
    let off = ((x - 36.0).powi(2) + (y - 26.0).powi(2)).sqrt();
    assert!(
        off < 15.0,
        "ended at ({x:.1}, {y:.1}), {off:.1} m from the second target: {unkilled}"
    );
    // The tracker SIGKILLed once it follows the second target: it comes back (its journal
    // holds the command) following the same one, both targets where they were.
    let (killed, stderr) =
        two_targets_told_to_follow_the_second("two-killed", "tracker@1500:after");
    assert!(stderr.contains("fault injection: SIGKILL"), "{stderr}");
    assert_eq!(killed["restarts"]["tracker"], 1, "{}", killed["restarts"]);
    assert_eq!(killed["outcome"], "completed");
    assert_eq!(
        killed["digest"], unkilled["digest"],
        "the restart changed the flight"
    );
}
