//! The leader's course (SPEC 4.5): its planned path, the progress it makes along it (the stall
//! rule, SPEC 4.4), and the paper's "flexibility": where no path fits the formation, fly it
//! with closer spacing and restore the spacing once past.

use glam::DVec3;

use super::formed::{Formed, assign_for};
use super::leader::Leader;
use super::log::Log;
use super::task::Tasking;
use crate::formation::{EXACT_MAX, Formation, ShapeKind};
use crate::planner::{Path, PlanError, PlannerKind, path_length, plan, segment_clear};
use crate::record::EventKind;
use crate::scenario::Scenario;
use crate::task::TaskKind;
use crate::task::scan::Clear;
use crate::tracking::{Steering, clearance};
use crate::vehicle::fleet::Fleet;

/// Finest planning grid cell, map units.
const PLAN_CELL: f64 = 0.25;
/// Extra clearance of planned paths over the steering's, map units.
pub(crate) const PLAN_MARGIN: f64 = 0.25;
/// How often the leader chasing a moving target plans its way again, iterations.
pub(crate) const CHASE_REPLAN: u64 = 10;
/// Spacing factors tried, in order, when no path fits the formation.
const SQUEEZE_SCALES: [f64; 4] = [0.75, 0.5, 0.35, 0.25];
/// Smallest squeezed spacing, in body radii.
const SQUEEZE_FLOOR: f64 = 4.0;

/// What planning did over the mission, for the metrics.
#[derive(Clone, Debug, Default)]
pub(crate) struct PlanLog {
    pub planner: &'static str,
    pub first_length: Option<f64>,
    pub time_s: f64,
    pub count: u64,
}

/// Where the leader is going and how it is getting on.
#[derive(Clone, Debug)]
pub(crate) struct Course {
    /// The shape and spacing in force: the scenario's, or a squeezed one while the path needs it.
    pub shape: ShapeKind,
    pub spacing: f64,
    /// The task: the waypoint flown for, holds, laps.
    pub task: Tasking,
    /// The leader's planned path to the task's waypoint (that waypoint last); empty before
    /// flight.
    pub path: Vec<DVec3>,
    pub plans: PlanLog,
    pub steering: Steering,
    /// Best progress measure of the phase: distance to the waypoint in flight, remaining error
    /// in gathering; with `last_progress`, the stall clock (SPEC 4.4).
    pub best_distance: f64,
    pub last_progress: u64,
    /// At the goal, the best of the shape's error, and the `last_progress` it restarted the
    /// stall clock at (stale once the clock restarted otherwise).
    pub shape_best: (f64, u64),
    /// Flight iterations the leader held by the 2 % rule.
    pub hold_iterations: u64,
    /// How long the 2 % rule has held without E improving.
    pub patience: super::lead::Patience,
    /// A squeeze for a leader blocked on a path that fits was tried, and no progress came of
    /// it yet: not again (a liar, say, blocks it, and squeezing and restoring would go on).
    pub squeezed_blocked: bool,
}

/// What a change of course may re-shape: the formation and the log, with what it is drawn from.
pub(crate) struct Reshape<'a> {
    pub scenario: &'a Scenario,
    pub positions: &'a [DVec3],
    pub status: &'a [crate::world::Status],
    pub leader: &'a dyn Leader,
    pub formed: &'a mut Formed,
    pub log: &'a mut Log,
    /// The members' vehicles, when a model flies them.
    pub fleet: Option<&'a Fleet>,
}

impl Reshape<'_> {
    fn anchor(&self) -> DVec3 {
        self.leader.anchor(self.positions)
    }

    /// Where the anchor is for arriving: an LT leader flown by a vehicle model is where it
    /// believes its vehicle to be, not at its reference, which may run up to the leash ahead
    /// (it declared arrival 0.21–0.45 from the target with a tolerance of 0.2); otherwise the
    /// anchor.
    pub fn arriving_at(&self) -> DVec3 {
        match (self.leader.uav(), self.fleet) {
            (Some(uav), Some(fleet)) if fleet.hides_truth() => fleet.believed(uav),
            _ => self.anchor(),
        }
    }

    /// The formation with `shape` at `spacing` for the formation's members, round the anchor.
    fn formation_with(&self, shape: &ShapeKind, spacing: f64) -> Formation {
        assign_for(
            self.scenario,
            shape,
            spacing,
            self.formed.formation.members(),
            self.positions,
            self.anchor(),
            self.leader.uav(),
        )
    }

    /// What a scan's lanes are planned from: the anchor, the members' slot offsets and where
    /// the formation may be taken.
    fn scan_frame(&self) -> (DVec3, Vec<glam::DVec2>, Clear<'_>) {
        let f = &self.formed.formation;
        let offsets = f.members().iter().filter_map(|&m| f.offset(m)).collect();
        let clear = Clear {
            obstacles: &self.scenario.obstacles,
            fences: &self.scenario.geofences,
            radius: f.clearance_radius(),
            epsilon_r: self.scenario.params.epsilon_r,
        };
        (self.anchor(), offsets, clear)
    }

    /// A new formation from t on, recorded.
    fn take(&mut self, t: u64, formation: Formation) {
        let anchor = self.anchor();
        self.formed.replace(formation, anchor);
        self.log.reshape_whole(t);
    }
}

impl Course {
    /// A course with the scenario's shape and no path yet.
    pub fn new(scenario: &Scenario) -> Course {
        Course {
            shape: scenario.shape.clone(),
            spacing: scenario.spacing,
            task: Tasking::new(
                &scenario.task,
                &scenario.obstacles,
                &scenario.geofences,
                scenario.params.altitude,
            ),
            path: Vec::new(),
            plans: PlanLog {
                planner: "straight",
                ..PlanLog::default()
            },
            steering: Steering::default(),
            best_distance: f64::INFINITY,
            last_progress: 0,
            shape_best: (f64::INFINITY, u64::MAX),
            hold_iterations: 0,
            patience: Default::default(),
            squeezed_blocked: false,
        }
    }

    /// The point to steer for: the first on the path not yet reached (within λ), the task's
    /// waypoint last.
    pub fn next_waypoint(&mut self, anchor: DVec3, lambda: f64) -> DVec3 {
        while self.path.len() > 1 && (self.path[0] - anchor).length() <= lambda {
            self.path.remove(0);
        }
        self.path.first().copied().unwrap_or(self.task.goal())
    }

    /// What the leader flies for, in messages: "the target", or "waypoint k" of a task.
    pub fn goal_name(&self) -> String {
        if self.task.is_goto() {
            "the target".into()
        } else if self.task.moving() {
            "the escort point".into()
        } else {
            format!("waypoint {}", self.task.index())
        }
    }

    /// The steering's slide band along obstacles: ε_r for the straight planner, none on a
    /// planned path, which keeps the clearance already.
    pub fn band(&self, params: &crate::params::Params) -> f64 {
        if self.plans.planner == "astar" {
            0.0
        } else {
            params.epsilon_r
        }
    }

    /// Distance left along the path from `from` to the task's waypoint: the progress measure
    /// of the stall rule.
    pub fn remaining(&self, from: DVec3) -> f64 {
        match self.path.first() {
            Some(_) => path_length(from, &self.path),
            None => (self.task.goal() - from).length(),
        }
    }

    /// Whether the formation flies with a closer spacing than its own.
    pub fn is_squeezed(&self, scenario: &Scenario) -> bool {
        self.spacing != scenario.spacing
    }

    /// Plans the leader's path for the formation in force; where none fits it, squeezes the
    /// formation (closer spacing) until one does. `Err` with the reason when nothing fits.
    pub fn replan(&mut self, t: u64, fresh: bool, r: &mut Reshape) -> Result<(), String> {
        let radius = r.formed.formation.clearance_radius();
        if self.task.moving() {
            // A moving goal: straight for it while the way is clear, else a plan to where it is
            // now (planned again every CHASE_REPLAN iterations), else the leader's avoidance.
            let (eps, goal) = (r.scenario.params.epsilon_r, self.task.goal());
            let obstacles = &r.scenario.obstacles;
            let fences = &r.scenario.geofences;
            let grown = radius + PLAN_MARGIN;
            let clear = segment_clear(r.anchor(), goal, obstacles, fences, grown, eps);
            match self.plan_for(r.anchor(), radius, r.scenario) {
                Ok(path) if !clear => self.take_path(t, path, fresh, r),
                _ => self.path.clear(),
            }
            return Ok(());
        }
        match self.plan_for(r.anchor(), radius, r.scenario) {
            Ok(path) => {
                self.take_path(t, path, fresh, r);
                Ok(())
            }
            Err(why) => self.squeeze(t, why, r),
        }
    }

    /// [`Course::replan`]; a scan goes on without a point it cannot reach (a `waypoint` event
    /// says so) instead of failing, unless it is its last.
    pub fn replan_or_skip(&mut self, t: u64, fresh: bool, r: &mut Reshape) -> Result<(), String> {
        loop {
            let planned = self.replan(t, fresh, r);
            let k = self.task.index();
            match planned {
                Err(reason) if self.task.kind() == TaskKind::Scan && self.task.skip() => {
                    let next = self.task.index();
                    let detail = format!("skipped {k}: {reason}; to {next}");
                    r.log.event(t, EventKind::Waypoint, None, detail);
                }
                other => return other,
            }
        }
    }

    fn plan_for(
        &mut self,
        from: DVec3,
        radius: f64,
        scenario: &Scenario,
    ) -> Result<Path, PlanError> {
        let (result, seconds) = self.plan_leg(from, self.task.goal(), radius, scenario);
        self.plans.count += 1;
        self.plans.time_s += seconds;
        result
    }

    fn plan_leg(
        &self,
        from: DVec3,
        to: DVec3,
        radius: f64,
        scenario: &Scenario,
    ) -> (Result<Path, PlanError>, f64) {
        // A margin over the steering's clearance: a path that only grazes the grown obstacles
        // would have the leader refuse its own steps at the corners.
        plan(
            scenario.planner,
            from,
            to,
            &scenario.obstacles,
            &scenario.geofences,
            radius + PLAN_MARGIN,
            scenario.params.epsilon_r,
            PLAN_CELL,
        )
    }

    /// At the start of flight, every later leg of a task (a patrol's way back to its first
    /// waypoint too) planned for the formation in force, at its own spacing or squeezed as
    /// far as a squeeze would go: `Err` naming the first leg nothing fits, so that a task that
    /// cannot be done fails now, not when the swarm gets there. (Its plans count in the
    /// planning time, not in the replans.)
    pub fn check_legs(&mut self, r: &Reshape) -> Result<(), String> {
        // A scan's points are many and short legs apart: one the planner cannot reach is
        // skipped in flight instead.
        if self.task.kind() == TaskKind::Scan {
            return Ok(());
        }
        // A copy: the plans below borrow the course.
        let w = self.task.waypoints().to_vec();
        let back = self.task.kind() == TaskKind::Patrol;
        let legs = (1..w.len()).chain(back.then_some(0));
        let floor = SQUEEZE_FLOOR * r.scenario.params.uav_radius;
        let spacings: Vec<f64> = std::iter::once(1.0)
            .chain(SQUEEZE_SCALES)
            .map(|scale| r.scenario.spacing * scale)
            .filter(|&s| s >= floor || s == r.scenario.spacing)
            .collect();
        let closest = spacings.last().copied().unwrap_or(r.scenario.spacing);
        for k in legs {
            let from = w[(k + w.len() - 1) % w.len()];
            let mut last = None;
            for &spacing in &spacings {
                let radius = r.formation_with(&self.shape, spacing).clearance_radius();
                let (result, seconds) = self.plan_leg(from, w[k], radius, r.scenario);
                self.plans.time_s += seconds;
                match result {
                    Ok(_) => {
                        last = None;
                        break;
                    }
                    Err(why) => last = Some(why),
                }
            }
            if let Some(why) = last {
                return Err(format!(
                    "no path from waypoint {} to waypoint {k}: {why}, nor with the spacing \
                     down to {closest:.2}",
                    (k + w.len() - 1) % w.len()
                ));
            }
        }
        Ok(())
    }

    fn take_path(&mut self, t: u64, path: Path, fresh: bool, r: &mut Reshape) {
        if self.plans.first_length.is_none() {
            self.plans.first_length = Some(path.length);
        }
        self.plans.planner = path.planner;
        let detail = format!(
            "{} path of {:.2} units, {} waypoints, formation radius {:.2}",
            path.planner,
            path.length,
            path.waypoints.len(),
            r.formed.formation.radius
        );
        r.log.event(t, EventKind::Plan, None, detail);
        self.path = path.waypoints;
        if fresh {
            // A new formation or a first path: a new progress measure and a new stall clock.
            self.best_distance = self.remaining(r.anchor());
            self.last_progress = t;
        }
        // A replan because the leader is blocked keeps both: it must beat the best distance
        // left so far, or the stall rule ends the mission (a way round that is no way).
    }

    /// Where no path fits the formation, fly it with closer spacing (down to a safe minimum)
    /// and restore the shape once past (see [`Course::try_restore`]).
    fn squeeze(
        &mut self,
        t: u64,
        why: impl std::fmt::Display,
        r: &mut Reshape,
    ) -> Result<(), String> {
        let floor = SQUEEZE_FLOOR * r.scenario.params.uav_radius;
        let shape = self.shape.clone();
        let mut closest = None;
        for scale in SQUEEZE_SCALES {
            let spacing = r.scenario.spacing * scale;
            if spacing < floor || spacing >= self.spacing {
                continue;
            }
            closest = Some(spacing);
            let f = r.formation_with(&shape, spacing);
            if let Ok(path) = self.plan_for(r.anchor(), f.clearance_radius(), r.scenario) {
                self.spacing = spacing;
                r.take(t, f);
                let detail = format!(
                    "{why}: spacing {spacing:.2} (radius {:.2})",
                    r.formed.formation.radius
                );
                r.log.event(t, EventKind::Squeeze, None, detail);
                let record = r.formed.record();
                r.log.event(t, EventKind::Reformation, None, record);
                self.take_path(t, path, true, r);
                return Ok(());
            }
        }
        // The closest spacing tried, which the scales may leave above the floor.
        let tried = match closest {
            Some(s) => format!("nor with the spacing down to {s:.2}"),
            None => format!("and no closer spacing to try above the floor {floor:.2}"),
        };
        Err(format!("no path to {}: {why}, {tried}", self.goal_name()))
    }

    /// The leader has made no progress for three quarters of the stall time although its path
    /// fits: the path keeps the formation's clearance, but the steering's margin round two
    /// obstacles on either side of it leaves the leader no step that goes deeper into neither.
    /// Fly closer, as where no path fits, once until the leader makes progress again; `false`
    /// when it did not (at the spacing's floor already, tried, or on the straight planner's
    /// unchecked line).
    pub fn squeeze_blocked(&mut self, t: u64, r: &mut Reshape) -> bool {
        // The straight planner's line was never checked to fit: its leader is the potential
        // field alone, which enormous obstacles are meant to stall.
        if self.squeezed_blocked || r.scenario.planner == PlannerKind::Straight {
            return false;
        }
        let blocked = t - self.last_progress;
        let squeezed =
            (self.squeeze(t, format!("no progress for {blocked} iterations"), r)).is_ok();
        self.squeezed_blocked = squeezed;
        squeezed
    }

    /// At the goal, out of shape for half the stall time: members may hold each other off
    /// slots they can reach only past one another (a pair swapped across a tight square, the
    /// guard holding each at the safety distance from the next). The same shape and spacing
    /// assigned again from where the members are now, recorded as a re-formation (nothing when
    /// that changes no slot). Up to [`EXACT_MAX`] members only, whose slots Kuhn–Munkres
    /// assigns exactly and whose E is the paper's: a larger swarm's assignment would split its
    /// subswarms anew, or move slots its 2 % rule does not read as a whole (tried on the flat
    /// 105-UAV stall at the target: it "arrived" at a final E of 38 %).
    pub fn reassign(&mut self, t: u64, r: &mut Reshape) {
        if r.formed.formation.members().len() > EXACT_MAX {
            return;
        }
        let f = r.formation_with(&self.shape.clone(), self.spacing);
        let old = &r.formed.formation;
        if old.members().iter().all(|&m| f.offset(m) == old.offset(m)) {
            return;
        }
        r.take(t, f);
        let detail = format!(
            "out of shape at {} for {} iterations",
            self.goal_name(),
            t - self.last_progress
        );
        r.log.event(t, EventKind::Reassign, None, detail);
        let record = r.formed.record();
        r.log.event(t, EventKind::Reformation, None, record);
    }

    /// A scan's lanes planned again for the formation in force (see [`Tasking::relane`]),
    /// recorded as a `waypoint` event listing them.
    pub fn relane(&mut self, t: u64, r: &mut Reshape) {
        if !self.task.scans() {
            // No lanes to plan: no list of every slot (a large swarm's peak memory).
            return;
        }
        let (anchor, offsets, clear) = r.scan_frame();
        if let Some((from, lanes)) = self.task.relane(anchor, &offsets, clear) {
            r.log
                .event(t, EventKind::Waypoint, None, listed(from, lanes));
        }
    }

    /// A scan's last waypoint passed at row `row`: points to see the cells left unseen
    /// follow (see [`Tasking::repair`]), recorded; `false` when the scan is done.
    pub fn repair(&mut self, row: u64, r: &mut Reshape) -> bool {
        let (anchor, offsets, clear) = r.scan_frame();
        match self.task.repair(row, anchor, &offsets, clear) {
            Some((from, points)) => {
                r.log
                    .event(row, EventKind::Waypoint, None, listed(from, points));
                true
            }
            None => false,
        }
    }

    /// Back to the scenario's spacing once the full-size formation fits here and has a path.
    pub fn try_restore(&mut self, t: u64, r: &mut Reshape) {
        let f = r.formation_with(&self.shape.clone(), r.scenario.spacing);
        let anchor = r.anchor();
        let eps = r.scenario.params.epsilon_r;
        if r.scenario
            .obstacles
            .iter()
            .any(|o| clearance(o, anchor, f.clearance_radius(), eps) < 0.0)
        {
            return;
        }
        if let Ok(path) = self.plan_for(anchor, f.clearance_radius(), r.scenario) {
            self.spacing = r.scenario.spacing;
            r.take(t, f);
            let detail = format!(
                "spacing {:.2} again (radius {:.2})",
                self.spacing, r.formed.formation.radius
            );
            r.log.event(t, EventKind::Restore, None, detail);
            let record = r.formed.record();
            r.log.event(t, EventKind::Reformation, None, record);
            self.take_path(t, path, true, r);
        }
    }
}

/// A `waypoint` event's detail for the waypoints from index `from` on, replaced or added:
/// `waypoints from k: x:y:z …`.
fn listed(from: usize, points: &[DVec3]) -> String {
    let points: Vec<String> = points
        .iter()
        .map(|p| format!("{}:{}:{}", p.x, p.y, p.z))
        .collect();
    format!("waypoints from {from}: {}", points.join(" "))
}
