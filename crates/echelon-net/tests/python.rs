//! The wire format is what the documentation says: Python's `struct`, reading the layout from the
//! `wire` module's table, decodes a sealed message to the same values.

use echelon::mission::Saying;
use echelon_net::roster::Sender;
use echelon_net::wire::{LENGTH, State};
use std::process::Command;

/// What `script` prints, run by python3 on a file holding `message` (its first argument).
fn python(script: &str, message: &[u8]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("message.bin");
    std::fs::write(&file, message).unwrap();
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(&file)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

#[test]
fn python_decodes_a_signed_state_with_struct() {
    let mut sender = Sender::new(4, ed25519_dalek::SigningKey::from_bytes(&[3u8; 32]));
    sender.seal(State::default());
    let message = sender.seal(State {
        uav: 0,
        seq: 0,
        tick: 77,
        time_us: 1_765_000_000_123_456,
        position: [1.25, -3.5, 5.0],
        virtual_leader: [0.5, 0.75, 5.0],
        phi: 0.03125,
        status: 1,
        phase: 1,
        saying: None,
    });
    assert_eq!(message.len(), LENGTH);
    let script = r#"
import struct, sys
data = open(sys.argv[1], "rb").read()
assert len(data) == 160, len(data)
magic, version, kind, _, uav, seq, tick, us, x, y, z, vx, vy, vz, phi, status, phase, _ = \
    struct.unpack("<4sBBHIQQQ3d3ddBBH", data[:96])
print(magic.decode(), version, kind, uav, seq, tick, us, x, y, z, vx, vy, vz, phi, status, phase)
"#;
    assert_eq!(
        python(script, &message),
        "ECHL 4 1 4 2 77 1765000000123456 1.25 -3.5 5.0 0.5 0.75 5.0 0.03125 1 1"
    );
}

#[test]
fn python_decodes_what_a_member_says_in_distributed_coordination() {
    let mut sender = Sender::new(2, ed25519_dalek::SigningKey::from_bytes(&[5u8; 32]));
    let saying = Saying {
        error: vec![0.5, 0.25, 0.125],
        altitude: vec![0.0, 1.0, 2.0],
        alive: vec![40, 41],
        hops: vec![1, 0],
        reach: vec![1, 0],
        notice: vec![(u64::MAX, u64::MAX), (37, 42)],
        ..Saying::default()
    };
    let message = sender.seal(State {
        tick: 41,
        virtual_leader: [0.5, 0.75, 5.0],
        saying: Some(Box::new(saying)),
        ..State::default()
    });
    assert_eq!(message.len(), 100 + 16 * 3 + 6 * 2 + 18 + 64);
    let script = r#"
import struct, sys
data = open(sys.argv[1], "rb").read()
tick = struct.unpack("<Q", data[20:28])[0]
n = struct.unpack("<H", data[94:96])[0]
w, m = struct.unpack("<HH", data[96:100])
at = 100
windows = struct.unpack(f"<{2 * w}d", data[at:at + 16 * w]); at += 16 * w
ages = struct.unpack(f"<{n}I", data[at:at + 4 * n]); at += 4 * n
hops_reach = struct.unpack(f"<{2 * n}B", data[at:at + 2 * n]); at += 2 * n
notices = [struct.unpack("<HQQ", data[at + 18 * k:at + 18 * k + 18]) for k in range(m)]
at += 18 * m
assert len(data) == at + 64, (len(data), at)
print(n, w, windows, tuple(tick - a for a in ages), hops_reach, notices)
"#;
    assert_eq!(
        python(script, &message),
        "2 3 (0.5, 0.25, 0.125, 0.0, 1.0, 2.0) (40, 41) (1, 0, 1, 0) [(1, 37, 42)]"
    );
}
