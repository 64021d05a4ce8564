//! `[mission] task = "scan"`: the area (a simple polygon with at least one free cell), the
//! sensor footprint, the lanes' overlap and the coverage grid's cell, each key checked; the
//! lanes planned for the scenario's shape (flight plans them again for the formation in force).

use glam::DVec3;

use super::ScenarioError;
use super::mission::{Field, RawMission};
use super::validate::Check;
use crate::task::scan::{Clear, Coverage, crossing_edges, doubled_area, narrowest_band};
use crate::task::{ScanArea, Task, TaskKind};

/// At most this many coverage cells (a 2,000 × 2,000 grid).
const MAX_CELLS: f64 = 4.0e6;
/// At most this many lanes.
pub(crate) const MAX_LANES: usize = 2_000;
/// The most waypoints a scan's lanes may hold (the lane points of a 1,000-unit square at the
/// smallest footprint are far fewer).
const MAX_POINTS: f64 = 4.0e6;

/// The key to blame for too many lanes: the overlap if the lanes without it would do, else the
/// footprint.
fn lanes_at_fault(area: &ScanArea, band: (f64, f64), reach: f64) -> &'static str {
    let (without, _) = area.lanes_bound(band, 0.0, reach);
    if area.overlap > 0.0 && without <= MAX_LANES as f64 {
        "mission.overlap"
    } else {
        "mission.footprint"
    }
}

pub(super) fn validate_scan(
    m: &RawMission,
    field: &Field,
    c: &Check,
) -> Result<(Task, DVec3, f64), ScenarioError> {
    let Some(raw) = m.area.as_ref() else {
        return c.fail("mission.area", "missing: the polygon to scan, [[x, y], …]");
    };
    if raw.len() < 3 {
        return c.fail(
            "mission.area",
            format!("lists {} vertices, a polygon needs at least 3", raw.len()),
        );
    }
    let mut polygon = Vec::with_capacity(raw.len());
    for (k, &v) in raw.iter().enumerate() {
        polygon.push(c.vec2(&format!("mission.area[{k}]"), v)?);
    }
    if let Some((i, j)) = crossing_edges(&polygon) {
        return c.fail(
            "mission.area",
            format!(
                "intersects itself: edges {i} and {j} meet (edge k runs from vertex k to k + 1)"
            ),
        );
    }
    if doubled_area(&polygon).abs() <= 1e-12 {
        return c.fail("mission.area", "has no area (its vertices are on one line)");
    }
    let Some(footprint) = m.footprint else {
        return c.fail(
            "mission.footprint",
            "missing: each UAV's sensor footprint radius",
        );
    };
    let footprint = c.positive("mission.footprint", footprint)?;
    let overlap = c.finite("mission.overlap", m.overlap.unwrap_or(0.1))?;
    if !(0.0..1.0).contains(&overlap) {
        return c.fail(
            "mission.overlap",
            format!("must be in [0, 1), got {overlap}"),
        );
    }
    let cell = c.positive("mission.cell", m.cell.unwrap_or(0.5))?;
    let area = ScanArea {
        polygon,
        footprint,
        overlap,
        cell,
    };
    let (lo, hi) = area.bounds();
    let cells = ((hi.x - lo.x) / cell).ceil() * ((hi.y - lo.y) / cell).ceil();
    if cells > MAX_CELLS {
        return c.fail(
            "mission.cell",
            format!(
                "makes {cells:.0} coverage cells, more than {MAX_CELLS:.0}: take a larger cell"
            ),
        );
    }
    let z = field.params.altitude;
    if Coverage::new(&area, field.obstacles, field.fences, z).free_cells() == 0 {
        return c.fail(
            "mission.area",
            format!(
                "has no free cell: at the scan altitude {z} every cell is inside an obstacle \
                 or where a geofence forbids flight"
            ),
        );
    }
    let n = field.count;
    let shape = field.shape.for_count(n).slots(n, field.spacing);
    let reach = shape.offsets.iter().map(|o| o.length()).fold(0.0, f64::max);
    let band = narrowest_band(&area, &shape.offsets);
    let (_, v) = area.axes();
    let start = lo.dot(v) - band.0;
    let clear = Clear {
        obstacles: field.obstacles,
        fences: &[],
        radius: reach,
        epsilon_r: field.params.epsilon_r,
    };
    // No more lanes than one past the limit are built, and their points are bounded first:
    // an area no mission could fly is refused without building it.
    let (bound, per_lane) = area.lanes_bound(band, overlap, reach);
    let points = bound.min((MAX_LANES + 1) as f64) * per_lane;
    if points > MAX_POINTS {
        return c.fail(
            "mission.area",
            format!(
                "its lanes would hold up to {points:.0} waypoints, more than {MAX_POINTS:.0}: a \
                 smaller area"
            ),
        );
    }
    let lanes = area.lanes(band, start, true, true, reach, z, clear, MAX_LANES);
    let count = lanes.len();
    let lanes: Vec<DVec3> = lanes.into_iter().flatten().collect();
    if lanes.is_empty() {
        return c.fail(
            "mission.area",
            "no lane has an end the formation can reach clear of the obstacles",
        );
    }
    // The lanes are planned round the fences in flight, a point the planner cannot reach
    // skipped: with none the formation can reach, the scan would fail as flight starts.
    let fenced = Clear {
        obstacles: &[],
        fences: field.fences,
        ..clear
    };
    if !field.fences.is_empty() && !lanes.iter().any(|&p| fenced.at(p)) {
        return c.fail(
            "mission.area",
            format!(
                "has no lane point the formation (clearance {reach:.2} + ε_r) can reach within \
                 the geofences"
            ),
        );
    }
    if count > MAX_LANES {
        return c.fail(
            lanes_at_fault(&area, band, reach),
            format!(
                "{footprint} at overlap {overlap} needs more than {MAX_LANES} lanes across the \
                 area (up to {bound:.0})"
            ),
        );
    }
    let tolerance = c.positive("mission.tolerance", m.tolerance.unwrap_or(0.1))?;
    let target = *lanes.last().expect("not empty");
    let task = Task {
        kind: TaskKind::Scan,
        waypoints: lanes,
        hold: m.hold.unwrap_or(0),
        until: None,
        scan: Some(area),
        pursuit: None,
    };
    Ok((task, target, tolerance))
}
