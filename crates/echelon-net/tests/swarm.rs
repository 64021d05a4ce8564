//! The networked swarm end to end: one `echelon-agent` process per UAV and an
//! observer, over zenoh on loopback, inside a network namespace of their own (`unshare -rn`)
//! where the machine allows it. Crashes are real kills, comm losses real stops.

use std::path::Path;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use echelon::builtin::builtin;
use echelon::mission::Saying;
use echelon::{Mission, Scenario};
use echelon_net::launch::{Mode, Options, Summary, swarm};
use echelon_net::roster::Sender;
use echelon_net::rundir::{SwarmConfig, Topology};
use echelon_net::transport::{Link, peer_config};
use echelon_net::wire::{CLOCK, Relayed, State, Tick};

const LEASE: Duration = Duration::from_millis(500);

/// Runs `body` in a fresh network namespace with only a loopback (by running this same test
/// again under `unshare -rn`), or on the machine's loopback where namespaces are not allowed.
fn isolated(test: &str, body: impl FnOnce()) {
    if std::env::var_os("ECHELON_NETNS").is_some() {
        loopback_up().expect("bringing the namespace's loopback up");
        return body();
    }
    let allowed = Command::new("unshare")
        .args(["-rn", "true"])
        .status()
        .is_ok_and(|s| s.success());
    if !allowed {
        eprintln!("{test}: no network namespace here (unshare -rn); on the machine's loopback");
        return body();
    }
    let out = Command::new("unshare")
        .arg("-rn")
        .arg(std::env::current_exe().unwrap())
        .args(["--exact", test, "--nocapture", "--test-threads", "1"])
        .env("ECHELON_NETNS", "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{test} in its network namespace");
    assert!(
        stdout.contains("1 passed"),
        "{test} did not run in its namespace"
    );
}

/// `ip link set lo up`, by ioctl (the namespace has nothing else, and `ip` may be missing).
fn loopback_up() -> std::io::Result<()> {
    // SAFETY: a socket for the ioctls, a zeroed request naming "lo", closed at the end.
    unsafe {
        let fd = libc::socket(libc::AF_INET, libc::SOCK_DGRAM, 0);
        if fd < 0 {
            return Err(std::io::Error::last_os_error());
        }
        let mut request: libc::ifreq = std::mem::zeroed();
        for (d, s) in request.ifr_name.iter_mut().zip(b"lo\0") {
            *d = *s as libc::c_char;
        }
        let mut result = libc::ioctl(fd, libc::SIOCGIFFLAGS as _, &mut request);
        if result >= 0 {
            request.ifr_ifru.ifru_flags |= (libc::IFF_UP | libc::IFF_RUNNING) as libc::c_short;
            result = libc::ioctl(fd, libc::SIOCSIFFLAGS as _, &request);
        }
        let error = std::io::Error::last_os_error();
        libc::close(fd);
        if result < 0 { Err(error) } else { Ok(()) }
    }
}

fn fly(scenario: Scenario, out: &Path) -> Summary {
    fly_in(Mode::LockStep, scenario, out).unwrap()
}

fn fly_in(mode: Mode, scenario: Scenario, out: &Path) -> anyhow::Result<Summary> {
    swarm(Options {
        scenario,
        out: out.to_path_buf(),
        mode,
        agent: env!("CARGO_BIN_EXE_echelon-agent").into(),
        lease: LEASE,
        topology: Topology::default(),
        stop: Arc::new(AtomicBool::new(false)),
    })
}

/// The built-in `name` with `coordination = "distributed"` added under `[params]`.
fn distributed(name: &str) -> Scenario {
    let base = builtin(name).unwrap().unwrap();
    let text = format!(
        "{}\n[params]\ncoordination = \"distributed\"\n",
        base.source
    );
    let s = Scenario::from_toml_str(&text, &format!("{name}-distributed.toml")).unwrap();
    assert_eq!(s.params.coordination, echelon::Coordination::Distributed);
    s
}

/// The simulator's trajectory.csv, events.csv and metrics (without the timings) for `s`.
fn simulated(s: &Scenario) -> (Vec<u8>, Vec<u8>, serde_json::Value) {
    let run = Mission::new(s.clone()).unwrap().run();
    let (mut trajectory, mut events, mut metrics) = (Vec::new(), Vec::new(), Vec::new());
    echelon::output::write_trajectory(&run, &mut trajectory).unwrap();
    echelon::output::write_events(&run, &mut events).unwrap();
    echelon::output::write_metrics(&run, &mut metrics).unwrap();
    (trajectory, events, untimed(&metrics))
}

fn untimed(metrics: &[u8]) -> serde_json::Value {
    let mut m: serde_json::Value = serde_json::from_slice(metrics).unwrap();
    let o = m.as_object_mut().unwrap();
    o.remove("wall_time_s");
    o.remove("planning_time_s");
    m
}

/// The run's metrics (timings out), once they say it arrived without a collision.
fn arrived(dir: &Path) -> serde_json::Value {
    let metrics = untimed(&std::fs::read(dir.join("metrics.json")).unwrap());
    assert_eq!(
        (&metrics["success"], &metrics["collisions"]),
        (&true.into(), &0.into()),
        "{metrics}"
    );
    metrics
}

/// The observer's files are the simulator's, byte for byte (the metrics but for the timings).
fn assert_simulators_files(dir: &Path, s: &Scenario) {
    let (trajectory, events, metrics) = simulated(s);
    let read = |f: &str| std::fs::read(dir.join(f)).unwrap();
    assert!(
        read("trajectory.csv") == trajectory,
        "trajectory.csv differs"
    );
    assert_eq!(
        String::from_utf8(read("events.csv")).unwrap(),
        String::from_utf8(events).unwrap()
    );
    assert_eq!(untimed(&read("metrics.json")), metrics);
}

#[test]
fn six_processes_fly_paper_6uav_3down_in_lock_step_with_three_real_kills() {
    isolated(
        "six_processes_fly_paper_6uav_3down_in_lock_step_with_three_real_kills",
        || {
            let s = builtin("field-6uav-3down").unwrap().unwrap();
            let dir = tempfile::tempdir().unwrap();
            let summary = fly(s.clone(), dir.path());
            assert_simulators_files(dir.path(), &s);
            let metrics = arrived(dir.path());
            assert!(
                metrics["faults"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .all(|f| f["recovered"].is_u64())
            );
            // Three real kills: each process's token went within a few leases of its kill,
            // and only the three survivors lived to write their stats.
            let killed: Vec<(u64, u32, &str)> = summary
                .faults
                .iter()
                .map(|f| (f.iteration, f.uav, f.kind))
                .collect();
            assert_eq!(
                killed,
                [(180, 1, "crash"), (220, 3, "crash"), (260, 5, "crash")]
            );
            for f in &summary.faults {
                let ms = f
                    .token_gone_after_ms
                    .expect("the killed process's token went");
                assert!(ms < 3.0 * LEASE.as_millis() as f64, "{f:?}");
            }
            for uav in 0..6 {
                let stats = dir.path().join(format!("stats/{uav}.json"));
                assert_eq!(stats.exists(), uav % 2 == 0, "{}", stats.display());
            }
            assert_eq!(summary.member_stats, 3);
            assert!(summary.lost_without_fault.is_empty());
            assert_eq!(summary.missing, 0);
            let r = &summary.rejected;
            assert_eq!(
                (
                    r.malformed,
                    r.unsigned,
                    r.unknown_key,
                    r.bad_signature,
                    r.replayed
                ),
                (0, 0, 0, 0, 0)
            );
            // In lock-step every member heard the same: their estimates never parted.
            assert_eq!(summary.max_leader_spread, Some(0.0));
            assert!(summary.age_samples > 0 && summary.age_p99_ms.is_some());
            let consensus = std::fs::read_to_string(dir.path().join("consensus.csv")).unwrap();
            let rows = consensus.lines().count() as u64 - 1;
            assert!(
                rows >= 400 && rows <= summary.ticks,
                "{rows} rows of consensus.csv"
            );
        },
    );
}

#[test]
fn six_processes_fly_the_distributed_coordination_in_lock_step_with_three_real_kills() {
    isolated(
        "six_processes_fly_the_distributed_coordination_in_lock_step_with_three_real_kills",
        || {
            // Each member's process flies only itself: it keeps its own estimates (virtual
            // leader, E, who is lost) from what the others said with the states the ticks
            // carry, and steps its own member alone. The observer still keeps everyone's. The
            // files are the simulator's distributed mode's.
            let s = distributed("field-6uav-3down");
            let dir = tempfile::tempdir().unwrap();
            let summary = fly(s.clone(), dir.path());
            assert_simulators_files(dir.path(), &s);
            let metrics = arrived(dir.path());
            assert!(metrics["agreement"].is_object(), "{metrics}");
            let killed: Vec<u32> = summary.faults.iter().map(|f| f.uav).collect();
            assert_eq!(killed, [1, 3, 5]);
            assert!(
                summary
                    .faults
                    .iter()
                    .all(|f| f.token_gone_after_ms.is_some())
            );
            assert_eq!((summary.member_stats, summary.missing), (3, 0));
            assert_eq!(summary.flying_only_themselves, 3);
            assert_eq!(summary.unfit_sayings, 0);
            assert!(summary.lost_without_fault.is_empty());
            // In lock-step what each member says is what the observer's replica of it holds,
            // and every member's own mission ends where the record does.
            assert_eq!(summary.observer_replica_apart, 0);
            let end = metrics["phases"]["gathering"]["iterations"]
                .as_u64()
                .unwrap()
                + metrics["phases"]["flight"]["iterations"].as_u64().unwrap();
            assert_eq!(summary.members_ended, Some((end, end)), "{metrics}");
            // Each survivor re-formed on its own, to the observer's slots at its iterations.
            assert!(
                summary.formed_otherwise.is_empty(),
                "{:?}",
                summary.formed_otherwise
            );
        },
    );
}

#[test]
fn six_processes_on_their_own_clocks_hear_each_other_directly_and_arrive_through_real_kills() {
    isolated(
        "six_processes_on_their_own_clocks_hear_each_other_directly_and_arrive_through_real_kills",
        || {
            // No relay: each member's process steps at its own clock's times with the states
            // that reached it directly by then; the ticks carry none (they pace the observer
            // and the kills). A rogue forges, replays and garbles meanwhile, and with no clock
            // in between the members check every state themselves.
            let s = distributed("field-6uav-3down");
            let dir = tempfile::tempdir().unwrap();
            let stop = Arc::new(AtomicBool::new(false));
            let attacker = rogue(dir.path().to_path_buf(), stop.clone());
            let mode = Mode::OwnClocks { rate_hz: 20.0 };
            let summary = fly_in(mode, s.clone(), dir.path()).unwrap();
            stop.store(true, Ordering::Relaxed);
            assert!(attacker.join().unwrap() > 100);
            assert_eq!(summary.mode, "own-clocks");
            arrived(dir.path());
            let killed: Vec<u32> = summary.faults.iter().map(|f| f.uav).collect();
            assert_eq!(killed, [1, 3, 5]);
            assert_eq!(summary.member_stats, 3);
            assert_eq!(
                (summary.on_own_clocks, summary.flying_only_themselves),
                (3, 3)
            );
            // Each survivor stepped with the others' states heard directly: about one from
            // each of the others a step (five before the first kill, two after the last).
            let stats: Vec<echelon_net::rundir::MemberStats> = [0, 2, 4]
                .iter()
                .map(|u| {
                    let path = dir.path().join(format!("stats/{u}.json"));
                    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
                })
                .collect();
            for m in &stats {
                let r = &m.received;
                assert!(
                    [
                        r.bad_signature,
                        r.unknown_key,
                        r.unsigned,
                        r.malformed,
                        r.replayed
                    ]
                    .iter()
                    .all(|&k| k > 0),
                    "member {}: {r:?}",
                    m.uav
                );
                let heard = m.ages.count();
                assert!(
                    heard > 2 * m.steps && heard <= 5 * m.steps,
                    "member {}: {heard} states in {} steps",
                    m.uav,
                    m.steps
                );
            }
            // The survivors detect each kill from the silence and re-form, as the simulator's
            // members do: a kill strikes after the member's state of the step before left, so
            // they hear it a step longer than the simulator's radio lets them.
            let kinds = |events: &str, kind: &str| -> Vec<i64> {
                (events.lines())
                    .filter(|l| l.split(',').nth(1) == Some(kind))
                    .map(|l| l.split(',').next().unwrap().parse().unwrap())
                    .collect()
            };
            let events = std::fs::read_to_string(dir.path().join("events.csv")).unwrap();
            let (_, simulated_events, _) = simulated(&s);
            let simulated_events = String::from_utf8(simulated_events).unwrap();
            let (ours, theirs) = (
                kinds(&events, "detected"),
                kinds(&simulated_events, "detected"),
            );
            assert_eq!(ours.len(), 3, "{events}");
            assert!(
                ours.iter().zip(&theirs).all(|(a, b)| (a - b).abs() <= 2),
                "detected at {ours:?}, the simulator at {theirs:?}"
            );
        },
    );
}

#[test]
fn own_clocks_are_refused_to_the_centralised_coordination() {
    let s = builtin("field-6uav-3down").unwrap().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let e = fly_in(Mode::OwnClocks { rate_hz: 20.0 }, s, dir.path()).unwrap_err();
    let e = e.to_string();
    assert!(
        e.contains("params.coordination") && e.contains("distributed"),
        "{e}"
    );
}

#[test]
fn three_processes_fly_distributed_lt_in_lock_step_each_only_itself() {
    isolated(
        "three_processes_fly_distributed_lt_in_lock_step_each_only_itself",
        || {
            // LT: each follower keeps the leader UAV's E beside its own (from what everyone
            // says, the leader's estimate NaN on the wire), to feed its step forward.
            let s = distributed("field-3uav-lt");
            assert_eq!(s.algorithm, echelon::Algorithm::Lt);
            let dir = tempfile::tempdir().unwrap();
            let summary = fly(s.clone(), dir.path());
            assert_simulators_files(dir.path(), &s);
            assert_eq!(
                (summary.member_stats, summary.flying_only_themselves),
                (3, 3)
            );
            assert_eq!(summary.unfit_sayings, 0);
        },
    );
}

/// A rogue process on the swarm's keys: it forges states and ticks with its own keys, sends
/// unsigned and unknown-sender messages and garbage, and replays what it overhears.
fn rogue(dir: std::path::PathBuf, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let config = loop {
            if let Ok(c) = SwarmConfig::load(&dir) {
                break c;
            }
            if stop.load(Ordering::Relaxed) {
                return 0;
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        let listen = ["tcp/127.0.0.1:0".to_string()];
        let link = Link::open(
            &config.run,
            peer_config(&listen, std::slice::from_ref(&config.hub), LEASE).unwrap(),
        )
        .unwrap();
        let heard = Arc::new(std::sync::Mutex::new(Vec::<Vec<u8>>::new()));
        let (h1, h2) = (heard.clone(), heard.clone());
        let _states = link.on_states(move |p| h1.lock().unwrap().push(p)).unwrap();
        let _ticks = link.on_ticks(move |p| h2.lock().unwrap().push(p)).unwrap();
        let key = |b: u8| ed25519_dalek::SigningKey::from_bytes(&[b; 32]);
        let mut as_two = Sender::new(2, key(7));
        let mut stranger = Sender::new(99, key(8));
        let mut fake_clock = Sender::new(CLOCK, key(9));
        let publishers: Vec<_> = (0..6).map(|u| link.state_publisher(u).unwrap()).collect();
        let ticks = link.tick_publisher().unwrap();
        let mut sent = 0u64;
        let mut k = 0u64;
        while !stop.load(Ordering::Relaxed) {
            k += 1;
            // It says a huge E and a notice of silence against every member, too: under
            // distributed coordination either would hold or break the swarm if believed.
            let says = Saying {
                error: vec![1e9; 9],
                altitude: vec![1e9; 9],
                alive: vec![0; 6],
                hops: vec![1; 6],
                reach: vec![1; 6],
                notice: vec![(1, 2); 6],
                ..Saying::default()
            };
            let lie = State {
                tick: k,
                position: [0.0, 0.0, -50.0],
                virtual_leader: [100.0, 100.0, 5.0],
                saying: Some(Box::new(says)),
                ..State::default()
            };
            let p = &publishers[(k % 6) as usize];
            let mut out = vec![
                as_two.seal(lie.clone()),
                stranger.seal(lie.clone()),
                lie.body(),
                b"not a message".to_vec(),
                // A tick of its own, relaying its forged state as UAV 2's.
                fake_clock.seal_tick(Tick {
                    tick: k,
                    states: Relayed::from_signed(&as_two.seal(lie.clone()))
                        .into_iter()
                        .collect(),
                    ..Tick::default()
                }),
            ];
            assert_eq!(out[2].len(), lie.body_length());
            // Replays: genuine messages overheard a moment ago, states and ticks.
            let old: Vec<Vec<u8>> = heard.lock().unwrap().drain(..).collect();
            out.extend(old.into_iter().step_by(3).take(8));
            for m in out {
                let on_ticks = m.get(8..12) == Some(&CLOCK.to_le_bytes()[..]);
                Link::send(if on_ticks { &ticks } else { p }, &m).unwrap();
                sent += 1;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        drop(link.close());
        sent
    })
}

/// Flies `s` in lock-step with a rogue about: the files are the simulator's, and every kind
/// of drop was counted.
fn rogue_changes_nothing(s: Scenario) {
    let dir = tempfile::tempdir().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let attacker = rogue(dir.path().to_path_buf(), stop.clone());
    let summary = fly(s.clone(), dir.path());
    stop.store(true, Ordering::Relaxed);
    let sent = attacker.join().unwrap();
    assert!(sent > 100, "the rogue sent only {sent} messages");
    // The formation and the metrics are those of a clean run: the simulator's.
    assert_simulators_files(dir.path(), &s);
    let r = &summary.rejected;
    assert!(r.bad_signature > 0, "{r:?}");
    assert!(r.unknown_key > 0, "{r:?}");
    assert!(r.unsigned > 0, "{r:?}");
    assert!(r.malformed > 0, "{r:?}");
    assert!(r.replayed > 0, "{r:?}");
    assert_eq!(summary.unfit_sayings, 0);
}

#[test]
fn a_rogue_on_the_swarms_keys_changes_nothing_and_is_counted() {
    isolated(
        "a_rogue_on_the_swarms_keys_changes_nothing_and_is_counted",
        || rogue_changes_nothing(builtin("field-6uav-3down").unwrap().unwrap()),
    );
}

#[test]
fn a_rogue_changes_nothing_of_members_that_fly_only_themselves() {
    isolated(
        "a_rogue_changes_nothing_of_members_that_fly_only_themselves",
        || {
            // Distributed coordination: the forged sayings (a huge E, notices against all)
            // never reach a member's own estimates.
            rogue_changes_nothing(distributed("field-6uav-3down"));
        },
    );
}

#[test]
fn a_comm_loss_stops_its_process_and_the_survivors_re_form_and_arrive() {
    isolated(
        "a_comm_loss_stops_its_process_and_the_survivors_re_form_and_arrive",
        || {
            let text = std::fs::read_to_string(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../scenarios/field-6uav-3down.toml"
            ))
            .unwrap()
            .replacen(
                "uav = 3\nkind = \"crash\"",
                "uav = 3\nkind = \"comm_loss\"",
                1,
            );
            let s = Scenario::from_toml_str(&text, "comm-loss.toml").unwrap();
            let dir = tempfile::tempdir().unwrap();
            let summary = fly(s, dir.path());
            let stopped = summary.faults.iter().find(|f| f.uav == 3).unwrap();
            assert_eq!(stopped.kind, "comm_loss");
            // A stopped process is not closed: its token goes only when the lease runs out.
            let ms = stopped
                .token_gone_after_ms
                .expect("the stopped process's token went");
            assert!(
                ms > 0.5 * LEASE.as_millis() as f64 && ms < 10_000.0,
                "{ms} ms"
            );
            arrived(dir.path());
            let trajectory = std::fs::read_to_string(dir.path().join("trajectory.csv")).unwrap();
            let three: Vec<&str> = trajectory
                .lines()
                .filter(|l| l.split(',').nth(2) == Some("3"))
                .collect();
            // Frozen where it stopped, comm_lost from the fault on (row k is iteration k).
            let place = |l: &str| l.split(',').skip(3).take(3).collect::<Vec<_>>().join(",");
            assert!(three[219].ends_with(",active"));
            assert!(three[220..].iter().all(|l| l.ends_with(",comm_lost")));
            assert!(three[220..].iter().all(|l| place(l) == place(three[220])));
        },
    );
}
