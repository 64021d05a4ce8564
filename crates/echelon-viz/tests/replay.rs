//! The replay page from a real run directory: self-contained, every frame's data present, and
//! decimated when a run is large (the page shows the factor it was given).

use std::path::Path;

use echelon::Mission;
use echelon::builtin::builtin;
use echelon::output::{write_events, write_metrics, write_trajectory};
use echelon_viz::RunData;
use echelon_viz::replay::{replay_html, replay_html_with_limit};

fn run_dir(name: &str, dir: &Path) {
    let run = Mission::new(builtin(name).unwrap().unwrap()).unwrap().run();
    let mut f = std::fs::File::create(dir.join("trajectory.csv")).unwrap();
    write_trajectory(&run, &mut f).unwrap();
    let mut f = std::fs::File::create(dir.join("events.csv")).unwrap();
    write_events(&run, &mut f).unwrap();
    let mut f = std::fs::File::create(dir.join("metrics.json")).unwrap();
    write_metrics(&run, &mut f).unwrap();
    std::fs::write(dir.join("scenario.toml"), &run.scenario.source).unwrap();
}

/// The JSON payload embedded in the page.
fn payload(html: &str) -> serde_json::Value {
    let start = html
        .find("<script id=\"data\" type=\"application/json\">")
        .unwrap();
    let body = &html[start..];
    let body = &body[body.find('>').unwrap() + 1..body.find("</script>").unwrap()];
    serde_json::from_str(&body.replace("<\\/", "</")).unwrap()
}

#[test]
fn the_page_embeds_every_frame_of_a_small_run() {
    let dir = tempfile::tempdir().unwrap();
    run_dir("field-6uav-3down", dir.path());
    let data = RunData::load(dir.path()).unwrap();
    let html = replay_html(&data);
    assert!(!html.contains("/*DATA*/"), "data substituted");
    assert!(
        !html.contains("<script src") && !html.contains("<link"),
        "no external resources"
    );
    let p = payload(&html);
    assert_eq!(p["decimation"], 1);
    assert_eq!(p["frames"].as_array().unwrap().len(), data.rows());
    assert_eq!(p["pos"].as_array().unwrap().len(), data.rows() * 6 * 3);
    assert_eq!(
        p["status"][data.rows() - 1]
            .as_str()
            .unwrap()
            .matches('c')
            .count(),
        3,
        "three crashed at the end"
    );
    assert!(p["vl"][0].is_array(), "the virtual leader is there");
    assert_eq!(p["events"].as_array().unwrap().len(), data.events.len());
}

#[test]
fn a_large_run_is_decimated_and_the_page_says_so() {
    let dir = tempfile::tempdir().unwrap();
    run_dir("paper-5uav", dir.path());
    let data = RunData::load(dir.path()).unwrap();
    let limit = (data.rows() * data.count).div_ceil(7);
    let p = payload(&replay_html_with_limit(&data, limit));
    let k = p["decimation"].as_u64().unwrap() as usize;
    assert_eq!(k, 7);
    let frames: Vec<u64> = p["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(frames[1], k as u64);
    assert_eq!(
        *frames.last().unwrap() as usize,
        data.rows() - 1,
        "the last row is always kept"
    );
    assert!(
        frames.len() * data.count <= limit + 2 * data.count,
        "about the limit, the last row added"
    );
}

#[test]
fn the_page_shows_each_obstacle_while_it_stands_the_fences_and_the_last_task() {
    let dir = tempfile::tempdir().unwrap();
    run_dir("timed-plan", dir.path());
    let p = payload(&replay_html(&RunData::load(dir.path()).unwrap()));
    let spans: Vec<(u64, Option<u64>)> = (p["obstacles"].as_array().unwrap().iter())
        .map(|o| (o["from"].as_u64().unwrap(), o["until"].as_u64()))
        .collect();
    // The file's box, cleared at 300; the plan's pop-up cylinder, from 110.
    assert_eq!(spans, [(0, Some(300)), (110, None)]);
    assert_eq!(p["task"], "waypoints", "the task the plan gave last");
    assert_eq!(p["target"], serde_json::json!([8.0, 18.0, 5.0]));
    assert_eq!(p["waypoints"].as_array().unwrap().len(), 2);
    assert!(p["fences"].as_array().unwrap().is_empty());

    let dir = tempfile::tempdir().unwrap();
    run_dir("geofenced-city", dir.path());
    let p = payload(&replay_html(&RunData::load(dir.path()).unwrap()));
    let fence = &p["fences"][0];
    assert_eq!(fence["keep_out"], true);
    assert!(fence["polygon"].as_array().unwrap().len() >= 3);
    assert!(fence["floor"].is_number());
}
