//! Where a rejection points in the file (SPEC 5): the missing key itself, a syntax error's
//! line, a table header and its line, a key inside an inline table or a multi-line array, an
//! entry of an array of tables, an unreadable file; and the reason in the file's words.

mod common;

use common::{GOOD, assert_rejects, reject};
use echelon::Scenario;

#[test]
fn a_missing_key_is_named_itself() {
    // Found by flying generated scenarios: a missing key was named after a neighbour of it,
    // `seed` for a missing `name`, `name` for a missing `[swarm]`.
    assert_rejects(
        &GOOD.replace("name = \"good\"\n", ""),
        "name",
        "missing field `name`",
    );
    let swarm = "[swarm]\ncount = 3\nspawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }\n";
    assert_rejects(&GOOD.replace(swarm, ""), "swarm", "missing field `swarm`");
    let text = GOOD.replace("count = 3\n", "");
    let line = line_of(&text, "[swarm]");
    assert_rejects(
        &text,
        &format!("swarm.count (line {line})"),
        "missing field `count`",
    );
    let text = GOOD.replace("min = [0.0, 0.0, 0.0], ", "");
    assert_rejects(&text, "swarm.spawn.min", "missing field `min`");
}

#[test]
fn a_syntax_error_with_no_key_names_its_line() {
    // Found by the fuzzer (fuzz/fuzz_targets/scenario.rs): a line that starts with `=` gave an
    // empty key.
    let line = GOOD
        .lines()
        .position(|l| l.starts_with("algorithm"))
        .unwrap()
        + 1;
    let text = GOOD.replace("algorithm = \"vlt\"", "= ed = 11");
    assert_rejects(&text, &format!("line {line}"), "expected");
    let in_table = GOOD.replace("count = 3", "= 3");
    let e = reject(&in_table);
    assert!(e.key.starts_with("swarm (line "), "{e}");
}

#[test]
fn a_missing_file_names_the_file() {
    let e = Scenario::load(std::path::Path::new("/nonexistent/scenario.toml")).unwrap_err();
    assert_eq!(e.file, "/nonexistent/scenario.toml");
    assert!(e.reason.contains("cannot read"));
}

/// The 1-based line of the first `needle` in `text`.
fn line_of(text: &str, needle: &str) -> usize {
    let at = text.find(needle).unwrap_or_else(|| panic!("no {needle:?}"));
    text[..at].matches('\n').count() + 1
}

/// Every scenario file shipped in `scenarios/`, by file name.
fn scenario_files() -> Vec<(String, String)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut files: Vec<(String, String)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read_to_string(&p).unwrap())
        })
        .collect();
    files.sort();
    files
}

/// Where the last entry of the array of tables `name` ends: the start of the next header after
/// it, or the end of the file.
fn after_last(text: &str, name: &str) -> Option<usize> {
    let header = format!("[[{name}]]");
    let mut starts = Vec::new();
    let mut at = 0;
    for line in text.split_inclusive('\n') {
        starts.push((at, line.trim()));
        at += line.len();
    }
    let last = starts.iter().rposition(|(_, l)| *l == header)?;
    let is_header = |l: &str| l.starts_with('[') && l.ends_with(']');
    Some(
        starts[last + 1..]
            .iter()
            .find(|(_, l)| is_header(l))
            .map_or(text.len(), |(at, _)| *at),
    )
}

#[test]
fn an_unknown_table_after_the_arrays_of_every_scenario_file_is_named_where_it_is() {
    // An unknown table below `[[faults]]` was reported against the last fault: the header's
    // own line was not read as the header it is.
    let unknown = [
        ("autopilot", "[autopilot]\nmode = \"loiter\"\n"),
        ("waypoints", "[[waypoints]]\nposition = [1.0, 2.0, 3.0]\n"),
    ];
    let (mut with_faults, mut without) = (0, 0);
    for (file, text) in scenario_files() {
        assert!(Scenario::from_toml_str(&text, &file).is_ok(), "{file}");
        // Right after the last fault, or the last obstacle of a file without faults (a table
        // may follow), and at the very end of the file.
        let after = match after_last(&text, "faults") {
            Some(at) => {
                with_faults += 1;
                at
            }
            None => {
                without += 1;
                after_last(&text, "obstacles").unwrap_or_else(|| panic!("{file}: no arrays"))
            }
        };
        for at in [after, text.len()] {
            for (key, table) in unknown {
                let bad = format!("{}{table}{}", &text[..at], &text[at..]);
                let line = text[..at].matches('\n').count() + 1;
                let e = Scenario::from_toml_str(&bad, &file).unwrap_err();
                assert_eq!(e.key, format!("{key} (line {line})"), "{file}: {e}");
                assert!(
                    e.reason.contains(&format!("unknown field `{key}`")),
                    "{file}: {e}"
                );
            }
        }
    }
    assert!(with_faults > 0 && without > 0, "{with_faults} {without}");
}

#[test]
fn an_error_at_a_table_header_names_that_table_and_its_line() {
    // A header with a comment, an unknown table of an obstacle, a table below the arrays that
    // lacks a key: each is named by the header it is at, not by the table above.
    let commented = format!("{GOOD}[autopilot] # a flight stack\nmode = \"loiter\"\n");
    let line = line_of(&commented, "[autopilot]");
    assert_rejects(
        &commented,
        &format!("autopilot (line {line})"),
        "unknown field `autopilot`",
    );

    let paint = GOOD.replace(
        "[[faults]]",
        "[obstacles.paint]\ncolour = \"red\"\n\n[[faults]]",
    );
    let line = line_of(&paint, "[obstacles.paint]");
    assert_rejects(
        &paint,
        &format!("obstacles[1].paint (line {line})"),
        "unknown field `paint`",
    );

    let target = "[target]\nposition = [24.0, 20.0, 5.0]\ntolerance = 0.1\n";
    let moved = GOOD.replace(target, "") + "\n[target]\ntolerance = 0.1\n";
    let line = line_of(&moved, "[target]");
    assert_rejects(
        &moved,
        &format!("target.position (line {line})"),
        "missing field `position`",
    );
    // A wrong type in the moved table is named by its key, as anywhere.
    let moved = GOOD.replace(target, "")
        + "\n[target]\nposition = [24.0, 20.0, 5.0]\ntolerance = \"tight\"\n";
    assert_rejects(&moved, "target.tolerance", "invalid type");
}

#[test]
fn an_error_in_an_inline_table_or_a_multi_line_array_names_the_key_inside() {
    let spawn = "spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }";
    assert_rejects(
        &GOOD.replace(
            "max = [6.0, 6.0, 3.0] }",
            "mux = 1, max = [6.0, 6.0, 3.0] }",
        ),
        "swarm.spawn.mux",
        "unknown field `mux`",
    );
    assert_rejects(
        &GOOD.replace("kind = \"random_box\"", "kind = \"random_cube\""),
        "swarm.spawn.kind",
        "unknown variant",
    );
    assert_rejects(
        &GOOD.replace(
            "at = 600\nuav = 2\nkind = \"crash\"",
            "random = { count = 1, kind = \"crash\", window = [10, 20], size = 3 }",
        ),
        "faults[0].random.size",
        "unknown field `size`",
    );
    assert_rejects(
        &GOOD.replace("[24.0, 20.0, 5.0]", "[24.0, \"x\", 5.0]"),
        "target.position[1]",
        "invalid type",
    );
    // A line of a multi-line array starts with `[` but is no header.
    let listed = GOOD.replace(
        spawn,
        "positions = [\n  [0.0, 0.0, 0.0],\n  [1.0, \"x\", 0.0],\n  [2.0, 0.0, 0.0],\n]",
    );
    assert_rejects(&listed, "swarm.positions[1][1]", "invalid type");
}

#[test]
fn an_error_in_a_comm_partition_names_its_entry() {
    let partitions = "[comm]\nloss = 0.1\n\n\
        [[comm.partition]] # the first split\nfrom = 5\nuntil = 50\ngroups = [[0], [1, 2]]\n\n\
        [[comm.partition]] # the second\nfrom = 60\nuntil = 90\n";
    let with = |second: &str| format!("{GOOD}\n{partitions}{second}");
    assert_rejects(
        &with("group = [[0]]\n"),
        "comm.partition[1].group",
        "unknown field `group`",
    );
    assert_rejects(
        &with("groups = [[0, \"one\"]]\n"),
        "comm.partition[1].groups[0][1]",
        "invalid type",
    );
    let text = with("groups = [[0]]\n\n[autopilot]\nmode = \"loiter\"\n");
    let line = line_of(&text, "[autopilot]");
    assert_rejects(
        &text,
        &format!("autopilot (line {line})"),
        "unknown field `autopilot`",
    );
    let text = format!(
        "{GOOD}\n{partitions}groups = [[0]]\n\n[[comm.partition]]\nuntil = 99\ngroups = [[1]]\n"
    );
    let at = text.rfind("[[comm.partition]]").unwrap();
    let line = text[..at].matches('\n').count() + 1;
    assert_rejects(
        &text,
        &format!("comm.partition[2].from (line {line})"),
        "missing field `from`",
    );
}

#[test]
fn a_value_given_for_a_table_is_told_in_the_files_words() {
    // The reader's own types had leaked into the reason: `expected struct RawParams`.
    for (value, why) in [("3", "integer `3`"), ("[1, 2]", "an array")] {
        let e = reject(&GOOD.replace("[params]\nlambda = 0.1\n", &format!("params = {value}\n")));
        assert_eq!(
            e.reason,
            format!("invalid type: {why}, expected a table"),
            "{e}"
        );
        assert!(!e.to_string().contains("Raw"), "{e}");
    }
}
