//! What the commands print: `run`'s Table-2-style summary, `compare`'s two columns with the
//! paper's beside them, and `scenarios`' list of built-ins.

mod common;

use common::{BUILTINS, echelon, run_into};

#[test]
fn run_prints_a_table_2_summary_and_compare_shows_both_and_the_paper() {
    let (_, o) = run_into("paper-6uav-3down", &[]);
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
    let l = echelon(&["scenarios"]);
    let s = String::from_utf8_lossy(&l.stdout);
    assert!(BUILTINS.iter().all(|b| s.contains(b)));
}
