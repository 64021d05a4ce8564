//! The wire format is what the documentation says: Python's `struct`, reading the layout from the
//! `wire` module's table, decodes a sealed message to the same values.

use echelon_net::roster::Sender;
use echelon_net::wire::{LENGTH, State};
use std::process::Command;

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
    });
    assert_eq!(message.len(), LENGTH);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("message.bin");
    std::fs::write(&file, message).unwrap();
    let script = r#"
import struct, sys
data = open(sys.argv[1], "rb").read()
assert len(data) == 160, len(data)
magic, version, kind, _, uav, seq, tick, us, x, y, z, vx, vy, vz, phi, status, phase, _ = \
    struct.unpack("<4sBBHIQQQ3d3ddBBH", data[:96])
print(magic.decode(), version, kind, uav, seq, tick, us, x, y, z, vx, vy, vz, phi, status, phase)
"#;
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
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        "ECHL 3 1 4 2 77 1765000000123456 1.25 -3.5 5.0 0.5 0.75 5.0 0.03125 1 1"
    );
}
