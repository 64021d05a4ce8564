//! The swarm's network on loopback (feature `zenoh`): three peers, no router. An honest agent's
//! signed states get through; a rogue's forged, unsigned and replayed messages on the swarm's
//! keys are dropped and counted; a peer that goes away loses its liveliness token.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use echelon_net::roster::{Counts, Guard, Roster, Sender};
use echelon_net::transport::{Link, Liveliness, peer_config};
use echelon_net::wire::State;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn wait_for(what: &str, mut done: impl FnMut() -> bool) {
    let start = Instant::now();
    while !done() {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "timed out: {what}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn state(tick: u64) -> State {
    State {
        tick,
        position: [tick as f64, 0.0, 5.0],
        phase: 1,
        ..State::default()
    }
}

#[test]
fn signed_states_cross_the_network_and_forgeries_and_replays_do_not() {
    let dir = tempfile::tempdir().unwrap();
    let roster = Roster::create(dir.path(), "t", 2).unwrap();
    let run = format!("test-{}", std::process::id());
    let hub = format!("tcp/127.0.0.1:{}", free_port());
    let lease = Duration::from_millis(1000);
    let hub = std::slice::from_ref(&hub);
    let receiver = Link::open(&run, peer_config(hub, &[], lease).unwrap()).unwrap();
    // The others listen on a port of the system's choosing and connect to the first; zenoh's
    // gossip makes the mesh.
    let peer = || {
        let listen = ["tcp/127.0.0.1:0".to_string()];
        Link::open(&run, peer_config(&listen, hub, lease).unwrap()).unwrap()
    };
    let (honest, rogue) = (peer(), peer());

    let guard = Arc::new(Mutex::new(Guard::new(roster)));
    let accepted = Arc::new(Mutex::new(Vec::new()));
    let heard = Arc::new(Mutex::new(Vec::new()));
    let (g, a) = (guard.clone(), accepted.clone());
    let _states = receiver
        .on_states(move |payload| {
            if let Some(s) = g.lock().unwrap().accept_state(&payload) {
                a.lock().unwrap().push(s);
            }
        })
        .unwrap();
    // The rogue hears the honest messages too, to replay them.
    let h = heard.clone();
    let _sniffer = rogue
        .on_states(move |payload| h.lock().unwrap().push(payload))
        .unwrap();
    let alive = Arc::new(Mutex::new(Vec::new()));
    let l = alive.clone();
    let _liveliness = receiver
        .on_liveliness(move |event| l.lock().unwrap().push(event))
        .unwrap();
    let token = honest.alive(1).unwrap();
    wait_for("UAV 1 alive", || {
        alive.lock().unwrap().contains(&Liveliness::Alive(1))
    });

    // Peers find each other over TCP: send until the first message gets through.
    let mut uav1 = Sender::load(dir.path(), 1).unwrap();
    let out = honest.state_publisher(1).unwrap();
    let mut sent = 0;
    wait_for("the first state", || {
        sent += 1;
        Link::send(&out, &uav1.seal(state(sent))).unwrap();
        !accepted.lock().unwrap().is_empty()
    });
    for _ in 0..20 {
        sent += 1;
        Link::send(&out, &uav1.seal(state(sent))).unwrap();
    }
    wait_for("every honest state", || {
        accepted
            .lock()
            .unwrap()
            .last()
            .is_some_and(|s| s.tick == sent)
    });
    let honest_count = accepted.lock().unwrap().len() as u64;
    wait_for("the rogue hears them", || {
        heard.lock().unwrap().len() as u64 >= honest_count
    });

    // What the rogue captured (before it sends anything: a session hears its own messages).
    let replays: Vec<Vec<u8>> = heard.lock().unwrap().clone();
    // The rogue, on the same key expression: 5 forgeries with its own key as UAV 1, 5 unsigned
    // bodies, and every honest message it heard, again.
    let fake = rogue.state_publisher(1).unwrap();
    let mut forger = Sender::new(1, ed25519_dalek::SigningKey::from_bytes(&[9u8; 32]));
    for k in 0..5 {
        Link::send(&fake, &forger.seal(state(1000 + k))).unwrap();
        Link::send(
            &fake,
            &uav1.seal(state(2000 + k))[..echelon_net::wire::BODY],
        )
        .unwrap();
    }
    for m in &replays {
        Link::send(&fake, m).unwrap();
    }
    let expected = |c: &Counts| c.bad_signature >= 5 && c.unsigned >= 5;
    wait_for("the rogue's messages counted", || {
        let c = guard.lock().unwrap().counts;
        expected(&c) && c.replayed >= replays.len() as u64
    });
    // Nothing more arrives late.
    std::thread::sleep(Duration::from_millis(200));
    let c = guard.lock().unwrap().counts;
    assert_eq!(c.accepted, honest_count, "{c:?}");
    assert_eq!(
        (c.bad_signature, c.unsigned, c.unknown_key, c.malformed),
        (5, 5, 0, 0),
        "{c:?}"
    );
    assert_eq!(c.replayed, replays.len() as u64, "{c:?}");
    // What was believed is exactly the honest stream, in order.
    let ticks: Vec<u64> = accepted.lock().unwrap().iter().map(|s| s.tick).collect();
    assert!(ticks.windows(2).all(|w| w[0] < w[1]), "{ticks:?}");
    assert!(ticks.iter().all(|&t| t <= sent));

    // The honest peer goes: its token goes with it.
    drop(token);
    honest.close().unwrap();
    wait_for("UAV 1 gone", || {
        alive.lock().unwrap().contains(&Liveliness::Gone(1))
    });
}
