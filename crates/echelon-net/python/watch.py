"""Print a live echelon swarm: every state message of a run, decoded (wire format version 4).

    python3 watch.py tcp/127.0.0.1:7447 <run> [seconds]

Needs `pip install eclipse-zenoh==1.10.2`. The signature (the last 64 bytes) is not checked here;
an agent checks it against the run's roster.json (see echelon_net::roster).
"""
import struct
import sys
import time

import zenoh

endpoint, run = sys.argv[1], sys.argv[2]
seconds = float(sys.argv[3]) if len(sys.argv) > 3 else 10.0
PHASES = ("gathering", "flight", "arrived")


def show(sample):
    data = sample.payload.to_bytes()
    if len(data) < 160 or data[:4] != b"ECHL" or data[4] != 4 or data[5] != 1:
        return
    _, _, _, _, uav, seq, tick, _, x, y, z, vx, vy, vz, phi, status, phase, n = struct.unpack(
        "<4sBBHIQQQ3d3ddBBH", data[:96]
    )
    # In distributed coordination a member says its estimates after byte 96: n members'
    # heartbeats and two windows of E (the wire module's table); only E is shown here.
    said = ""
    if n:
        (w,) = struct.unpack("<H", data[96:98])
        said = f" E {max(struct.unpack(f'<{w}d', data[100:100 + 8 * w])):.4f}"
    print(f"tick {tick} uav {uav} seq {seq} at {x} {y} {z} phi {phi} "
          f"{PHASES[phase] if phase < 3 else phase}{said}", flush=True)


config = zenoh.Config()
config.insert_json5("mode", '"peer"')
config.insert_json5("connect/endpoints", f'["{endpoint}"]')
config.insert_json5("scouting/multicast/enabled", "false")
with zenoh.open(config) as session:
    subscriber = session.declare_subscriber(f"echelon/{run}/state/*", show)
    print("listening", flush=True)
    time.sleep(seconds)
