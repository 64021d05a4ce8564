//! Exit codes: bad input exits 1 and writes nothing; a mission that fails exits 2 with its
//! files.

mod common;

use common::{echelon, run_into, workspace};

#[test]
fn bad_input_exits_non_zero_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "name = \"x\"\n[swarm]\ncount = 0\npositions = []\n[target]\nposition = [1.0, 1.0, 5.0]\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = echelon(&["run", bad.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("bad.toml")
            && stderr.contains("swarm.count")
            && stderr.contains("at least 1"),
        "{stderr}"
    );
    assert!(!out.exists(), "nothing is written for a bad file");
    let v = echelon(&["validate", bad.to_str().unwrap()]);
    assert_eq!(v.status.code(), Some(1));
    let good = echelon(&[
        "validate",
        workspace()
            .join("scenarios/paper-5uav.toml")
            .to_str()
            .unwrap(),
    ]);
    assert!(good.status.success(), "{good:?}");
    // A built-in's name, as every other command takes it.
    let named = echelon(&["validate", "paper-5uav"]);
    assert!(named.status.success(), "{named:?}");
    let missing = echelon(&["run", "no-such-scenario"]);
    assert_eq!(missing.status.code(), Some(1));
    // A bad flag or value is bad input too (clap's own code, 2, is a failed mission's).
    for args in [
        &["run", "paper-5uav", "--bogus"][..],
        &["run", "paper-5uav", "--record-every", "0"],
        &["run", "paper-5uav", "--algorithm", "xyz"],
        &["seeds", "paper-5uav", "--count", "0"],
        &["cities", "--count", "0"],
        &["bench-planner", "--runs", "0"],
    ] {
        let o = echelon(args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
    }
    // A directory that is not there: named once, with the reason once.
    let gone = dir.path().join("gone");
    for command in ["plot", "replay"] {
        let o = echelon(&[command, gone.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{command}");
        assert_eq!(err.matches("No such file").count(), 1, "{command}: {err}");
    }
    // More runs than memory holds: refused, not an abort building the job list.
    let huge = dir.path().join("huge");
    let o = echelon(&[
        "-q",
        "sweep",
        "paper-5uav",
        "--runs",
        "18446744073709551615",
        "--out",
        huge.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    assert!(String::from_utf8_lossy(&o.stderr).contains("more runs than"));
    // The last seed is a seed: u64::MAX and no more.
    let from_last = |count: &str| {
        let args = [
            "-q",
            "seeds",
            "paper-5uav",
            "--first",
            "18446744073709551615",
            "--count",
        ];
        echelon(&[&args[..], &[count]].concat())
    };
    let last = from_last("1");
    assert!(last.status.success(), "{last:?}");
    assert_eq!(from_last("2").status.code(), Some(1));
    assert_eq!(echelon(&["--help"]).status.code(), Some(0));
}

#[test]
fn a_failed_mission_is_exit_code_2_with_its_files() {
    let (dir, o) = run_into("leader-loss", &["--algorithm", "lt"]);
    assert_eq!(o.status.code(), Some(2));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("metrics.json")).unwrap())
            .unwrap();
    assert_eq!(m["success"], false);
    let events = std::fs::read_to_string(dir.path().join("events.csv")).unwrap();
    assert!(events.contains("mission_failed,,leader 0 lost"), "{events}");
}

/// A key that does nothing for the swarm is said on stderr, naming the file and the key, and the
/// file is still valid; a built-in says nothing.
#[test]
fn an_idle_key_is_warned_of_and_the_file_still_validates() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("idle.toml");
    let text = std::fs::read_to_string(workspace().join("scenarios/paper-5uav.toml")).unwrap();
    std::fs::write(
        &file,
        format!(
            "{text}
[params]
resilient_f = 2
"
        ),
    )
    .unwrap();
    let o = echelon(&["validate", file.to_str().unwrap()]);
    assert!(o.status.success(), "{o:?}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("warning: ")
            && stderr.contains("idle.toml: params.resilient_f: read only with resilient = true"),
        "{stderr}"
    );
    let quiet = echelon(&["validate", "paper-5uav"]);
    assert!(
        quiet.status.success() && quiet.stderr.is_empty(),
        "{quiet:?}"
    );
}

/// `echelon … | head`: the reader goes away, and the process ends as any Unix tool does (by
/// SIGPIPE), without a panic.
#[cfg(unix)]
#[test]
fn a_closed_pipe_ends_the_process_quietly() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_echelon"))
        .args(["-q", "seeds", "paper-5uav", "--count", "20"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(o.status.signal(), Some(libc_sigpipe()), "{:?}", o.status);
}

#[cfg(unix)]
fn libc_sigpipe() -> i32 {
    13 // SIGPIPE on Linux and the BSDs
}
