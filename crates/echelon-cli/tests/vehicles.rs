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
    // Refused before anything flies, exit 1, the message naming what.
    let refused = |args: &[&str], says: [&str; 2]| {
        let o = echelon(args);
        assert_eq!(o.status.code(), Some(1));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(says.iter().all(|s| err.contains(s)), "{err}");
    };
    // A cell a scenario file would refuse (max_step = 3λ = 1.8 past ε_r = 1.5) is refused
    // too: it "arrived" with E at 0.00 %, jumping the field.
    let lambda = [
        "stability",
        "paper-5uav",
        "--lambda",
        "0.1,0.6",
        "--out",
        out,
    ];
    refused(&lambda, ["--lambda 0.6: max_step", "sensing range"]);
    // A rate whose dt a quadrotor would integrate for weeks a step is refused as in a file.
    let rate = [
        "--vehicle",
        "quadrotor",
        "stability",
        "paper-5uav",
        "--rate",
        "0.0001",
        "--out",
        out,
    ];
    refused(&rate, ["--rate 0.0001", "inner steps"]);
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

/// `--vehicle` is as if the file ended with the table: a file valid only with a quadrotor (a
/// motor loss) runs under `--vehicle quadrotor`, and `validate` takes the flag as `run` does.
#[test]
fn vehicle_applies_before_a_file_is_validated_and_validate_takes_it() {
    let dir = tempfile::tempdir().unwrap();
    let three_down = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/field-6uav-3down.toml"
    );
    let text = std::fs::read_to_string(three_down).unwrap();
    let motor = dir.path().join("motor.toml");
    std::fs::write(
        &motor,
        text.replacen("kind = \"crash\"", "kind = \"motor_loss\"", 1),
    )
    .unwrap();
    let motor = motor.to_str().unwrap();
    let v = echelon(&["validate", motor]);
    assert_eq!(v.status.code(), Some(1), "needs a quadrotor alone");
    let v = echelon(&["--vehicle", "quadrotor", "validate", motor]);
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    let out = dir.path().join("run");
    let r = echelon(&[
        "-q",
        "--vehicle",
        "quadrotor",
        "run",
        motor,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        r.status.code() == Some(0) || r.status.code() == Some(2),
        "{r:?}"
    );
    assert!(out.join("vehicle.csv").exists());
    // A bad model, and a file with a [vehicle] of its own, are refused by validate too.
    let v = echelon(&["--vehicle", "bogus", "validate", three_down]);
    assert_eq!(v.status.code(), Some(1));
    let own = dir.path().join("own.toml");
    std::fs::write(
        &own,
        format!("{text}\n[vehicle]\nmodel = \"double_integrator\"\n"),
    )
    .unwrap();
    let v = echelon(&["--vehicle", "quadrotor", "validate", own.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&v.stderr);
    assert!(
        v.status.code() == Some(1) && err.contains("of its own"),
        "{err}"
    );
}

/// `compare` writes each run's directory as `run` writes it: `vehicle.csv` under a vehicle
/// model too (it was missing), the trajectory byte for byte the same.
#[test]
fn compare_writes_each_runs_files_as_run_does() {
    let dir = tempfile::tempdir().unwrap();
    let (c, r) = (dir.path().join("c"), dir.path().join("r"));
    let di = ["-q", "--vehicle", "double_integrator"];
    let o = echelon(
        &[
            &di[..],
            &["compare", "paper-5uav", "--out", c.to_str().unwrap()],
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let args = [
        "run",
        "paper-5uav",
        "--algorithm",
        "vlt",
        "--out",
        r.to_str().unwrap(),
    ];
    let o = echelon(&[&di[..], &args[..]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for file in ["trajectory.csv", "vehicle.csv", "events.csv"] {
        let a = std::fs::read(c.join("vlt").join(file)).unwrap();
        assert_eq!(a, std::fs::read(r.join(file)).unwrap(), "{file}");
    }
    assert!(c.join("lt").join("vehicle.csv").exists());
}

#[test]
fn a_stability_cell_where_nothing_flew_has_no_figure_not_nan() {
    let dir = tempfile::tempdir().unwrap();
    // A quadrotor's leader at 10 units a second (λ 0.05 at 200 Hz): no run gets to fly.
    let args = ["--vehicle", "quadrotor", "stability", "field-6uav-3down"];
    let cell = [
        "--lambda", "0.05", "--rate", "200", "--seeds", "1", "-q", "--out",
    ];
    let o = echelon(&[&args[..], &cell[..], &[dir.path().to_str().unwrap()]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(dir.path().join("stability.csv")).unwrap();
    assert_eq!(csv.lines().nth(1), Some("0.05,200,10,1,0,,"), "{csv}");
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(!table.contains("NaN") && table.contains('–'), "{table}");
}
