//! `echelon sweep`: the files do not depend on the number of threads; Ctrl-C keeps the rows
//! already finished and says so.

mod common;

use std::process::{Command, Stdio};

fn echelon() -> Command {
    Command::new(env!("CARGO_BIN_EXE_echelon"))
}

#[test]
fn one_thread_or_two_give_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let mut outputs = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(threads);
        let o = echelon()
            .args([
                "sweep",
                "field-6uav-3down",
                "--runs",
                "24",
                "--vary",
                "faults,obstacles",
                "--algorithm",
                "both",
            ])
            .args(["--threads", threads, "--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(o.status.success(), "{o:?}");
        outputs.push((
            std::fs::read(out.join("runs.csv")).unwrap(),
            std::fs::read(out.join("summary.json")).unwrap(),
        ));
    }
    assert!(outputs[0] == outputs[1], "thread count changed the files");
    let csv = String::from_utf8(outputs[0].0.clone()).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + 48,
        "a header and a row per run and algorithm"
    );
    let summary: serde_json::Value = serde_json::from_slice(&outputs[0].1).unwrap();
    assert_eq!(summary["completed"], 48);
    assert_eq!(summary["interrupted"], false);
    let vlt = &summary["vlt"];
    let (lo, hi) = (
        vlt["wilson_95"][0].as_f64().unwrap(),
        vlt["wilson_95"][1].as_f64().unwrap(),
    );
    let rate = vlt["success_rate"].as_f64().unwrap();
    assert!(lo <= rate && rate <= hi, "{lo} {rate} {hi}");
    // Faults vary with the run: some rows have none, some several.
    let faults: Vec<usize> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap().split_whitespace().count())
        .collect();
    assert!(
        faults.contains(&0) && faults.iter().any(|&n| n >= 2),
        "{faults:?}"
    );
}

#[test]
fn ctrl_c_keeps_the_finished_rows() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let child = echelon()
        .args([
            "sweep",
            "urban-canyon",
            "--runs",
            "100000",
            "--vary",
            "faults",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(2500));
    common::interrupt(&child);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{o:?}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("interrupted"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["interrupted"], true);
    let done = summary["completed"].as_u64().unwrap();
    assert!(done > 0 && done < 100_000, "{done}");
    let rows = std::fs::read_to_string(out.join("runs.csv"))
        .unwrap()
        .lines()
        .count() as u64
        - 1;
    assert_eq!(rows, done);
}

#[test]
fn shards_merged_are_the_unsharded_sweep_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let at = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let sweep = |extra: &[&str], out: &str| {
        let o = echelon()
            .args(["-q", "sweep", "field-6uav-3down", "--runs", "40"])
            .args(["--vary", "faults", "--algorithm", "both", "--out", out])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{o:?}");
    };
    sweep(&[], &at("whole"));
    for i in 0..3 {
        sweep(&["--shard", &format!("{i}/3")], &at(&format!("s{i}")));
    }
    // Given in any order.
    let merge = |dirs: &[&str]| {
        echelon()
            .arg("sweep-merge")
            .args(dirs.iter().map(|d| at(d)))
            .args(["--out", &at("merged")])
            .output()
            .unwrap()
    };
    let o = merge(&["s2", "s0", "s1"]);
    assert!(o.status.success(), "{o:?}");
    for file in ["runs.csv", "summary.json"] {
        let whole = std::fs::read(dir.path().join("whole").join(file)).unwrap();
        let merged = std::fs::read(dir.path().join("merged").join(file)).unwrap();
        assert!(whole == merged, "{file} differs");
    }
    // A missing shard, or one given twice, is refused with its number.
    let o = merge(&["s0", "s1"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("shard 2/3 is missing"));
    let o = merge(&["s0", "s1", "s1"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("given twice"));
    // A shard of another scenario of the same name (its target moved) is another sweep's.
    let text = echelon::builtin::builtin("field-6uav-3down")
        .unwrap()
        .unwrap()
        .source;
    let moved = dir.path().join("moved.toml");
    std::fs::write(
        &moved,
        text.replace("[24.0, 20.0, 5.0]", "[23.0, 20.0, 5.0]"),
    )
    .unwrap();
    let o = echelon()
        .args([
            "-q",
            "sweep",
            moved.to_str().unwrap(),
            "--runs",
            "40",
            "--shard",
            "2/3",
        ])
        .args([
            "--vary",
            "faults",
            "--algorithm",
            "both",
            "--out",
            &at("other"),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{o:?}");
    let o = merge(&["s0", "s1", "other"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a shard of the same sweep"));
    let o = echelon()
        .args(["sweep", "paper-5uav", "--shard", "3/3"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("--shard"));
}

#[test]
fn a_sweep_flies_every_algorithm_listed_each_on_the_same_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let o = echelon()
        .args([
            "sweep",
            "field-6uav-3down",
            "--runs",
            "4",
            "--vary",
            "faults",
        ])
        .args(["--algorithm", "lt,flocking", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{o:?}");
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 8);
    // Run by run, each algorithm on the same seed and faults.
    for pair in rows.chunks(2) {
        assert_eq!((pair[0][1], pair[1][1]), ("lt", "flocking"));
        assert_eq!((pair[0][2], pair[0][3]), (pair[1][2], pair[1][3]));
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["flocking"]["runs"], 4);
    let twice = echelon()
        .args([
            "sweep",
            "paper-5uav",
            "--runs",
            "2",
            "--algorithm",
            "vlt,vlt",
        ])
        .args(["--out", dir.path().join("t").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!twice.status.success());
    assert!(String::from_utf8_lossy(&twice.stderr).contains("listed twice"));
}

/// A sweep flies the file's own algorithm unless told otherwise, as `run` and `seeds` do (an
/// LT file swept as VLT).
#[test]
fn a_sweep_flies_the_scenarios_own_algorithm_by_default() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let o = echelon()
        .args([
            "-q",
            "sweep",
            "paper-3uav-lt",
            "--runs",
            "2",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{o:?}");
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let column = csv
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "algorithm")
        .unwrap();
    let algorithms: Vec<&str> = (csv.lines().skip(1))
        .map(|l| l.split(',').nth(column).unwrap())
        .collect();
    assert_eq!(algorithms, ["lt", "lt"]);
}
