//! Figures and the replay page: every figure file exists, is a valid PNG / SVG of the expected
//! size and is not blank; the replay page renders in a real browser (headless Chromium) at a
//! chosen iteration, shows the members in their palette colours, and raises no JavaScript error.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::echelon;
use echelon_viz::figures::PALETTE;

fn run_with_plots(name: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let o = echelon(&["run", name, "--out", dir.path().to_str().unwrap(), "--plot"]);
    assert!(o.status.success(), "{o:?}");
    dir
}

/// RGB pixels of a PNG and its size.
fn decode_png(path: &Path) -> (u32, u32, Vec<(u8, u8, u8)>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let pixels = buf[..info.buffer_size()]
        .chunks(channels)
        .map(|c| (c[0], c[1], c[2]))
        .collect();
    (info.width, info.height, pixels)
}

/// Pixels of each palette colour (within a small tolerance for anti-aliasing).
fn palette_counts(pixels: &[(u8, u8, u8)]) -> Vec<usize> {
    PALETTE
        .iter()
        .map(|&(r, g, b)| {
            pixels
                .iter()
                .filter(|&&(pr, pg, pb)| {
                    pr.abs_diff(r) <= 6 && pg.abs_diff(g) <= 6 && pb.abs_diff(b) <= 6
                })
                .count()
        })
        .collect()
}

fn assert_not_blank(pixels: &[(u8, u8, u8)], what: &str) {
    let background = pixels[0];
    let ink = pixels.iter().filter(|p| **p != background).count();
    assert!(
        ink * 100 > pixels.len(),
        "{what}: only {ink} of {} pixels drawn",
        pixels.len()
    );
}

#[test]
fn every_figure_is_a_valid_non_blank_png_and_svg_of_the_expected_size() {
    let dir = run_with_plots("field-6uav-3down");
    for (name, size) in [
        ("trajectories-3d", (1200, 900)),
        ("trajectories-top", (1200, 900)),
        ("formation-error", (1200, 600)),
        ("altitude", (1200, 600)),
    ] {
        let png = dir.path().join(format!("{name}.png"));
        let (w, h, pixels) = decode_png(&png);
        assert_eq!((w, h), size, "{name}.png");
        assert_not_blank(&pixels, name);
        if name.starts_with("trajectories") || name == "altitude" {
            let counts = palette_counts(&pixels);
            assert!(
                counts[..6].iter().all(|&n| n > 50),
                "{name}: each of the 6 members drawn in its colour: {counts:?}"
            );
        }
        let svg = std::fs::read_to_string(dir.path().join(format!("{name}.svg"))).unwrap();
        assert!(svg.starts_with("<svg"), "{name}.svg");
        assert!(
            svg.contains(&format!("width=\"{}\"", size.0))
                && svg.contains(&format!("height=\"{}\"", size.1)),
            "{name}.svg size"
        );
        assert!(svg.trim_end().ends_with("</svg>"), "{name}.svg is complete");
        assert!(
            svg.matches("<polyline").count() + svg.matches("<path").count() > 10,
            "{name}.svg has drawing"
        );
        assert!(svg.contains("field-6uav-3down"), "{name}.svg has its title");
    }
}

#[test]
fn a_tasks_route_and_numbered_waypoints_are_drawn_and_a_patrol_is_titled_so() {
    let dir = run_with_plots("patrol-route");
    for view in ["top", "3d"] {
        let svg = std::fs::read_to_string(dir.path().join(format!("trajectories-{view}.svg")));
        let svg = svg.unwrap();
        assert!(
            svg.contains("patrol (4)") && svg.contains("patrolled"),
            "{view}"
        );
        // The four waypoints' numbers, in the target's green.
        let numbers: Vec<&str> = svg
            .split("<text")
            .filter(|t| t.contains("fill=\"#00963C\""))
            .filter_map(|t| t.split('>').nth(1))
            .map(|t| t.split('<').next().unwrap().trim())
            .collect();
        assert_eq!(numbers, ["0", "1", "2", "3"], "{view}");
    }
}

#[test]
fn a_scan_draws_its_coverage_map_in_the_green_seen_and_red_missed() {
    let dir = run_with_plots("scan-field");
    let (w, h, pixels) = decode_png(&dir.path().join("coverage.png"));
    assert_eq!((w, h), (1200, 900));
    let count = |(r, g, b): (u8, u8, u8)| {
        let near = |p: &&(u8, u8, u8)| {
            p.0.abs_diff(r) <= 8 && p.1.abs_diff(g) <= 8 && p.2.abs_diff(b) <= 8
        };
        pixels.iter().filter(near).count()
    };
    // TARGET (0, 150, 60) at 35 % on white, FAULT (200, 0, 0) at 80 %.
    let seen = count((166, 218, 185));
    let missed = count((211, 51, 51));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("metrics.json")).unwrap())
            .unwrap();
    let fraction = m["task"]["coverage"]["fraction"].as_f64().unwrap();
    // The map's share of green among its cells is the metric's, within the legend's swatches
    // and the anti-aliased edges.
    let drawn = seen as f64 / (seen + missed) as f64;
    assert!(
        (drawn - fraction).abs() < 0.02,
        "{drawn} drawn, {fraction} measured"
    );
    let svg = std::fs::read_to_string(dir.path().join("coverage.svg")).unwrap();
    assert!(
        svg.contains("free, missed") && svg.contains("coverage"),
        "legend and title"
    );
    // A run without a scan draws no coverage map.
    assert!(
        !run_with_plots("paper-5uav")
            .path()
            .join("coverage.png")
            .exists()
    );
}

#[test]
fn compare_draws_both_runs_on_one_sheet() {
    let dir = tempfile::tempdir().unwrap();
    let o = echelon(&[
        "compare",
        "leader-loss",
        "--out",
        dir.path().to_str().unwrap(),
        "--plot",
    ]);
    assert!(o.status.success(), "{o:?}");
    let (w, h, pixels) = decode_png(&dir.path().join("compare.png"));
    assert_eq!((w, h), (2000, 1500));
    assert_not_blank(&pixels, "compare");
    assert!(
        dir.path().join("lt/trajectories-top.png").exists()
            && dir.path().join("vlt/altitude.svg").exists()
    );
}

#[test]
fn plot_reads_the_run_directory_and_rejects_a_bad_one() {
    let dir = tempfile::tempdir().unwrap();
    let o = echelon(&["run", "paper-5uav", "--out", dir.path().to_str().unwrap()]);
    assert!(o.status.success());
    assert!(
        echelon(&["plot", dir.path().to_str().unwrap()])
            .status
            .success()
    );
    assert!(dir.path().join("trajectories-3d.svg").exists());
    std::fs::write(
        dir.path().join("trajectory.csv"),
        "iteration,phase\n1,flight\n",
    )
    .unwrap();
    let bad = echelon(&["plot", dir.path().to_str().unwrap()]);
    assert_eq!(bad.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("trajectory.csv"),
        "{bad:?}"
    );
}

#[test]
fn a_run_recorded_every_kth_iteration_is_plotted_and_replayed_at_its_iterations() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let o = echelon(&[
        "run",
        "field-6uav-3down",
        "--record-every",
        "7",
        "--out",
        out,
    ]);
    assert!(o.status.success(), "{o:?}");
    let data = echelon_viz::RunData::load(dir.path()).unwrap();
    let last = data.last_iteration_recorded();
    assert!(data.iterations.iter().all(|&i| i % 7 == 0 || i == last));
    assert!(data.rows() < last as usize / 6, "decimated");
    // Row at an iteration: the last recorded at or before it.
    assert_eq!(data.iterations[data.row_at(20)], 14);
    let plotted = echelon(&["plot", out]);
    assert!(plotted.status.success(), "{plotted:?}");
    assert!(dir.path().join("formation-error.png").exists());
    // Into a directory not made yet, as `run --out` writes (it had failed).
    let page = dir.path().join("pages").join("page.html");
    let o = echelon(&["replay", out, "-o", page.to_str().unwrap()]);
    assert!(o.status.success(), "{o:?}");
    let html = std::fs::read_to_string(&page).unwrap();
    let frames = html.split("\"frames\":[").nth(1).unwrap();
    let frames = &frames[..frames.find(']').unwrap()];
    assert!(
        frames.starts_with("0,7,14,"),
        "frames named by their iterations"
    );
    assert!(frames.ends_with(&format!(",{last}")), "{frames}");
}

#[test]
fn no_progress_bar_when_stderr_is_not_a_terminal() {
    let dir = tempfile::tempdir().unwrap();
    let o = echelon(&[
        "run",
        "field-6uav-2down",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(o.status.success());
    assert!(
        o.stderr.is_empty(),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn chromium() -> Option<PathBuf> {
    [
        "/usr/bin/chromium",
        "/usr/bin/chromium-browser",
        "/usr/bin/google-chrome",
    ]
    .iter()
    .map(PathBuf::from)
    .find(|p| p.exists())
}

/// The browser, or `None` (the test skips, saying so) off CI: `.ci/run` installs Debian's
/// chromium, so CI always runs the browser tests.
fn browser() -> Option<PathBuf> {
    let found = chromium();
    if found.is_none() {
        assert!(
            std::env::var_os("CI").is_none(),
            "chromium is missing on CI"
        );
        eprintln!("skipped: no chromium on this machine (apt-get install chromium)");
    }
    found
}

fn headless(browser: &Path, profile: &Path, extra: &[&str], url: &str) -> std::process::Output {
    let mut cmd = Command::new(browser);
    cmd.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
        "--window-size=1200,800",
    ])
    .arg(format!("--user-data-dir={}", profile.display()))
    .args(extra)
    .arg(url);
    cmd.output().expect("chromium runs")
}

#[test]
fn the_replay_page_renders_the_members_in_a_real_browser_without_errors() {
    let Some(browser) = browser() else {
        return;
    };
    let dir = run_with_plots("field-6uav-3down");
    let page = dir.path().join("page.html");
    let o = echelon(&[
        "replay",
        dir.path().to_str().unwrap(),
        "-o",
        page.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{o:?}");
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "self-contained: no network"
    );
    let url = format!("file://{}#t=150", page.display());

    let dom = headless(
        &browser,
        &dir.path().join("profile-a"),
        &["--dump-dom"],
        &url,
    );
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains("data-rendered=\"1\""),
        "the page did not finish rendering:\n{}",
        &dom[..dom.len().min(2000)]
    );
    assert!(
        !dom.contains("data-errors="),
        "JavaScript errors: {}",
        dom.split("<pre id=\"errors\"").nth(1).unwrap_or("")
    );
    assert!(
        dom.contains("data-iteration=\"150\""),
        "opened at the chosen iteration"
    );
    assert!(dom.contains("iteration <b>150</b>"), "the readout shows it");

    let shot = dir.path().join("shot.png");
    let o = headless(
        &browser,
        &dir.path().join("profile-b"),
        &[&format!("--screenshot={}", shot.display())],
        &url,
    );
    assert!(
        shot.exists(),
        "no screenshot: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let (w, h, pixels) = decode_png(&shot);
    assert_eq!((w, h), (1200, 800));
    assert_not_blank(&pixels, "replay screenshot");
    // At iteration 150 all six members fly: each shows as a disc of its palette colour (the
    // legend's swatches are smaller than that).
    let counts = palette_counts(&pixels);
    for (i, n) in counts[..6].iter().enumerate() {
        assert!(*n > 120, "member {i} not visible in its colour: {counts:?}");
    }
}

#[test]
fn the_replay_pages_of_the_tasks_show_them_without_errors() {
    let Some(browser) = browser() else {
        return;
    };
    for (name, legend, ending) in [
        ("patrol-route", "□</span> patrol", "· patrolled"),
        (
            "pursue-target",
            "▲</span> the target on its path",
            "· escorted",
        ),
        ("scan-field", "□</span> scan", "· arrived"),
        ("geofenced-city", "dashed prisms: geofences", "· arrived"),
        ("timed-plan", "pop-up obstacles</span> appear", "· arrived"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().to_str().unwrap();
        assert!(echelon(&["run", name, "--out", out]).status.success());
        let page = dir.path().join("page.html");
        let o = echelon(&["replay", out, "-o", page.to_str().unwrap()]);
        assert!(o.status.success(), "{o:?}");
        let url = format!("file://{}#t=900", page.display());
        let dom = headless(&browser, &dir.path().join("profile"), &["--dump-dom"], &url);
        let dom = String::from_utf8_lossy(&dom.stdout);
        assert!(dom.contains("data-rendered=\"1\""), "{name}: not rendered");
        assert!(!dom.contains("data-errors="), "{name}: JavaScript errors");
        assert!(dom.contains(legend), "{name}: the legend names the task");
        assert!(
            dom.contains(ending),
            "{name}: the heading says how it ended"
        );
    }
}

/// A run finished before its first step (as `Mission.finish()` from Python leaves it) has one
/// row: the altitude figure's axis read a second row and `plot` panicked.
#[test]
fn a_run_of_one_row_is_plotted() {
    let dir = tempfile::tempdir().unwrap();
    let s = echelon::builtin::builtin("paper-6uav-3down")
        .unwrap()
        .unwrap();
    let s = echelon::Scenario::from_toml_str(&s.source, "paper-6uav-3down.toml").unwrap();
    let run = echelon::Mission::new(s).unwrap().finish();
    let write = |name: &str, f: &dyn Fn(&mut Vec<u8>) -> std::io::Result<()>| {
        let mut bytes = Vec::new();
        f(&mut bytes).unwrap();
        std::fs::write(dir.path().join(name), bytes).unwrap();
    };
    write("trajectory.csv", &|w| {
        echelon::output::write_trajectory(&run, w)
    });
    write("events.csv", &|w| echelon::output::write_events(&run, w));
    write("metrics.json", &|w| echelon::output::write_metrics(&run, w));
    write("scenario.toml", &|w| {
        std::io::Write::write_all(w, run.scenario.source.as_bytes())
    });
    let o = echelon(&["plot", dir.path().to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success() && !stderr.contains("panicked"),
        "{stderr}"
    );
}
