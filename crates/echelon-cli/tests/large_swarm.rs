//! A large swarm in subswarms, with random crashes repaired in their subswarm: its formation
//! error and recoveries recomputed from its files.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::{close, dist, echelon, read_trajectory, run_text, workspace};

/// A large swarm's formations from `events.csv`: full `slots=` lists, repairs that list only
/// what changed (`… without <ids>; slots=m:dx:dy:s …`), and a yielding ring's slides (`yield`
/// events, the slots that moved). For each formation: member → (slot, subswarm), and each
/// member's neighbours, rebuilt by the documented rule (the 8 slots of its subswarm nearest its
/// own, ties by member number) for the members a repair lists; a yield keeps them.
type Formation = BTreeMap<usize, ([f64; 2], usize)>;

fn read_large_formations(dir: &Path) -> Vec<(u64, Formation, BTreeMap<usize, Vec<usize>>)> {
    let text = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    let mut out: Vec<(u64, Formation, BTreeMap<usize, Vec<usize>>)> = Vec::new();
    for l in text.lines().skip(1) {
        let c: Vec<&str> = l.splitn(4, ',').collect();
        if c[1] != "reformation" && c[1] != "yield" {
            continue;
        }
        let slides = c[1] == "yield";
        let detail = c[3].trim_matches('"');
        let (mut slots, mut graph) = match out.last() {
            Some((_, s, g)) if slides || detail.contains(", without ") => (s.clone(), g.clone()),
            _ => Default::default(),
        };
        if let Some(gone) = detail.split("without ").nth(1) {
            for id in gone.split(';').next().unwrap().split_whitespace() {
                slots.remove(&id.parse().unwrap());
            }
        }
        let listed: Vec<(usize, [f64; 2], usize)> = detail
            .split("slots=")
            .nth(1)
            .unwrap()
            .split_whitespace()
            .map(|t| {
                let p: Vec<&str> = t.split(':').collect();
                assert_eq!(p.len(), 4, "{t}: a slot in subswarms names its subswarm");
                let v = |k: usize| p[k].parse::<f64>().unwrap();
                (p[0].parse().unwrap(), [v(1), v(2)], p[3].parse().unwrap())
            })
            .collect();
        for &(m, o, s) in &listed {
            slots.insert(m, (o, s));
        }
        for &(m, o, s) in listed.iter().filter(|_| !slides) {
            let d = |j: usize| {
                ((slots[&j].0[0] - o[0]).powi(2) + (slots[&j].0[1] - o[1]).powi(2)).sqrt()
            };
            let mut near: Vec<usize> = slots
                .iter()
                .filter(|(j, (_, g))| **j != m && *g == s)
                .map(|(j, _)| *j)
                .collect();
            near.sort_by(|&a, &b| d(a).total_cmp(&d(b)).then(a.cmp(&b)));
            near.truncate(8);
            graph.insert(m, near);
        }
        out.push((c[0].parse().unwrap(), slots, graph));
    }
    out
}

#[test]
fn a_large_swarms_formation_error_is_recomputed_from_its_files() {
    recomputed(false);
}

#[test]
fn a_yielding_large_swarms_formation_error_is_recomputed_from_its_files() {
    recomputed(true);
}

/// 320 UAVs in 20 subswarms past two columns; 16 crashes at random in flight, each repaired in
/// its subswarm; with `yields`, the rings yield round the columns.
fn recomputed(yields: bool) {
    let dir = tempfile::tempdir().unwrap();
    let base = workspace().join("crates/echelon/tests/data/subswarms-320.toml");
    let mut text = std::fs::read_to_string(base).unwrap()
        + "\n[[faults]]\nrandom = { count = 16, kind = \"crash\", window = [300, 500] }\n";
    if yields {
        text = text.replace("[formation]\n", "[formation]\nyield = true\n");
    }
    let out = run_text(dir.path(), "run", &text);
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let (rows, _, leader) = read_trajectory(&out);
    let formations = read_large_formations(&out);
    assert!(formations.len() > 1, "repairs in the events");
    let events = std::fs::read_to_string(out.join("events.csv")).unwrap();
    let slides = events.lines().filter(|l| l.contains(",yield,")).count();
    assert_eq!(slides > 0, yields, "{slides} yields");
    let last = rows.keys().map(|k| k.0).max().unwrap();
    // Every active formation member's φ (map units) and subswarm, row by row.
    let phis: Vec<BTreeMap<usize, (f64, usize)>> = (0..=last)
        .map(|t| {
            let (_, slots, graph) = formations.iter().rev().find(|f| f.0 <= t).unwrap();
            let vl = leader[&t];
            let active = |m: usize| slots.contains_key(&m) && rows[&(t, m)].status == "active";
            slots
                .iter()
                .filter(|(m, _)| active(**m))
                .map(|(&i, &(o, s))| {
                    let x = rows[&(t, i)].x;
                    let mut terms =
                        vec![((o[0].powi(2) + o[1].powi(2)).sqrt() - dist(x, vl)).abs()];
                    for &j in graph[&i].iter().filter(|&&j| active(j)) {
                        let oj = slots[&j].0;
                        let d = ((o[0] - oj[0]).powi(2) + (o[1] - oj[1]).powi(2)).sqrt();
                        terms.push((d - dist(x, rows[&(t, j)].x)).abs());
                    }
                    (i, (terms.iter().sum::<f64>() / terms.len() as f64, s))
                })
                .collect()
        })
        .collect();
    let errors: Vec<f64> = (phis.iter())
        .map(|row| 100.0 * row.values().map(|v| v.0).fold(0.0, f64::max) / 1.5)
        .collect();
    let flight: Vec<f64> = (1..=last)
        .filter(|&t| rows[&(t, 0)].phase == "flight")
        .map(|t| errors[t as usize])
        .collect();
    let fe = &metrics["formation_error"];
    let mean = flight.iter().sum::<f64>() / flight.len() as f64;
    assert!(
        close(fe["final_pct"].as_f64().unwrap(), errors[last as usize]),
        "{fe}"
    );
    assert!(
        close(fe["mean_flight_pct"].as_f64().unwrap(), mean),
        "{fe} vs {mean}"
    );
    // Each fault recovers at the first row, from the repair after its detection, from which
    // E holds under 2 % for 10 rows (the default `recovery_hold`), or to the last row.
    let faults = metrics["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 16);
    for f in faults {
        let reformed = f["reformed"].as_u64().unwrap();
        let held = |s: u64| (s..=last.min(s + 9)).all(|t| errors[t as usize] < 2.0);
        let recovered = (reformed..=last).find(|&s| held(s));
        assert_eq!(f["recovered"].as_u64(), recovered, "{f}");
    }
    let scenario: toml::Value =
        toml::from_str(&std::fs::read_to_string(out.join("scenario.toml")).unwrap()).unwrap();
    check_scale(&out, &metrics, &scenario, &rows, &phis);
    // The figure of the figures at scale, drawn from formation.csv.
    let plotted = echelon(&["plot", out.to_str().unwrap()]);
    assert!(plotted.status.success(), "{plotted:?}");
    let png = std::fs::read(out.join("formation-scale.png")).unwrap();
    assert!(
        png.starts_with(b"\x89PNG") && png.len() > 20_000,
        "{} bytes",
        png.len()
    );
}

/// The ⌈p n⌉-th smallest.
fn rank(mut v: Vec<f64>, p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 * p).ceil() as usize).clamp(1, v.len()) - 1]
}

/// `formation.csv` and `metrics.json`'s `scale` block recomputed from the members' φ: each row's
/// φ percentiles (by rank) and fraction under 2 % of ε_r, over all active members and over those
/// ε_r or more from every obstacle; then each loss's recovery in the subswarm its repair names,
/// and each subswarm's E outside its own windows (a loss unrepaired from its fault on, in its
/// member's subswarm; from the repair until that subswarm's E is under 2 %, in the repaired one).
fn check_scale(
    dir: &Path,
    metrics: &serde_json::Value,
    scenario: &toml::Value,
    rows: &common::Rows,
    phis: &[BTreeMap<usize, (f64, usize)>],
) {
    let obstacles = scenario["obstacles"].as_array().unwrap();
    let text = std::fs::read_to_string(dir.join("formation.csv")).unwrap();
    let num = |v: &str| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.parse().unwrap()
        }
    };
    let same = |a: f64, b: f64| (a.is_nan() && b.is_nan()) || close(a, b);
    let mut flight = Vec::new();
    for (t, line) in text.lines().skip(1).enumerate() {
        let c: Vec<&str> = line.split(',').collect();
        assert_eq!(c[0].parse::<usize>().unwrap(), t);
        let all: Vec<f64> = phis[t].values().map(|v| v.0).collect();
        let away: Vec<f64> = (phis[t].iter())
            .filter(|(m, _)| {
                let x = rows[&(t as u64, **m)].x;
                obstacles
                    .iter()
                    .all(|o| common::surface_distance(o, x) >= 1.5)
            })
            .map(|(_, v)| v.0)
            .collect();
        let within = |v: &[f64]| {
            let n = v.iter().filter(|&&p| p / 1.5 < 0.02).count();
            if v.is_empty() {
                f64::NAN
            } else {
                n as f64 / v.len() as f64
            }
        };
        let pct = |v: f64| 100.0 * v / 1.5;
        let expected = [
            all.len() as f64,
            pct(rank(all.clone(), 0.5)),
            pct(rank(all.clone(), 0.95)),
            pct(all.iter().copied().fold(0.0, f64::max)),
            within(&all),
            away.len() as f64,
            pct(rank(away.clone(), 0.95)),
            within(&away),
        ];
        for (k, want) in expected.iter().enumerate() {
            assert!(
                same(num(c[k + 2]), *want),
                "row {t} column {}: {} vs {want}",
                k + 2,
                c[k + 2]
            );
        }
        if c[1] == "flight" {
            flight.push(expected);
        }
    }
    let k = &metrics["scale"];
    let col = |i: usize| {
        flight
            .iter()
            .map(|r| r[i])
            .filter(|v| !v.is_nan())
            .collect::<Vec<_>>()
    };
    for (key, want) in [
        ("in_formation_median", rank(col(4), 0.5)),
        (
            "in_formation_min",
            col(4).into_iter().fold(f64::NAN, f64::min),
        ),
        ("phi_p95_median_pct", rank(col(2), 0.5)),
        ("away_phi_p95_median_pct", rank(col(6), 0.5)),
        (
            "away_phi_p95_max_pct",
            col(6).into_iter().fold(f64::NAN, f64::max),
        ),
    ] {
        assert!(
            close(k[key].as_f64().unwrap(), want),
            "{key}: {} vs {want}",
            k[key]
        );
    }
    assert_eq!(k["flight_rows"].as_u64(), Some(flight.len() as u64));

    // Each subswarm's own E at each row, percent.
    let labels = phis[0].values().map(|v| v.1).max().unwrap() + 1;
    let own = |t: usize, s: usize| {
        100.0
            * (phis[t].values())
                .filter(|v| v.1 == s)
                .map(|v| v.0)
                .fold(0.0, f64::max)
            / 1.5
    };
    let events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    let reformations: Vec<(usize, String)> = (events.lines().skip(1))
        .map(|l| l.splitn(4, ',').collect::<Vec<_>>())
        .filter(|c| c[1] == "reformation")
        .map(|c| (c[0].parse().unwrap(), c[3].to_string()))
        .collect();
    let mut windows = vec![Vec::new(); labels];
    let mut recoveries = Vec::new();
    for f in metrics["faults"].as_array().unwrap() {
        let at = f["iteration"].as_u64().unwrap() as usize;
        let reformed = f["reformed"].as_u64().unwrap() as usize;
        let struck_in = phis[at - 1][&(f["uav"].as_u64().unwrap() as usize)].1;
        // The repair of the member's subswarm, or of the one it merged into, at the detection
        // (none for a subswarm left empty: its own number).
        let repaired = |detail: &str| -> Vec<usize> {
            (detail.split("subswarm ").skip(1))
                .map(|p| p.split([',', ';', ' ']).next().unwrap().parse().unwrap())
                .collect()
        };
        let s = (reformations.iter())
            .filter(|r| r.0 == reformed)
            .map(|r| repaired(&r.1))
            .find(|ids| ids.contains(&struck_in))
            .map_or(struck_in, |ids| ids[0]);
        assert_eq!(f["subswarm"].as_u64(), Some(s as u64), "{f}");
        let recovered = (reformed..phis.len()).find(|&t| own(t, s) < 2.0);
        assert_eq!(
            f["subswarm_recovered"].as_u64(),
            recovered.map(|r| r as u64),
            "{f}"
        );
        windows[struck_in].push((at, reformed));
        windows[s].push((reformed, recovered.unwrap_or(usize::MAX)));
        recoveries.extend(recovered.map(|r| (r - reformed) as f64));
    }
    let worst: Vec<f64> = (0..labels)
        .map(|s| {
            (0..phis.len())
                .filter(|&t| rows[&(t as u64, 0)].phase == "flight")
                .filter(|&t| !windows[s].iter().any(|&(a, b)| t >= a && t < b))
                .map(|t| own(t, s))
                .fold(f64::NAN, f64::max)
        })
        .filter(|w| !w.is_nan())
        .collect();
    let sub = &k["subswarms"];
    assert_eq!(sub["count"].as_u64(), Some(labels as u64));
    for (key, want) in [
        (
            "error_outside_recovery_worst_pct",
            worst.iter().copied().fold(f64::NAN, f64::max),
        ),
        (
            "error_outside_recovery_median_pct",
            rank(worst.clone(), 0.5),
        ),
        ("recovery_median", rank(recoveries.clone(), 0.5)),
        (
            "recovery_max",
            recoveries.iter().copied().fold(f64::NAN, f64::max),
        ),
    ] {
        assert!(
            close(sub[key].as_f64().unwrap(), want),
            "{key}: {} vs {want}",
            sub[key]
        );
    }
}

/// A large swarm stopped in gathering has no flight row for its figures at scale: the summary
/// prints dashes (it printed "NaN %"), and `metrics.json` holds nulls.
#[test]
fn a_large_swarm_that_never_flew_prints_dashes_not_nan() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(workspace().join("scenarios/swarm-50.toml"))
        .unwrap()
        .replace("count = 50", "count = 70")
        .replace("max_iterations = 4000", "max_iterations = 12")
        .replace("window = [500, 900]", "window = [2, 4]");
    let file = dir.path().join("short.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.path().join("out");
    let o = echelon(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("at scale (flight): in formation median – %"),
        "{stdout}"
    );
    assert!(!stdout.contains("NaN"), "{stdout}");
}
