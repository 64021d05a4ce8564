//! The replay page: one self-contained HTML file (data embedded, no network), a 3-D view on a
//! 2-D canvas written for this page. See `replay.html` for the page itself.

use std::io::Write;
use std::path::Path;

use echelon::geofence::FenceKind;
use echelon::output::write_atomic;
use echelon::world::Obstacle;
use serde_json::{Value, json};

use crate::figures::PALETTE;
use crate::rundata::{RunData, Status};

const TEMPLATE: &str = include_str!("replay.html");

/// Above this many position rows (members × iterations) the page keeps every k-th iteration,
/// so that it stays smooth and small; the page says so.
pub const MAX_POSITION_ROWS: usize = 300_000;

/// The page for a run, as text.
pub fn replay_html(data: &RunData) -> String {
    replay_html_with_limit(data, MAX_POSITION_ROWS)
}

/// The page, keeping at most about `max_position_rows` member positions.
pub fn replay_html_with_limit(data: &RunData, max_position_rows: usize) -> String {
    let rows = data.rows();
    let decimation = (rows * data.count)
        .div_ceil(max_position_rows.max(1))
        .max(1);
    let mut frames: Vec<usize> = (0..rows).step_by(decimation).collect();
    if frames.last() != Some(&(rows - 1)) {
        frames.push(rows - 1);
    }
    // Three decimals of a map unit is far below a pixel; it keeps the page small.
    let round = |v: f64| (v * 1000.0).round() / 1000.0;
    let mut pos = Vec::with_capacity(frames.len() * data.count * 3);
    for &t in &frames {
        for p in &data.positions[t] {
            pos.extend([round(p.x), round(p.y), round(p.z)]);
        }
    }
    let status: Vec<String> = frames
        .iter()
        .map(|&t| {
            data.status[t]
                .iter()
                .map(|s| match s {
                    Status::Active => 'a',
                    Status::CommLost => 'l',
                    Status::Crashed => 'c',
                })
                .collect()
        })
        .collect();
    let vl: Vec<Value> = frames
        .iter()
        .map(|&t| {
            data.virtual_leader[t]
                .map_or(Value::Null, |p| json!([round(p.x), round(p.y), round(p.z)]))
        })
        .collect();
    // Quadrotors: each member's thrust axis (the body's z in world axes), from roll, pitch, yaw.
    let thrust: Value = data.attitude.as_ref().map_or(Value::Null, |att| {
        let mut axes = Vec::with_capacity(frames.len() * data.count * 3);
        for &t in &frames {
            for a in &att[t] {
                let (r, p, y) = (a.x, a.y, a.z);
                let z = glam::DQuat::from_euler(glam::EulerRot::ZYX, y, p, r) * glam::DVec3::Z;
                axes.extend([round(z.x), round(z.y), round(z.z)]);
            }
        }
        json!(axes)
    });
    // Each obstacle with the rows it stands in force (a timed plan's pop-ups and clearings).
    let obstacles: Vec<Value> = (data.scenario.obstacle_spans().into_iter())
        .map(|span| {
            let (from, until) = (span.from, span.until);
            let mut v = match span.obstacle {
                Obstacle::Sphere { center, radius } => json!({"kind": "sphere", "center": center.to_array(), "radius": radius}),
                Obstacle::Cylinder { base, radius, height } => {
                    json!({"kind": "cylinder", "base": base.to_array(), "radius": radius, "height": height})
                }
                Obstacle::Box { min, max } => json!({"kind": "box", "min": min.to_array(), "max": max.to_array()}),
            };
            v["from"] = json!(from);
            v["until"] = json!(until);
            v
        })
        .collect();
    let fences: Vec<Value> = (data.scenario.geofences.iter())
        .map(|f| {
            json!({
                "keep_out": f.kind == FenceKind::KeepOut,
                "polygon": f.polygon.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
                "floor": f.floor,
                // JSON has no infinity: an open ceiling is drawn at the scene's top.
                "ceiling": f.ceiling.is_finite().then_some(f.ceiling),
            })
        })
        .collect();
    let (task, target) = data.task();
    let events: Vec<Value> = data
        .events
        .iter()
        .map(
            |e| json!({"iteration": e.iteration, "kind": e.kind.as_str(), "uav": e.uav, "detail": e.detail.to_string()}),
        )
        .collect();
    let p = &data.scenario.params;
    let payload = json!({
        "name": data.scenario.name,
        "algorithm": data.algorithm(),
        "seed": data.metrics["seed"],
        "success": data.success(),
        "count": data.count,
        "dt": p.dt,
        "threshold": 100.0 * p.error_threshold,
        "rows": rows,
        "decimation": decimation,
        // The page names each frame by its iteration.
        "frames": frames.iter().map(|&t| data.iterations[t]).collect::<Vec<_>>(),
        "pos": pos,
        "status": status,
        "vl": vl,
        "thrust": thrust,
        "phase": frames.iter().map(|&t| if data.flight[t] { "f" } else { "g" }).collect::<Vec<_>>(),
        "error": frames.iter().map(|&t| round(data.formation_error_pct(t))).collect::<Vec<_>>(),
        "obstacles": obstacles,
        "fences": fences,
        "target": target.to_array(),
        "task": task.kind.as_str(),
        "waypoints": data.task_waypoints().iter().map(|w| w.to_array()).collect::<Vec<_>>(),
        // A pursuit's target, where it is at each frame.
        "target_path": task.pursuit.as_ref().map(|p| {
            frames.iter().map(|&t| p.target_at(data.iterations[t]).to_array()).collect::<Vec<_>>()
        }),
        "events": events,
        "palette": PALETTE.iter().map(|(r, g, b)| [*r, *g, *b]).collect::<Vec<_>>(),
    });
    // Inside <script>, "</" would end the element: JSON allows "<\/".
    let text = payload.to_string().replace("</", "<\\/");
    TEMPLATE.replacen("/*DATA*/", &text, 1)
}

/// Writes the page to `out`, whole or not at all (see [`write_atomic`]).
pub fn write_replay(data: &RunData, out: &Path) -> std::io::Result<()> {
    let page = replay_html(data);
    write_atomic(out, |w| w.write_all(page.as_bytes()))
}
