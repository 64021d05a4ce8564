//! `echelon ablate`: one row per variant, each recomputed here from the runs it lists.

mod common;

use common::echelon;

#[test]
fn ablate_table_recomputes_from_its_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let o = echelon(&[
        "ablate",
        "field-6uav-3down",
        "--seeds",
        "4",
        "--variants",
        "default,paper-potential",
        "--variant",
        "fast: params.lambda = 0.2; params.rho = 0.2",
        "--out",
        out,
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |name: &str| -> Vec<Vec<String>> {
        let text = std::fs::read_to_string(dir.path().join(name)).unwrap();
        text.lines()
            .skip(1)
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect()
    };
    let (table, runs) = (read("ablate.csv"), read("runs.csv"));
    let names: Vec<&str> = table.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(names, ["default", "paper-potential", "fast"]);
    for row in &table {
        let mine: Vec<&Vec<String>> = runs.iter().filter(|r| r[0] == row[0]).collect();
        assert_eq!(mine.len(), 4);
        let arrived = mine.iter().filter(|r| r[2] == "true").count();
        assert_eq!(row[2], arrived.to_string(), "{}", row[0]);
        let sum = |k: usize| {
            mine.iter()
                .map(|r| r[k].parse::<u64>().unwrap())
                .sum::<u64>()
        };
        assert_eq!(row[11], sum(8).to_string(), "collisions of {}", row[0]);
        assert_eq!(row[12], sum(9).to_string(), "singular terms of {}", row[0]);
        // Nearest-rank median of the arrivals' flight iterations.
        let mut flights: Vec<u64> = mine
            .iter()
            .filter(|r| r[2] == "true")
            .map(|r| r[4].parse().unwrap())
            .collect();
        flights.sort_unstable();
        let rank = ((flights.len() as f64 * 0.5).ceil() as usize).checked_sub(1);
        let expect = rank
            .and_then(|k| flights.get(k))
            .map_or("-".to_string(), |f| f.to_string());
        assert_eq!(row[5], expect, "flight p50 of {}", row[0]);
    }
    // λ doubled flies the same path in about half the iterations.
    let p50 = |r: &Vec<String>| r[5].parse::<f64>().unwrap();
    assert!(p50(&table[2]) < 0.6 * p50(&table[0]));
}
