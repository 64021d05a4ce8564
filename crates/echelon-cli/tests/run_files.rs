//! The files `echelon run` writes: `metrics.json`'s documented keys, `events.csv`'s header,
//! and byte-equal reruns of the same seed.

mod common;

use std::path::Path;

use common::run_into;

#[test]
fn metrics_json_has_exactly_the_documented_keys() {
    let (dir, _) = run_into("field-6uav-3down", &[]);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("metrics.json")).unwrap())
            .unwrap();
    let keys = |v: &serde_json::Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    let mut top = keys(&m);
    top.sort();
    assert_eq!(
        top,
        [
            "algorithm",
            "collisions",
            "faults",
            "formation_error",
            "min_obstacle_clearance",
            "min_separation",
            "phases",
            "planned_path_length",
            "planner",
            "planning_time_s",
            "replans",
            "scenario",
            "seed",
            "success",
            "wall_time_s"
        ]
    );
    let mut gathering = keys(&m["phases"]["gathering"]);
    gathering.sort();
    assert_eq!(gathering, ["iterations", "path_length", "sim_time_s"]);
    let mut flight = keys(&m["phases"]["flight"]);
    flight.sort();
    assert_eq!(
        flight,
        ["hold_iterations", "iterations", "path_length", "sim_time_s"]
    );
    let mut fe = keys(&m["formation_error"]);
    fe.sort();
    assert_eq!(fe, ["final_pct", "max_flight_pct", "mean_flight_pct"]);
    let mut fault = keys(&m["faults"][0]);
    fault.sort();
    assert_eq!(
        fault,
        [
            "detected",
            "iteration",
            "kind",
            "recovered",
            "reformed",
            "uav"
        ]
    );
    assert_eq!(m["faults"].as_array().unwrap().len(), 3);
    let events = std::fs::read_to_string(dir.path().join("events.csv")).unwrap();
    assert!(events.starts_with("iteration,kind,uav,detail\n"));
    assert_eq!(events.lines().filter(|l| l.contains(",fault,")).count(), 3);
}

#[test]
fn the_same_seed_gives_byte_identical_files_from_the_binary() {
    let (a, _) = run_into("field-6uav-2down", &["--seed", "12"]);
    let (b, _) = run_into("field-6uav-2down", &["--seed", "12"]);
    for f in ["trajectory.csv", "events.csv"] {
        assert!(
            std::fs::read(a.path().join(f)).unwrap() == std::fs::read(b.path().join(f)).unwrap(),
            "{f} differs"
        );
    }
    let strip = |d: &Path| {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("metrics.json")).unwrap())
                .unwrap();
        v.as_object_mut().unwrap().remove("wall_time_s");
        v.as_object_mut().unwrap().remove("planning_time_s");
        v
    };
    assert_eq!(strip(a.path()), strip(b.path()));
}

/// A directory is one run's: flown into again, the earlier run's files that this one does not
/// write (a large swarm's formation.csv, the figures, the replay page) go, and nothing else.
/// A stale formation.csv had stopped `plot` ("507 rows for trajectory.csv's 262 iterations").
#[test]
fn a_run_into_a_used_directory_leaves_none_of_the_earlier_runs_files() {
    let dir = tempfile::tempdir().unwrap();
    let stale = [
        "formation.csv",
        "vehicle.csv",
        "altitude.png",
        "trajectories-3d.svg",
        "replay.html",
    ];
    for name in stale.iter().chain(&["notes.txt"]) {
        std::fs::write(dir.path().join(name), "from before\n").unwrap();
    }
    let out = dir.path().to_str().unwrap();
    let o = common::echelon(&["-q", "run", "paper-5uav", "--out", out]);
    assert!(o.status.success(), "{o:?}");
    for name in stale {
        assert!(!dir.path().join(name).exists(), "{name} is still there");
    }
    assert!(
        dir.path().join("notes.txt").exists(),
        "a file of the user's stays"
    );
    let o = common::echelon(&["plot", out]);
    assert!(o.status.success(), "{o:?}");
}

/// Ctrl-C during `run` ends it between two steps: exit 130, the trajectory being streamed is
/// dropped with its temporary file (a 43 MB one had been left behind), the earlier files stay.
#[cfg(unix)]
#[test]
fn ctrl_c_during_a_run_leaves_no_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("trajectory.csv"), "from before\n").unwrap();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_echelon"))
        .args([
            "-q",
            "run",
            "swarm-10k",
            "--out",
            dir.path().to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Until the streamed trajectory's temporary file is there: the run is flying.
    let streaming = || {
        std::fs::read_dir(dir.path())
            .unwrap()
            .any(|e| e.unwrap().file_name().to_string_lossy().ends_with(".tmp"))
    };
    let start = std::time::Instant::now();
    while !streaming() && start.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    assert!(streaming(), "the run never started streaming");
    common::interrupt(&child);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{o:?}");
    assert!(!streaming(), "a temporary file is left");
    let before = std::fs::read_to_string(dir.path().join("trajectory.csv")).unwrap();
    assert_eq!(before, "from before\n", "the earlier file stays whole");
}
