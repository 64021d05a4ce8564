//! A large swarm in subswarms, with random crashes repaired in their subswarm: its formation
//! error and recoveries recomputed from its files.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::{close, dist, echelon, read_trajectory, workspace};

/// A large swarm's formations from `events.csv`: full `slots=` lists, and repairs that list only
/// what changed (`… without <ids>; slots=m:dx:dy:s …`). For each formation: member → (slot,
/// subswarm), and each member's neighbours, rebuilt by the documented rule (the 8 slots of its
/// subswarm nearest its own, ties by member number) for the members a repair lists.
type Formation = BTreeMap<usize, ([f64; 2], usize)>;

fn read_large_formations(dir: &Path) -> Vec<(u64, Formation, BTreeMap<usize, Vec<usize>>)> {
    let text = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    let mut out: Vec<(u64, Formation, BTreeMap<usize, Vec<usize>>)> = Vec::new();
    for l in text.lines().skip(1) {
        let c: Vec<&str> = l.splitn(4, ',').collect();
        if c[1] != "reformation" {
            continue;
        }
        let detail = c[3].trim_matches('"');
        let (mut slots, mut graph) = match out.last() {
            Some((_, s, g)) if detail.contains(", without ") => (s.clone(), g.clone()),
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
        for &(m, o, s) in &listed {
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
    // 320 UAVs in 20 subswarms; 16 crashes at random in flight, each repaired in its subswarm.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("subswarms.toml");
    let base = workspace().join("crates/echelon/tests/data/subswarms-320.toml");
    let text = std::fs::read_to_string(base).unwrap()
        + "\n[[faults]]\nrandom = { count = 16, kind = \"crash\", window = [300, 500] }\n";
    std::fs::write(&file, text).unwrap();
    let out = dir.path().join("run");
    let output = echelon(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{output:?}");
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let (rows, _, leader) = read_trajectory(&out);
    let formations = read_large_formations(&out);
    assert!(formations.len() > 1, "repairs in the events");
    let last = rows.keys().map(|k| k.0).max().unwrap();
    let errors: Vec<f64> = (0..=last)
        .map(|t| {
            let (_, slots, graph) = formations.iter().rev().find(|f| f.0 <= t).unwrap();
            let vl = leader[&t];
            let active = |m: usize| slots.contains_key(&m) && rows[&(t, m)].status == "active";
            let worst = slots
                .iter()
                .filter(|(m, _)| active(**m))
                .map(|(&i, &(o, _))| {
                    let x = rows[&(t, i)].x;
                    let mut terms =
                        vec![((o[0].powi(2) + o[1].powi(2)).sqrt() - dist(x, vl)).abs()];
                    for &j in graph[&i].iter().filter(|&&j| active(j)) {
                        let oj = slots[&j].0;
                        let d = ((o[0] - oj[0]).powi(2) + (o[1] - oj[1]).powi(2)).sqrt();
                        terms.push((d - dist(x, rows[&(t, j)].x)).abs());
                    }
                    terms.iter().sum::<f64>() / terms.len() as f64
                })
                .fold(0.0, f64::max);
            100.0 * worst / 1.5
        })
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
    // Each fault recovers at the first row, from the repair after its detection, with E < 2 %.
    let faults = metrics["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 16);
    for f in faults {
        let reformed = f["reformed"].as_u64().unwrap();
        let recovered = (reformed..=last).find(|&t| errors[t as usize] < 2.0);
        assert_eq!(f["recovered"].as_u64(), recovered, "{f}");
    }
}
