//! Stage 3b, orders: the timed plan's entry due at step t takes effect (see
//! [`crate::task::plan`]), after the membership stage has settled who is in the formation.
//! The world changes first (pop-up obstacles appear, others clear), then the formation
//! re-forms with its new shape or spacing, then the new task takes over; in flight the leader
//! plans its way again from where it is. Each change is an `order` event, and the change opens a
//! recovery window like a squeeze's: the swarm is re-forming, not failing to keep its shape.

use glam::DVec3;

use super::Mission;
use super::course::Reshape;
use super::formed::{assign_for, slot_positions};
use super::task::Tasking;
use crate::params::Coordination;
use crate::record::{EventKind, Phase};
use crate::spatial::ObstacleIndex;
use crate::task::plan::{Order, first_numbers, obstacles_at};
use crate::world::Obstacle;

impl Mission {
    /// The order due at step t, if any.
    pub(super) fn orders(&mut self, t: u64) {
        let Some(original) = &self.original else {
            return;
        };
        let k = self.next_order;
        let Some(order) = original.plan.get(k).filter(|o| o.at == t).cloned() else {
            return;
        };
        self.next_order += 1;
        let first = first_numbers(original.obstacles.len(), &original.plan)[k];
        if !order.add.is_empty() || !order.remove.is_empty() {
            let world = obstacles_at(&original.obstacles, &original.plan, t);
            self.scenario.obstacles = world.into_iter().map(|(_, o)| o).collect();
            let eps = self.scenario.params.epsilon_r;
            self.views.index.near = ObstacleIndex::build(&self.scenario.obstacles, eps);
            self.recorder.metrics.world_changed();
            // What the members are pushed by changed: no φ carried over from the record.
            self.swarm.touched = true;
            for &n in &order.remove {
                self.log
                    .event(t, EventKind::Order, None, format!("obstacle {n} cleared"));
            }
            for (j, o) in order.add.iter().enumerate() {
                let detail = format!("obstacle {} appears: {}", first + j, describe(o));
                self.log.event(t, EventKind::Order, None, detail);
            }
        }
        if let Some((shape, spacing)) = &order.formation {
            self.scenario.shape = shape.clone();
            self.scenario.spacing = *spacing;
            if let Some(flock) = &mut self.flock {
                flock.lattice = self.scenario.lattice();
            }
            let detail = format!("formation {} spacing {spacing}", shape.as_str());
            self.log.event(t, EventKind::Order, None, detail);
        }
        if let Some(r) = &order.task {
            self.scenario.task = r.task.clone();
            self.scenario.target = r.target;
            self.scenario.tolerance = r.tolerance;
            let z = self.scenario.params.altitude;
            let s = &self.scenario;
            let mut task = Tasking::new(&r.task, &s.obstacles, &s.geofences, z);
            task.given(t, self.recorder.leader_flight);
            if self.phase == Phase::Flight {
                task.start(t);
            }
            self.course.task = task;
            self.course.path.clear();
            let detail = format!(
                "task {} of {} points",
                r.task.kind.as_str(),
                r.task.waypoints.len()
            );
            self.log.event(t, EventKind::Order, None, detail);
        }
        self.carry_out(t, &order);
    }

    /// The formation and the course made to fit an order.
    fn carry_out(&mut self, t: u64, order: &Order) {
        let phase = self.phase;
        let distributed = self.scenario.params.coordination == Coordination::Distributed;
        let (course, mut r) = self.reshape();
        r.log.reshape_whole(t);
        if order.formation.is_some() {
            // The order's spacing is the formation's own from now on: any squeeze ends.
            course.shape = r.scenario.shape.clone();
            course.spacing = r.scenario.spacing;
            course.squeezed_blocked = false;
            reform(&mut r, &course.shape, course.spacing, distributed, t);
        }
        if phase != Phase::Flight {
            // Gathering: a new measure of progress; the flight's plans come at its start.
            course.best_distance = f64::INFINITY;
            course.last_progress = t;
            return;
        }
        course.relane(t, &mut r);
        let planned = course.replan_or_skip(t, true, &mut r);
        let checked = match (&order.task, planned) {
            (Some(_), Ok(())) => course.check_legs(&r),
            (_, planned) => planned,
        };
        if let Err(reason) = checked {
            r.log.fail(t, reason);
            return;
        }
        course.best_distance = course.remaining(r.leader.anchor(r.positions));
        course.last_progress = t;
    }
}

/// The members re-formed with `shape` at `spacing` round the anchor. In distributed
/// coordination the new slots are assigned from the old ones (what every member knows alike),
/// as after a loss.
fn reform(r: &mut Reshape, shape: &crate::formation::ShapeKind, spacing: f64, slots: bool, t: u64) {
    let anchor = r.leader.anchor(r.positions);
    let members = r.formed.formation.members().to_vec();
    let from: Vec<DVec3>;
    let positions = if slots {
        from = slot_positions(&r.formed.formation, anchor, r.positions);
        &from[..]
    } else {
        r.positions
    };
    let uav = r.leader.uav();
    let formation = assign_for(r.scenario, shape, spacing, &members, positions, anchor, uav);
    r.formed.replace(formation, anchor);
    let record = r.formed.record();
    r.log.event(t, EventKind::Reformation, None, record);
}

/// An obstacle in words, for its `order` event: `sphere at x:y:z radius r`,
/// `cylinder at x:y radius r height h`, `box from x:y:z to x:y:z`.
fn describe(o: &Obstacle) -> String {
    match *o {
        Obstacle::Sphere { center: c, radius } => {
            format!("sphere at {}:{}:{} radius {radius}", c.x, c.y, c.z)
        }
        Obstacle::Cylinder {
            base,
            radius,
            height,
        } => format!(
            "cylinder at {}:{} radius {radius} height {height}",
            base.x, base.y
        ),
        Obstacle::Box { min, max } => format!(
            "box from {}:{}:{} to {}:{}:{}",
            min.x, min.y, min.z, max.x, max.y, max.z
        ),
    }
}
