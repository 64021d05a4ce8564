//! What the command line's end-to-end tests share: running the binary, the built-ins, and
//! reading `trajectory.csv` back without echelon's code.

// Each test file compiles this module on its own and uses only part of it.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The built-ins every end-to-end check flies: all but the large ones, which have tests of
/// their own.
pub const BUILTINS: [&str; 17] = [
    "paper-3uav-lt",
    "paper-6uav-3down",
    "paper-6uav-2down",
    "field-3uav-lt",
    "field-6uav-3down",
    "field-6uav-2down",
    "paper-5uav",
    "leader-loss",
    "enormous-wall",
    "urban-canyon",
    "narrow-gap",
    "waypoint-tour",
    "patrol-route",
    "scan-field",
    "pursue-target",
    "geofenced-city",
    "timed-plan",
];

/// Runs the `echelon` binary with `args` and waits for it.
pub fn echelon(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_echelon"))
        .args(args)
        .output()
        .expect("runs")
}

/// The workspace root, for the scenario files it ships.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `echelon run NAME --out <a fresh temporary directory> EXTRA…`: the directory and the output.
pub fn run_into(name: &str, extra: &[&str]) -> (tempfile::TempDir, std::process::Output) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap().to_string();
    let mut args = vec!["run", name, "--out", &out];
    args.extend_from_slice(extra);
    let output = echelon(&args);
    (dir, output)
}

/// Writes `text` to `dir/label.toml` and runs it into `dir/label`, which it returns; the run
/// must succeed.
pub fn run_text(dir: &Path, label: &str, text: &str) -> PathBuf {
    let file = dir.join(format!("{label}.toml"));
    std::fs::write(&file, text).unwrap();
    let out = dir.join(label);
    let output = echelon(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{output:?}");
    out
}

/// One member at one iteration, as `trajectory.csv` has it.
pub struct Row {
    pub iteration: u64,
    pub phase: String,
    pub x: [f64; 3],
    pub status: String,
}

/// trajectory.csv → member rows by (iteration, uav), the number of members, and the virtual
/// leader's position by iteration (VLT).
pub type Rows = BTreeMap<(u64, usize), Row>;

pub fn read_trajectory(dir: &Path) -> (Rows, usize, BTreeMap<u64, [f64; 3]>) {
    let text = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("iteration,phase,uav,x,y,z,status"));
    let mut rows = BTreeMap::new();
    let mut leader = BTreeMap::new();
    let mut count = 0;
    for line in lines {
        let c: Vec<&str> = line.split(',').collect();
        assert_eq!(c.len(), 7, "{line}");
        let x = [
            c[3].parse().unwrap(),
            c[4].parse().unwrap(),
            c[5].parse().unwrap(),
        ];
        assert!(x.iter().all(|v: &f64| v.is_finite()), "{line}");
        assert!(["active", "comm_lost", "crashed"].contains(&c[6]), "{line}");
        assert!(["gathering", "flight"].contains(&c[1]), "{line}");
        if c[2] == "vl" {
            leader.insert(c[0].parse().unwrap(), x);
            continue;
        }
        let uav: usize = c[2].parse().unwrap();
        count = count.max(uav + 1);
        let iteration = c[0].parse().unwrap();
        rows.insert(
            (iteration, uav),
            Row {
                iteration,
                phase: c[1].into(),
                x,
                status: c[6].into(),
            },
        );
    }
    (rows, count, leader)
}

/// Euclidean distance.
pub fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Equal within a relative 1e-6 (absolute near zero): the files round-trip every f64, but
/// the sums here are taken in another order.
pub fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * a.abs().max(b.abs()).max(1.0)
}

/// Signed distance to an obstacle of the scenario file, written here independently.
pub fn surface_distance(o: &toml::Value, p: [f64; 3]) -> f64 {
    let f = |k: &str, i: usize| o[k][i].as_float().unwrap();
    match o["kind"].as_str().unwrap() {
        "sphere" => {
            dist(p, [f("center", 0), f("center", 1), f("center", 2)])
                - o["radius"].as_float().unwrap()
        }
        "cylinder" => {
            let (r, h) = (
                o["radius"].as_float().unwrap(),
                o["height"].as_float().unwrap(),
            );
            let radial = ((p[0] - f("base", 0)).powi(2) + (p[1] - f("base", 1)).powi(2)).sqrt() - r;
            let vertical = (p[2] - h / 2.0).abs() - h / 2.0;
            if radial <= 0.0 && vertical <= 0.0 {
                radial.max(vertical)
            } else {
                (radial.max(0.0).powi(2) + vertical.max(0.0).powi(2)).sqrt()
            }
        }
        "box" => {
            let e: Vec<f64> = (0..3)
                .map(|i| (f("min", i) - p[i]).max(p[i] - f("max", i)))
                .collect();
            let outside = e.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
            if outside > 0.0 {
                outside
            } else {
                e.iter().cloned().fold(f64::MIN, f64::max)
            }
        }
        other => panic!("unknown obstacle {other}"),
    }
}

/// Sends `child` SIGINT, as Ctrl-C does.
pub fn interrupt(child: &std::process::Child) {
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success(), "kill -INT {}", child.id());
}
