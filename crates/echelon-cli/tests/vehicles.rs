//! The vehicle models on the command line: `--vehicle`, `vehicle.csv`, `echelon stability`.

mod common;

use common::{echelon, read_trajectory, run_into};

#[test]
fn a_quadrotor_run_writes_vehicle_csv_beside_the_trajectory_and_says_so_in_scenario_toml() {
    let (dir, out) = run_into("field-6uav-3down", &["--vehicle", "quadrotor", "-q"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let scenario = std::fs::read_to_string(dir.path().join("scenario.toml")).unwrap();
    assert!(
        scenario.contains("[vehicle]\nmodel = \"quadrotor\""),
        "{scenario}"
    );
    let (rows, n, _) = read_trajectory(dir.path());
    let text = std::fs::read_to_string(dir.path().join("vehicle.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 18);
    assert_eq!(header[..3], ["iteration", "uav", "vx"]);
    let body: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(body.len(), rows.len(), "a vehicle line per trajectory line");
    assert_eq!(n, 6);
    let crazyflie_max = 2273.86;
    for v in &body {
        let (t, i) = (v[0] as u64, v[1] as usize);
        assert!(rows.contains_key(&(t, i)), "iteration {t} member {i}");
        assert!(
            v[8..12].iter().all(|w| (0.0..=crazyflie_max).contains(w)),
            "{v:?}"
        );
        // No member of this mission leaves its envelope (tilt under 90°).
        let right = std::f64::consts::FRAC_PI_2;
        assert!(v[5].abs() < right && v[6].abs() < right, "{v:?}");
    }
}

#[test]
fn a_point_run_writes_no_vehicle_csv() {
    let (dir, out) = run_into("paper-5uav", &["-q"]);
    assert!(out.status.success());
    assert!(!dir.path().join("vehicle.csv").exists());
}

#[test]
fn bad_vehicle_choices_are_refused_with_the_key() {
    let (_, out) = run_into("paper-5uav", &["--vehicle", "jet", "-q"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("vehicle.model"), "{err}");
    let (_, out) = run_into("paper-5uav", &["--vehicle", "quadrotor:x9", "-q"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("vehicle.airframe"));
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("own.toml");
    let base = std::fs::read_to_string(common::workspace().join("scenarios/paper-5uav.toml"));
    std::fs::write(&file, base.unwrap() + "\n[vehicle]\nmodel = \"point\"\n").unwrap();
    let out = echelon(&[
        "run",
        file.to_str().unwrap(),
        "--vehicle",
        "quadrotor",
        "-q",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("[vehicle] table of its own"));
}

#[test]
fn stability_writes_one_row_per_cell_and_its_figure() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let args = [
        "stability",
        "paper-5uav",
        "--vehicle",
        "double_integrator",
        "--lambda",
        "0.1,0.2",
        "--rate",
        "10",
        "--seeds",
        "2",
        "--out",
        out,
        "-q",
    ];
    let o = echelon(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(dir.path().join("stability.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 2);
    for (row, lambda) in rows.iter().zip(["0.1", "0.2"]) {
        assert_eq!(row[..2], [lambda, "10"]);
        assert_eq!(row[3], "2");
        let arrived: u64 = row[4].parse().unwrap();
        assert!(arrived <= 2);
        let (median, max): (f64, f64) = (row[5].parse().unwrap(), row[6].parse().unwrap());
        assert!(median <= max, "{row:?}");
    }
    assert!(dir.path().join("stability.png").exists());
    assert!(dir.path().join("stability.svg").exists());
}

#[test]
fn the_replay_page_carries_the_quadrotors_thrust_axes_and_a_point_run_none() {
    let (dir, out) = run_into("field-6uav-3down", &["--vehicle", "quadrotor", "-q"]);
    assert!(out.status.success());
    let page = dir.path().join("replay.html");
    let o = echelon(&[
        "replay",
        dir.path().to_str().unwrap(),
        "-o",
        page.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(&page).unwrap();
    let at = html.find("\"thrust\":[").expect("thrust axes in the page");
    // Every member starts level: its thrust axis is +z.
    let first: Vec<f64> = html[at + 10..]
        .split(',')
        .take(3)
        .map(|v| v.trim_end_matches(']').parse().unwrap())
        .collect();
    assert_eq!(first, [0.0, 0.0, 1.0]);
    let (dir, _) = run_into("paper-5uav", &["-q"]);
    let page = dir.path().join("replay.html");
    echelon(&[
        "replay",
        dir.path().to_str().unwrap(),
        "-o",
        page.to_str().unwrap(),
    ]);
    assert!(
        std::fs::read_to_string(&page)
            .unwrap()
            .contains("\"thrust\":null")
    );
}
