//! `echelon swarm` ended by a signal sent to the launcher alone (as a supervisor or `kill`
//! sends it): every process it started is gone soon after, and (but for SIGKILL) the run's
//! files say the run was interrupted.
#![cfg(feature = "net")]

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Live processes but `launcher` whose command line names `dir`: the launcher's children do
/// (it is their run directory). A zombie's command line is empty.
fn children(launcher: u32, dir: &Path) -> Vec<u32> {
    let needle = dir.to_str().unwrap().as_bytes();
    std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| {
            let e = e.ok()?;
            let pid: u32 = e.file_name().to_str()?.parse().ok()?;
            if pid == launcher {
                return None;
            }
            let cmdline = std::fs::read(e.path().join("cmdline")).ok()?;
            cmdline
                .windows(needle.len())
                .any(|w| w == needle)
                .then_some(pid)
        })
        .collect()
}

fn wait_for(deadline: Duration, mut done: impl FnMut() -> bool) -> Option<Duration> {
    let start = Instant::now();
    while start.elapsed() < deadline {
        if done() {
            return Some(start.elapsed());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

#[test]
fn sigint_and_sigterm_end_every_process_and_the_files_say_interrupted() {
    // SIGKILL cannot be handled: the kernel kills the children with the launcher. The last
    // goes to the launcher's whole process group, as `timeout` or a terminal's Ctrl-C sends
    // it: the agents die of it at once, and the launcher must still end as interrupted.
    for (signal, group) in [
        ("-INT", false),
        ("-TERM", false),
        ("-KILL", false),
        ("-TERM", true),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run");
        let mut launcher = Command::new(env!("CARGO_BIN_EXE_echelon"));
        launcher
            .args(["swarm", "field-6uav-3down", "--rate", "20", "--out"])
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        if group {
            std::os::unix::process::CommandExt::process_group(&mut launcher, 0);
        }
        let mut launcher = launcher.spawn().unwrap();
        let pid = launcher.id();
        let target = if group {
            format!("-{pid}")
        } else {
            pid.to_string()
        };
        // Six members and the observer up, then a few seconds of flight.
        let up = wait_for(Duration::from_secs(60), || children(pid, &out).len() == 7);
        assert!(
            up.is_some(),
            "{signal}: the swarm's processes did not start"
        );
        std::thread::sleep(Duration::from_secs(3));
        let status = Command::new("kill")
            .args([signal, "--", &target])
            .status()
            .unwrap();
        assert!(status.success());
        // Within a second here, on a machine running other tests beside it: allow three.
        let gone = wait_for(Duration::from_secs(3), || children(pid, &out).is_empty());
        assert!(
            gone.is_some(),
            "{signal}: processes left: {:?}",
            children(pid, &out)
        );
        let ended = wait_for(Duration::from_secs(3), || {
            launcher.try_wait().unwrap().is_some()
        });
        assert!(ended.is_some(), "{signal}: the launcher did not end");
        eprintln!(
            "{signal}: every process gone {:.0} ms after the signal",
            gone.unwrap().as_secs_f64() * 1e3
        );
        if signal == "-KILL" {
            continue;
        }
        let output = launcher.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(130), "{signal}: {stderr}");
        assert!(stderr.contains("interrupted"), "{signal}: {stderr}");
        let network: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("network.json")).unwrap())
                .unwrap();
        assert_eq!(network["interrupted"], true, "{signal}");
        assert!(network["ticks"].as_u64().unwrap() > 0, "{signal}: it flew");
    }
}
