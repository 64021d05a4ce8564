//! What the figures draw, worked out from a run: obstacle outlines, member paths, fault points,
//! formation snapshots and the extent of it all.

use echelon::world::Obstacle;
use glam::{DVec2, DVec3};

use crate::rundata::{EventKind, RunData, Status};

/// Wireframe polylines of an obstacle, 3-D.
pub(super) fn wireframe(o: &Obstacle) -> Vec<Vec<DVec3>> {
    let ring = |c: DVec2, r: f64, z: f64| -> Vec<DVec3> {
        (0..=36)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 36.0;
                (c + DVec2::new(a.cos(), a.sin()) * r).extend(z)
            })
            .collect()
    };
    match *o {
        Obstacle::Sphere { center, radius } => {
            let mut lines = Vec::new();
            for k in 1..6 {
                let phi = std::f64::consts::PI * k as f64 / 6.0;
                lines.push(ring(
                    center.truncate(),
                    radius * phi.sin(),
                    center.z + radius * phi.cos(),
                ));
            }
            for k in 0..6 {
                let a = std::f64::consts::PI * k as f64 / 6.0;
                let dir = DVec3::new(a.cos(), a.sin(), 0.0);
                lines.push(
                    (0..=36)
                        .map(|j| {
                            let t = std::f64::consts::TAU * j as f64 / 36.0;
                            center + radius * (dir * t.cos() + DVec3::Z * t.sin())
                        })
                        .collect(),
                );
            }
            lines
        }
        Obstacle::Cylinder {
            base,
            radius,
            height,
        } => {
            let mut lines = vec![ring(base, radius, 0.0), ring(base, radius, height)];
            for k in 0..8 {
                let a = std::f64::consts::TAU * k as f64 / 8.0;
                let p = base + DVec2::new(a.cos(), a.sin()) * radius;
                lines.push(vec![p.extend(0.0), p.extend(height)]);
            }
            lines
        }
        Obstacle::Box { min, max } => {
            let c = |x: bool, y: bool, z: bool| {
                DVec3::new(
                    if x { max.x } else { min.x },
                    if y { max.y } else { min.y },
                    if z { max.z } else { min.z },
                )
            };
            let mut lines = Vec::new();
            for z in [false, true] {
                lines.push(vec![
                    c(false, false, z),
                    c(true, false, z),
                    c(true, true, z),
                    c(false, true, z),
                    c(false, false, z),
                ]);
            }
            for (x, y) in [(false, false), (true, false), (true, true), (false, true)] {
                lines.push(vec![c(x, y, false), c(x, y, true)]);
            }
            lines
        }
    }
}

/// An obstacle's footprint seen from above, as a polygon.
pub(super) fn footprint(o: &Obstacle) -> Vec<(f64, f64)> {
    let circle = |c: DVec2, r: f64| -> Vec<(f64, f64)> {
        (0..48)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 48.0;
                (c.x + r * a.cos(), c.y + r * a.sin())
            })
            .collect()
    };
    match *o {
        Obstacle::Sphere { center, radius } => circle(center.truncate(), radius),
        Obstacle::Cylinder { base, radius, .. } => circle(base, radius),
        Obstacle::Box { min, max } => vec![
            (min.x, min.y),
            (max.x, min.y),
            (max.x, max.y),
            (min.x, max.y),
        ],
    }
}

/// Where and how each member's flight ended badly: (row, member, kind).
pub(super) fn fault_points(data: &RunData) -> Vec<(usize, usize, Status)> {
    let mut out = Vec::new();
    for i in 0..data.count {
        for t in 1..data.rows() {
            let (before, now) = (data.status[t - 1][i], data.status[t][i]);
            if before == Status::Active && now != Status::Active {
                out.push((t, i, now));
            }
        }
    }
    out
}

/// Rows of a member's path: up to and including the row where it crashed.
pub(super) fn member_path(data: &RunData, i: usize) -> Vec<DVec3> {
    let end = (0..data.rows())
        .find(|&t| data.status[t][i] == Status::Crashed)
        .unwrap_or(data.rows() - 1);
    (0..=end).map(|t| data.positions[t][i]).collect()
}

/// Rows at which to draw the formation in the top view: start of flight, each re-formation in
/// flight once it has recovered, the last row.
pub(super) fn snapshot_rows(data: &RunData) -> Vec<usize> {
    let mut rows: Vec<usize> = data.flight_start().into_iter().collect();
    for f in &data.formations {
        let t = data.row_at(f.from);
        if data.flight.get(t).copied().unwrap_or(false) {
            // When the new shape stands: its recovery (or 30 iterations on without one).
            let recovered = data
                .events
                .iter()
                .find(|e| e.kind == EventKind::Recovered && e.iteration >= f.from);
            let at = recovered.map_or(f.from + 30, |e| e.iteration);
            rows.push(data.row_at(at).min(data.rows() - 1));
        }
    }
    rows.push(data.rows() - 1);
    rows.sort_unstable();
    rows.dedup();
    rows
}

/// Active formation members at row t in the order of their slots around the anchor.
pub(super) fn ring_order(data: &RunData, t: usize) -> Vec<DVec3> {
    let f = data.formation_at(t);
    let mut slots: Vec<(usize, DVec2)> = f
        .slots
        .iter()
        .copied()
        .filter(|(m, _)| data.status[t][*m] == Status::Active)
        .collect();
    let centre = slots.iter().map(|(_, o)| *o).sum::<DVec2>() / slots.len().max(1) as f64;
    slots.sort_by(|a, b| {
        (a.1 - centre)
            .to_angle()
            .total_cmp(&(b.1 - centre).to_angle())
    });
    slots.iter().map(|(m, _)| data.positions[t][*m]).collect()
}

/// Bounding box of everything worth seeing: paths, leader, target, obstacles near them.
pub(super) fn extent(data: &RunData) -> (DVec3, DVec3) {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    let mut add = |p: DVec3| {
        lo = lo.min(p);
        hi = hi.max(p);
    };
    for row in &data.positions {
        row.iter().for_each(|p| add(*p));
    }
    data.virtual_leader.iter().flatten().for_each(|p| add(*p));
    add(data.task().1);
    data.task_waypoints().iter().for_each(|w| add(*w));
    for span in &data.scenario.obstacle_spans() {
        for line in wireframe(&span.obstacle) {
            line.into_iter().for_each(&mut add);
        }
    }
    lo.z = lo.z.min(0.0);
    (lo, hi)
}
