//! The README's Python subscriber (`python/watch.py`, eclipse-zenoh) prints a live swarm: two
//! Rust peers publish signed states, and the script decodes them with `struct`.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use echelon_net::roster::Sender;
use echelon_net::transport::{Link, peer_config};
use echelon_net::wire::State;

/// The Python with eclipse-zenoh: `ECHELON_PYTHON` (`.ci/run` makes a venv), else `python3`.
fn python() -> Option<String> {
    let python = std::env::var("ECHELON_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&python)
        .args(["-c", "import zenoh"])
        .status()
        .is_ok_and(|s| s.success());
    ok.then_some(python)
}

#[test]
fn the_python_subscriber_prints_what_the_agents_send() {
    let Some(python) = python() else {
        // .ci/run installs eclipse-zenoh, so CI runs this test unless it could not reach PyPI
        // (then it says so: ECHELON_PYTHON_MISSING).
        assert!(
            std::env::var_os("CI").is_none()
                || std::env::var_os("ECHELON_PYTHON_MISSING").is_some(),
            "eclipse-zenoh is missing on CI"
        );
        eprintln!("skipped: no eclipse-zenoh (pip install eclipse-zenoh==1.10.2)");
        return;
    };
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let run = format!("py-{}", std::process::id());
    let link = Link::open(
        &run,
        peer_config(std::slice::from_ref(&endpoint), &[], Duration::from_secs(1)).unwrap(),
    )
    .unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/python/watch.py");
    let mut child = Command::new(&python)
        .args([script, &endpoint, &run, "4"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    assert_eq!(lines.next().unwrap().unwrap(), "listening");
    let publishers: Vec<_> = (0..2).map(|u| link.state_publisher(u).unwrap()).collect();
    let mut senders: Vec<Sender> = (0..2)
        .map(|u| Sender::new(u, ed25519_dalek::SigningKey::from_bytes(&[u as u8 + 1; 32])))
        .collect();
    let start = Instant::now();
    let mut tick = 0;
    while start.elapsed() < Duration::from_secs(2) {
        tick += 1;
        for (u, (p, s)) in publishers.iter().zip(&mut senders).enumerate() {
            let state = State {
                tick,
                position: [tick as f64, u as f64 * 1.5, 5.0],
                phi: 0.25,
                phase: 1,
                ..State::default()
            };
            Link::send(p, &s.seal(state)).unwrap();
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let printed: Vec<String> = lines.map_while(Result::ok).collect();
    assert!(child.wait().unwrap().success());
    // Both UAVs, decoded: the position carries the tick and the UAV's row.
    for u in 0..2 {
        let mine: Vec<&String> = printed
            .iter()
            .filter(|l| l.contains(&format!(" uav {u} ")))
            .collect();
        assert!(mine.len() >= 5, "UAV {u}: {printed:?}");
        let last = mine.last().unwrap();
        let t: u64 = last.split(' ').nth(1).unwrap().parse().unwrap();
        assert!(
            last.contains(&format!(
                "at {t}.0 {:?} 5.0 phi 0.25 flight",
                u as f64 * 1.5
            )),
            "{last}"
        );
    }
}
