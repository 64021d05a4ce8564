//! One test per rejection of SPEC 5: each names the file, the key and the reason, and nothing
//! is built from the file. Where in the file an error points (lines, tables, entries) is
//! `error_location.rs`.

mod common;

use common::{GOOD, assert_rejects, reject};
use echelon::Scenario;

#[test]
fn the_reference_file_is_accepted() {
    let s = Scenario::from_toml_str(GOOD, "good.toml").unwrap();
    assert_eq!(s.count, 3);
    assert_eq!(s.obstacles.len(), 2);
}

#[test]
fn unknown_key() {
    assert_rejects(
        &GOOD.replace("lambda = 0.1", "lamda = 0.1"),
        "params.lamda",
        "unknown field `lamda`",
    );
    assert_rejects(
        &GOOD.replace("tolerance = 0.1", "tolerance = 0.1\ncolour = 3"),
        "target.colour",
        "unknown field",
    );
}

#[test]
fn wrong_type() {
    assert_rejects(
        &GOOD.replace("lambda = 0.1", "lambda = \"fast\""),
        "params.lambda",
        "invalid type",
    );
    assert_rejects(
        &GOOD.replace("count = 3", "count = 3.5"),
        "swarm.count",
        "invalid type",
    );
}

#[test]
fn nan_number() {
    assert_rejects(
        &GOOD.replace("lambda = 0.1", "lambda = nan"),
        "params.lambda",
        "finite",
    );
    assert_rejects(
        &GOOD.replace("radius = 1.0", "radius = nan"),
        "obstacles[1].radius",
        "finite",
    );
}

#[test]
fn infinite_number() {
    assert_rejects(
        &GOOD.replace(
            "position = [24.0, 20.0, 5.0]",
            "position = [inf, 20.0, 5.0]",
        ),
        "target.position[0]",
        "finite",
    );
    assert_rejects(
        &GOOD.replace("lambda = 0.1", "lambda = -inf"),
        "params.lambda",
        "finite",
    );
}

#[test]
fn non_positive_radius() {
    assert_rejects(
        &GOOD.replace("radius = 2.0", "radius = 0.0"),
        "obstacles[0].radius",
        "positive",
    );
    assert_rejects(
        &GOOD.replace("radius = 1.0", "radius = -1.0"),
        "obstacles[1].radius",
        "positive",
    );
}

#[test]
fn non_positive_spacing() {
    assert_rejects(
        &GOOD.replace("spacing = 1.5", "spacing = 0.0"),
        "formation.spacing",
        "positive",
    );
    assert_rejects(
        &GOOD.replace("spacing = 1.5", "spacing = -2.0"),
        "formation.spacing",
        "positive",
    );
}

#[test]
fn zero_count() {
    assert_rejects(
        &GOOD
            .replace("count = 3", "count = 0")
            .replace("uav = 2", "uav = 0"),
        "swarm.count",
        "at least 1",
    );
}

#[test]
fn spawn_inside_an_obstacle() {
    let explicit = GOOD.replace(
        "spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }",
        "positions = [[0.0, 0.0, 1.0], [10.5, 9.0, 4.0], [3.0, 3.0, 1.0]]",
    );
    assert_rejects(&explicit, "swarm.positions[1]", "inside obstacles[0]");
    // A spawn box entirely inside an obstacle cannot hold any member.
    let boxed = GOOD.replace(
        "min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0]",
        "min = [9.5, 8.5, 1.0], max = [10.5, 9.5, 3.0]",
    );
    assert_rejects(&boxed, "swarm.spawn", "cannot place member 0");
}

#[test]
fn target_inside_an_obstacle() {
    assert_rejects(
        &GOOD.replace(
            "position = [24.0, 20.0, 5.0]",
            "position = [18.0, 14.0, 5.5]",
        ),
        "target.position",
        "inside obstacles[1]",
    );
}

#[test]
fn fault_naming_a_missing_uav() {
    assert_rejects(
        &GOOD.replace("uav = 2", "uav = 3"),
        "faults[0].uav",
        "there are 3",
    );
}

#[test]
fn other_rejections_name_their_key() {
    let cases = [
        (GOOD.replace("algorithm = \"vlt\"", "algorithm = \"boids\""), "algorithm", "unknown variant"),
        (GOOD.replace("shape = \"auto\"", "shape = \"star\""), "formation.shape", "unknown variant"),
        (GOOD.replace("shape = \"auto\"", "shape = \"custom\""), "formation.offsets", "required"),
        (GOOD.replace("kind = \"crash\"", "kind = \"explode\""), "faults[0].kind", "unknown variant"),
        (GOOD.replace("kind = \"sphere\"", "kind = \"torus\""), "obstacles[1].kind", "unknown variant"),
        (GOOD.replace("height = 12.0", "height = 12.0\ncenter = [1.0, 1.0, 1.0]"), "obstacles[0].center", "not a key of a cylinder"),
        (GOOD.replace("at = 600", "at = 0"), "faults[0].at", "at least 1"),
        (GOOD.replace("at = 600\nuav = 2\nkind = \"crash\"", "random = { count = 4, kind = \"crash\", window = [10, 20] }"), "faults[0].random.count", "each UAV fails at most once"),
        // The count that overruns the swarm is named, not the array: a named fault and
        // three drawn ones for three UAVs are one too many, and the draw says so.
        (GOOD.replace("kind = \"crash\"", "kind = \"crash\"\n[[faults]]\nrandom = { count = 3, kind = \"crash\", window = [10, 20] }"), "faults[1].random.count", "1 named, 3 drawn"),
        (GOOD.replace("at = 600\nuav = 2\nkind = \"crash\"", "random = { count = 1, kind = \"crash\", window = [30, 20] }"), "faults[0].random.window", "from ≤ to"),
        (GOOD.replace("lambda = 0.1", "error_threshold = 2.0"), "params.error_threshold", "fraction"),
        (GOOD.replace("lambda = 0.1", "heartbeat_timeout = 0"), "params.heartbeat_timeout", "at least 1"),
        (GOOD.replace("lambda = 0.1", "recovery_hold = 0"), "params.recovery_hold", "at least 1"),
        (GOOD.replace("min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0]", "min = [7.0, 0.0, 0.0], max = [6.0, 6.0, 3.0]"), "swarm.spawn", "must not exceed"),
        (GOOD.replace("[[obstacles]]\nkind = \"sphere\"", "[[obstacles]]\nkind = \"box\"\nmin = [1.0, 1.0, 1.0]\nmax = [1.0, 2.0, 2.0]\n[[obstacles]]\nkind = \"sphere\""), "obstacles[1].max", "positive size"),
        (GOOD.replace("count = 3", "count = 3\nleader = 5"), "swarm.leader", "there are 3"),
        (GOOD.replace("name = \"good\"", "name = \"good\"\nname = \"twice\""), "name", "duplicate key"),
        (GOOD.replace("count = 3", "count = 18446744073709551615"), "swarm.count", "at most"),
        (GOOD.replace("spacing = 1.5", "spacing = 0.15"), "formation.spacing", "safety distance"),
        // Just above two body radii validated, and members touched in gathering.
        (GOOD.replace("spacing = 1.5", "spacing = 0.21"), "formation.spacing", "safety distance"),
        // Above the safety distance but below contact plus a step: a member that stopped
        // unforeseen (held by its silent neighbour ahead) was run into by the one behind,
        // 0.251 apart coming to 0.151 (found by flying generated scenarios).
        (GOOD.replace("spacing = 1.5", "spacing = 0.29"), "formation.spacing", "contact plus a step"),
        (GOOD.replace("kind = \"crash\"", "kind = \"crash\"\nlie = \"pull\""), "faults[0].lie", "only for kind"),
        (GOOD.replace("lambda = 0.1", "lambda = 0.1\n[comm]\nnoise = -1.0"), "comm.noise", "standard deviation"),
        // Found by flying generated scenarios: a fixed list took its first numbers and dropped
        // the rest without a word.
        (GOOD.replace("base = [10.0, 9.0]", "base = [10.0, 9.0, 2.0]"), "obstacles[0].base", "expected 2 numbers"),
        (GOOD.replace("position = [24.0, 20.0, 5.0]", "position = [24.0, 20.0, 5.0, 1.0]"), "target.position", "expected 3 numbers"),
        (GOOD.replace("center = [18.0, 14.0, 5.0]", "center = [18.0, 14.0]"), "obstacles[1].center", "expected 3 numbers"),
        (GOOD.replace("position = [24.0, 20.0, 5.0]", "position = [24.0, 20.0, -5.0]"), "target.position", "below the ground"),
        // Found by flying generated scenarios (a second time): a random fault's window of three
        // numbers lost its third; a hold past the end panicked sizing its records; an escort
        // offset took the swarm underground.
        (GOOD.replace("at = 600\nuav = 2\nkind = \"crash\"", "random = { count = 1, kind = \"crash\", window = [10, 20, 30] }"), "faults[0].random.window", "expected 2 numbers"),
        (GOOD.replace("lambda = 0.1", "recovery_hold = 4611686018427387904"), "params.recovery_hold", "at most params.max_iterations"),
        // A spawn underground validated (the swarm climbed out of the ground).
        (GOOD.replace("min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0]", "min = [0.0, 0.0, -3.0], max = [6.0, 6.0, 3.0]"), "swarm.spawn.min", "below the ground"),
        (GOOD.replace("spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }", "positions = [[0.0, 0.0, 0.0], [2.0, 0.0, -3.0], [4.0, 0.0, 0.0]]"), "swarm.positions[1]", "below the ground"),
        (GOOD.replace("[target]\nposition = [24.0, 20.0, 5.0]\ntolerance = 0.1", "[mission]\ntask = \"pursue\"\npath = [[30.0, 0.0, 5.0], [30.0, 10.0, 5.0]]\nspeed = 0.05\nuntil = 500\noffset = [0.0, 0.0, -8.0]"), "mission.offset", "below the ground"),
        // λ = 50 jumped the swarm through an obstacle between two rows.
        (GOOD.replace("lambda = 0.1", "lambda = 50"), "params.lambda", "beyond the sensing range"),
        (GOOD.replace("lambda = 0.1", "lambda = 1"), "params.max_step", "3λ unless given"),
        (GOOD.replace("lambda = 0.1", "max_step = 2"), "params.max_step", "beyond the sensing range"),
        (GOOD.replace("shape = \"auto\"", "shape = \"custom\"\noffsets = [[0.0, 0.0], [0.22, 0.0], [1.0, 0.0]]"), "formation.offsets[1]", "safety distance"),
        // W-MSR cannot outvote f liars among fewer than 3f + 1 (f = 1 here, of 3).
        (GOOD.replace("lambda = 0.1", "resilient = true\nresilient_f = 1"), "params.resilient_f", "at least 4 UAVs"),
        // Found by flying generated scenarios: a consensus window of 10⁹ iterations validated,
        // then aborted the run allocating it, and spans near 2⁶⁴ wrapped in the sums of spans.
        (GOOD.replace("lambda = 0.1", "error_horizon = 1000000000"), "params.error_horizon", "at most 100000"),
        (GOOD.replace("lambda = 0.1", "heartbeat_timeout = 18446744073709551615"), "params.heartbeat_timeout", "at most 100000"),
        (GOOD.replace("lambda = 0.1", "agreement_window = 100001"), "params.agreement_window", "at most 100000"),
        (GOOD.replace("lambda = 0.1", "lambda = 0.1\n[comm]\ndelay = 18446744073709551615\ndelay_jitter = 1"), "comm.delay", "above 1000"),
        // A target 10¹⁵ away validated, and planning its path ran for hours; a spacing of
        // 10³⁰⁰ overflowed every member's state at the first step.
        (GOOD.replace("position = [24.0, 20.0, 5.0]", "position = [1e15, 20.0, 5.0]"), "target.position[0]", "at most 1e9"),
        (GOOD.replace("spacing = 1.5", "spacing = 1e300"), "formation.spacing", "at most 1e9"),
    ];
    for (text, key, why) in cases {
        assert_rejects(&text, key, why);
    }
}

#[test]
fn a_spawn_box_too_small_for_the_count_is_reported_not_searched_for_hours() {
    // Found by the fuzzer: 2,000 members in a box that holds a few hundred took a quadratic
    // check per draw and 10,000 draws per member. Now the draws are bounded and each is checked
    // against its neighbours' cells only.
    let text = GOOD
        .replace("count = 3", "count = 20000")
        .replace("max = [6.0, 6.0, 3.0]", "max = [10.0, 10.0, 1.0]");
    let e = reject(&text);
    assert_eq!(e.key, "swarm.spawn", "{e}");
    assert!(e.reason.contains("cannot place member"), "{e}");
}

#[test]
fn a_subswarm_size_out_of_range() {
    for m in [1, 65] {
        let text = GOOD.replace("spacing = 1.5", &format!("spacing = 1.5\nsubswarm = {m}"));
        assert_rejects(
            &text,
            "formation.subswarm",
            "must be 0 (one flat formation) or 2 to 64",
        );
    }
    let lt = GOOD
        .replace("algorithm = \"vlt\"", "algorithm = \"lt\"")
        .replace("spacing = 1.5", "spacing = 1.5\nsubswarm = 16");
    assert_rejects(&lt, "formation.subswarm", "only for algorithm = \"vlt\"");
    for k in [0, 17] {
        let text = GOOD.replace(
            "spacing = 1.5",
            &format!("spacing = 1.5\nsubswarm = 16\nsubswarm_min = {k}"),
        );
        assert_rejects(
            &text,
            "formation.subswarm_min",
            "must be 1 to formation.subswarm",
        );
    }
    // A ring to yield needs subswarms: more than 64 members, and a split.
    let yields = GOOD.replace("spacing = 1.5", "spacing = 1.5\nyield = true");
    assert_rejects(
        &yields,
        "formation.yield",
        "only for a swarm flown in subswarms",
    );
    let large = |extra: &str| {
        GOOD.replace("count = 3", "count = 100")
            .replace("max = [6.0, 6.0, 3.0]", "max = [30.0, 30.0, 3.0]")
            .replace(
                "spacing = 1.5",
                &format!("spacing = 1.5\nyield = true{extra}"),
            )
    };
    assert_rejects(&large("\nsubswarm = 0"), "formation.yield", "in subswarms");
    let ok = Scenario::from_toml_str(&large(""), "ok.toml").unwrap();
    assert!(ok.subswarms.yields);
    let flat = GOOD.replace("spacing = 1.5", "spacing = 1.5\nsubswarm = 0");
    assert_eq!(
        Scenario::from_toml_str(&flat, "ok.toml")
            .unwrap()
            .subswarms
            .size,
        0
    );
}

#[test]
fn an_imperfect_radio_for_more_members_than_it_can_model() {
    let lossy = |count: usize| {
        GOOD.replace("count = 3", &format!("count = {count}"))
            .replace("max = [6.0, 6.0, 3.0]", "max = [400.0, 400.0, 3.0]")
            .replace("[target]", "[comm]\nloss = 0.1\n\n[target]")
            .replace(
                "[target]\nposition = [24.0, 20.0, 5.0]",
                "[target]\nposition = [424.0, 420.0, 5.0]",
            )
    };
    assert_rejects(&lossy(2001), "comm", "at most 2000 members");
    assert!(Scenario::from_toml_str(&lossy(2000), "ok.toml").is_ok());
}

/// An algorithm set in code (the CLI's `--algorithm`, Python's `Mission(algorithm=)`) is
/// refused where a file naming it would be: subswarms under LT flew, though the same text with
/// `algorithm = "lt"` is refused.
#[test]
fn an_algorithm_given_in_code_is_refused_where_the_file_would_be() {
    let text = GOOD
        .replace("count = 3", "count = 70")
        .replace("max = [6.0, 6.0, 3.0]", "max = [30.0, 30.0, 3.0]")
        .replace("shape = \"auto\"", "shape = \"auto\"\nsubswarm = 16");
    let s = Scenario::from_toml_str(&text, "sub.toml").unwrap();
    let e = s
        .clone()
        .with_algorithm(echelon::Algorithm::Lt)
        .unwrap_err();
    assert_eq!(e.key, "formation.subswarm", "{e}");
    assert!(e.file.contains("sub.toml flown as lt"), "{e}");
    let lt = text.replace("algorithm = \"vlt\"", "algorithm = \"lt\"");
    assert_eq!(reject(&lt).key, "formation.subswarm");
    let vlt = s.with_algorithm(echelon::Algorithm::Vlt).unwrap();
    assert_eq!(vlt.algorithm, echelon::Algorithm::Vlt);
}
