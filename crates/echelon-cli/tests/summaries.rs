//! What the commands print: `run`'s Table-2-style summary, `compare`'s two columns with the
//! paper's beside them, and `scenarios`' list of built-ins.

mod common;

use common::{BUILTINS, echelon, run_into, workspace};

#[test]
fn run_prints_a_table_2_summary_and_compare_shows_both_and_the_paper() {
    let (_, o) = run_into("field-6uav-3down", &[]);
    assert!(o.status.success());
    let s = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "SUCCESS",
        "gathering",
        "flight",
        "formation error",
        "min separation",
        "collisions 0",
        "recovered",
    ] {
        assert!(s.contains(needle), "summary lacks {needle}:\n{s}");
    }
    let c = echelon(&["compare", "leader-loss"]);
    assert!(c.status.success());
    let s = String::from_utf8_lossy(&c.stdout);
    assert!(
        s.contains("LT") && s.contains("VLT") && s.contains("FAILED") && s.contains("arrived"),
        "{s}"
    );
    let p = echelon(&["compare", "paper-6uav-3down"]);
    let s = String::from_utf8_lossy(&p.stdout);
    assert!(s.contains("paper") && s.contains("1866"), "{s}");
    // UAV by UAV beside the paper's same UAV (its 1-based UAV 4 is our 3): the crashed three
    // flew about the paper's 8.2-8.7 units, the survivors about its 19.8-21.0.
    for (uav, paper) in [(0, 20.6), (3, 8.7), (4, 8.2), (5, 8.5)] {
        let line = (s.lines())
            .find(|l| l.starts_with(&format!("flight path UAV {uav} ")))
            .unwrap();
        let cells: Vec<f64> = (line.split_whitespace().rev().take(3))
            .map(|c| c.parse().unwrap())
            .collect();
        assert_eq!(cells[0], paper, "{line}");
        assert!(
            (cells[1] - paper).abs() < 1.5,
            "VLT beside the paper: {line}"
        );
    }
    // The field's reading is not the paper's run: no paper column.
    let f = echelon(&["compare", "field-6uav-3down"]);
    assert!(!String::from_utf8_lossy(&f.stdout).contains("1866"));
    let l = echelon(&["scenarios"]);
    let s = String::from_utf8_lossy(&l.stdout);
    assert!(BUILTINS.iter().all(|b| s.contains(b)));
}

#[test]
fn compare_flies_the_algorithms_asked_for_in_their_order_into_a_directory_each() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let c = echelon(&[
        "compare",
        "leader-loss",
        "--algorithms",
        "vlt,lt,flocking",
        "--out",
        out,
    ]);
    assert!(c.status.success(), "{c:?}");
    let s = String::from_utf8_lossy(&c.stdout);
    let head = s.lines().nth(1).unwrap();
    let columns: Vec<&str> = head.split_whitespace().collect();
    assert_eq!(columns, ["VLT", "LT", "flocking"], "{s}");
    let outcome: Vec<&str> = s.lines().nth(2).unwrap().split_whitespace().collect();
    assert_eq!(outcome, ["outcome", "arrived", "FAILED", "arrived"], "{s}");
    for a in ["vlt", "lt", "flocking"] {
        let metrics = std::fs::read_to_string(dir.path().join(a).join("metrics.json")).unwrap();
        assert!(metrics.contains(&format!("\"algorithm\": \"{a}\"")), "{a}");
    }
    let twice = echelon(&["compare", "paper-5uav", "--algorithms", "vlt,vlt"]);
    assert_eq!(twice.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&twice.stderr).contains("listed twice"));
    let unknown = echelon(&["compare", "paper-5uav", "--algorithms", "vlt,boids"]);
    assert!(!unknown.status.success());
    assert!(String::from_utf8_lossy(&unknown.stderr).contains("flocking"));
}

/// `seeds` takes the flight and its ratio over the arrivals (as `sweep` and `ablate` do) and
/// prints a dash where there is nothing to summarise: over a scenario no seed arrives in it
/// printed a flight median of failed runs, or NaN.
#[test]
fn seeds_summarise_the_arrivals_and_show_nothing_as_a_dash() {
    let o = echelon(&[
        "-q",
        "seeds",
        "narrow-gap",
        "--algorithm",
        "lt",
        "--count",
        "2",
    ]);
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("success 0/2"), "{s}");
    assert!(!s.contains("NaN"), "{s}");
    let flight = s
        .lines()
        .find(|l| l.starts_with("flight iterations"))
        .unwrap();
    assert!(
        flight.contains("median –") && flight.contains("(the 0 arrivals)"),
        "{s}"
    );
    let o = echelon(&["-q", "seeds", "field-6uav-2down", "--count", "2"]);
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("success 2/2") && !s.contains("arrivals"), "{s}");
    assert!(s.contains("(4 recoveries)"), "{s}");
    // A patrol ended before its first lap (found by flying generated scenarios): its task
    // line printed NaN for the laps no run flew.
    let dir = tempfile::tempdir().unwrap();
    let patrol = std::fs::read_to_string(workspace().join("scenarios/patrol-route.toml")).unwrap();
    let short = patrol.replace("until = 2400", "until = 300");
    assert_ne!(short, patrol);
    let file = dir.path().join("short.toml");
    std::fs::write(&file, short).unwrap();
    let o = echelon(&["-q", "seeds", file.to_str().unwrap(), "--count", "2"]);
    let s = String::from_utf8_lossy(&o.stdout);
    let task = s.lines().find(|l| l.starts_with("task patrol"));
    let task = task.unwrap_or_else(|| panic!("{s}"));
    assert!(
        !s.contains("NaN") && task.contains("first lap median –"),
        "{s}"
    );
}
