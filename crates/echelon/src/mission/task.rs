//! The task in flight (see [`crate::task`]): which waypoint the leader flies for, the holds at
//! those passed, the laps of a patrol, a scan's lanes and coverage, and the passes for
//! `metrics.json`.

use glam::{DVec2, DVec3};

use crate::geofence::Geofence;
use crate::task::pursuit::Chase;
use crate::task::scan::{Clear, Coverage, repair_points};
use crate::task::{CoverageMetrics, Pass, Task, TaskKind, TaskMetrics};
use crate::world::{Obstacle, Status};

/// Repair rounds a scan flies at most after its lanes.
const MAX_REPAIRS: u32 = 2;

/// The most lanes a re-laned scan keeps in flight (the file's lanes are at most
/// [`crate::scenario::MAX_SCAN_LANES`] at the whole formation's band; a smaller formation's
/// narrower band lays more, and beyond this the scan covers what its lanes do).
const FLIGHT_LANES: usize = 8 * crate::scenario::MAX_SCAN_LANES;

/// What passing the current waypoint leads to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Passed {
    /// The task is done: the mission arrives.
    Done,
    /// On to the next waypoint, after the hold.
    Next,
}

/// Where the task stands.
#[derive(Clone, Debug)]
pub(crate) struct Tasking {
    task: Task,
    /// The waypoints flown: the task's, or a scan's lanes as last planned.
    waypoints: Vec<DVec3>,
    /// A scan's cells, and the band across its lanes that the last plan was made for.
    coverage: Option<Coverage>,
    band: (f64, f64),
    first_swath: Option<f64>,
    /// A scan: the lane of each waypoint (empty until flight plans them).
    lane: Vec<usize>,
    /// A scan's repair rounds flown: after the lanes, the cells still unseen.
    repairs: u32,
    /// A pursuit, the row the step under way produces (the escort point's), and where the
    /// leader can go for it (the escort point moved out of the grown obstacles).
    chase: Option<Chase>,
    now: u64,
    reachable: Option<DVec3>,
    /// The waypoint flown for.
    next: usize,
    lap: u64,
    /// A waypoint was passed and the formation holds there through this row.
    holding: Option<u64>,
    passes: Vec<Pass>,
    /// The row flight started at (for a task given in flight, the order's).
    flight_from: Option<u64>,
    /// A task given by an order of the timed plan: its iteration, and how far the leader had
    /// flown by then.
    given: Option<(u64, f64)>,
}

impl Tasking {
    /// The task at altitude `z` among `obstacles` and within `fences` (where a scan's free
    /// cells are).
    pub fn new(task: &Task, obstacles: &[Obstacle], fences: &[Geofence], z: f64) -> Tasking {
        Tasking {
            task: task.clone(),
            waypoints: task.waypoints.clone(),
            coverage: task
                .scan
                .as_ref()
                .map(|a| Coverage::new(a, obstacles, fences, z)),
            band: (0.0, 0.0),
            first_swath: None,
            lane: Vec::new(),
            repairs: 0,
            chase: task.pursuit.as_ref().map(Chase::new),
            now: 0,
            reachable: None,
            next: 0,
            lap: 0,
            holding: None,
            passes: Vec::new(),
            flight_from: None,
            given: None,
        }
    }

    /// The task is given by an order at step t, the leader having flown `leader_path` so far.
    pub fn given(&mut self, t: u64, leader_path: f64) {
        self.given = Some((t, leader_path));
    }

    /// The waypoint flown for (the target, for `goto`).
    pub fn goal(&self) -> DVec3 {
        match &self.chase {
            // Where the escort point will be at the end of this step, or the nearest place
            // the formation can be to it.
            Some(c) => self
                .reachable
                .unwrap_or_else(|| c.pursuit.escort_at(self.now)),
            None => self.waypoints[self.next],
        }
    }

    /// The step under way produces row `t`.
    pub fn tick(&mut self, t: u64) {
        self.now = t;
        self.reachable = None;
    }

    /// A pursuit: the leader goes for `p` this step instead of the escort point itself.
    pub fn reach_for(&mut self, p: DVec3) {
        if self.chase.is_some() {
            self.reachable = Some(p);
        }
    }

    /// A pursuit: row `row`'s leader at `anchor`, in shape or not; `true` when this row
    /// intercepts the target.
    pub fn chase(&mut self, row: u64, anchor: DVec3, formed: bool, tolerance: f64) -> bool {
        self.chase
            .as_mut()
            .is_some_and(|c| c.observe(row, anchor, formed, tolerance))
    }

    /// A pursuit's escort point at row `row`.
    pub fn escort_at(&self, row: u64) -> Option<DVec3> {
        self.chase.as_ref().map(|c| c.pursuit.escort_at(row))
    }

    /// Whether the goal moves (a pursuit): no plan, no stall rule.
    pub fn moving(&self) -> bool {
        self.chase.is_some()
    }

    /// A pursuit's interception row, if it came.
    pub fn intercepted(&self) -> Option<u64> {
        self.chase.as_ref().and_then(Chase::intercepted)
    }

    /// The waypoints flown (a scan's lanes as last planned).
    pub fn waypoints(&self) -> &[DVec3] {
        &self.waypoints
    }

    /// The task's kind.
    pub fn kind(&self) -> TaskKind {
        self.task.kind
    }

    /// Which waypoint that is, 0-based.
    pub fn index(&self) -> usize {
        self.next
    }

    /// Whether the task is the paper's `goto`, which logs nothing of its own.
    pub fn is_goto(&self) -> bool {
        self.task.kind == TaskKind::Goto
    }

    /// Flight starts with row `row`.
    pub fn start(&mut self, row: u64) {
        self.flight_from = Some(row);
    }

    /// The current waypoint passed at row `row`: done, or on to the next once the hold is over.
    pub fn pass(&mut self, row: u64) -> Passed {
        self.passes.push(Pass {
            waypoint: self.next,
            lap: self.lap,
            iteration: row,
        });
        let last = self.next + 1 == self.waypoints.len();
        if last && self.task.kind != TaskKind::Patrol {
            return Passed::Done;
        }
        self.holding = Some(row.saturating_add(self.task.hold));
        Passed::Next
    }

    /// Whether the formation holds at a waypoint passed (not to be passed again: the next is
    /// the goal once the hold is over).
    pub fn holding(&self) -> bool {
        self.holding.is_some()
    }

    /// The hold over at `row`, the next waypoint becomes the goal: `true` if it changed.
    pub fn go_on(&mut self, row: u64) -> bool {
        match self.holding {
            Some(until) if row >= until => {
                self.holding = None;
                self.next += 1;
                if self.next == self.waypoints.len() {
                    self.next = 0;
                    self.lap += 1;
                }
                true
            }
            _ => false,
        }
    }

    /// A patrol's time limit, reached at `row`.
    pub fn over(&self, row: u64) -> bool {
        self.task.until.is_some_and(|until| row >= until)
    }

    /// The lap flown (0 for the first).
    pub fn lap(&self) -> u64 {
        self.lap
    }

    /// Whether the task is a scan (its lanes are planned for the formation in force).
    pub fn scans(&self) -> bool {
        self.task.scan.is_some()
    }

    /// Laps completed: the last waypoint's passes.
    pub fn laps(&self) -> u64 {
        let last = self.waypoints.len() - 1;
        self.passes.iter().filter(|p| p.waypoint == last).count() as u64
    }

    /// A scan's lanes planned again for the formation in force (`offsets`, from the
    /// anchor): at the start of flight from the area's edge nearer the anchor, or after a
    /// loss from the lane flown, its band's trailing edge kept, so that what the old swath
    /// covered joins what the new one will. Keeps the waypoints passed; on a lane, the leader
    /// goes on along the new one from where it is. Returns the waypoints from the first one
    /// changed, `None` unless a scan.
    pub fn relane(
        &mut self,
        anchor: DVec3,
        offsets: &[DVec2],
        clear: Clear,
    ) -> Option<(usize, &[DVec3])> {
        let area = self.task.scan.as_ref()?;
        let (u, v) = area.axes();
        let (lo, hi) = area.bounds();
        let band = area.swath(offsets);
        let reach = offsets.iter().map(|o| o.length()).fold(0.0, f64::max);
        let z = self.waypoints[0].z;
        let a = anchor.truncate();
        let first_plan = self.lane.is_empty();
        let (keep, start, rising, forward) = if first_plan {
            self.first_swath = Some(band.1 - band.0);
            let rising = (a.dot(v) - lo.dot(v)).abs() <= (hi.dot(v) - a.dot(v)).abs();
            let forward = (a.dot(u) - lo.dot(u)).abs() <= (hi.dot(u) - a.dot(u)).abs();
            let start = if rising {
                lo.dot(v) - band.0
            } else {
                hi.dot(v) - band.1
            };
            (0, start, rising, forward)
        } else {
            let lane = self.lane[self.next];
            let first = self.lane.iter().position(|&l| l == lane).expect("a lane");
            let last = self.lane.iter().rposition(|&l| l == lane).expect("a lane");
            let (p, q) = (self.waypoints[first], self.waypoints[last]);
            let across = p.truncate().dot(v);
            let rising = match self.waypoints.get(last + 1) {
                Some(c) => c.truncate().dot(v) >= across,
                None => across - lo.dot(v) <= hi.dot(v) - across,
            };
            let start = if rising {
                across + self.band.0 - band.0
            } else {
                across + self.band.1 - band.1
            };
            let forward = if first == last {
                (a.dot(u) - lo.dot(u)).abs() <= (hi.dot(u) - a.dot(u)).abs()
            } else {
                (q - p).truncate().dot(u) >= 0.0
            };
            (first, start, rising, forward)
        };
        // A smaller formation's narrower band lays more lanes than the file was checked for:
        // as many as the narrowest band of one member could need, at most.
        let mut lanes = area.lanes(band, start, rising, forward, reach, z, clear, FLIGHT_LANES);
        lanes.truncate(FLIGHT_LANES);
        if lanes.is_empty() {
            return None;
        }
        let on_lane = !first_plan && self.next > keep;
        let numbered = self.lane.get(keep).copied().unwrap_or(0);
        self.band = band;
        self.waypoints.truncate(keep);
        self.lane.truncate(keep);
        for (k, l) in lanes.iter().enumerate() {
            self.waypoints.extend(l);
            self.lane.extend(std::iter::repeat_n(numbered + k, l.len()));
        }
        self.next = keep;
        if on_lane {
            // Along the new lane from where the anchor is: its first point ahead.
            let lane = &lanes[0];
            let dir = (lane[lane.len() - 1] - lane[0]).truncate();
            let ahead = lane.iter().position(|p| (p.truncate() - a).dot(dir) > 0.0);
            self.next = keep + ahead.unwrap_or(lane.len() - 1);
        }
        Some((keep, &self.waypoints[keep..]))
    }

    /// A scan's last waypoint passed at row `row` with free cells unseen: points to see them
    /// from (see [`repair_points`]) follow, after the hold, at most twice. Returns them, from
    /// their first index; `None` when the scan is done.
    pub fn repair(
        &mut self,
        row: u64,
        anchor: DVec3,
        offsets: &[DVec2],
        clear: Clear,
    ) -> Option<(usize, &[DVec3])> {
        let (area, coverage) = (self.task.scan.as_ref()?, self.coverage.as_ref()?);
        if self.repairs >= MAX_REPAIRS {
            return None;
        }
        let z = self.waypoints[0].z;
        let unseen = coverage.unseen();
        let (a, r) = (anchor.truncate(), area.footprint);
        let points = repair_points(&unseen, offsets, r, a, z, clear);
        if points.is_empty() {
            return None;
        }
        self.repairs += 1;
        let from = self.waypoints.len();
        let lane = self.lane.last().map_or(0, |l| l + 1);
        self.lane.extend(std::iter::repeat_n(lane, points.len()));
        self.waypoints.extend(points);
        self.holding = Some(row.saturating_add(self.task.hold));
        Some((from, &self.waypoints[from..]))
    }

    /// The waypoint flown for cannot be reached: on to the next, `false` if it was the last.
    pub fn skip(&mut self) -> bool {
        if self.next + 1 < self.waypoints.len() {
            self.next += 1;
            true
        } else {
            false
        }
    }

    /// Row `row` of flight: what the active members see now is seen.
    pub fn observe(&mut self, positions: &[DVec3], status: &[Status]) {
        if let Some(c) = &mut self.coverage {
            for (p, s) in positions.iter().zip(status) {
                if *s == Status::Active {
                    c.observe(*p);
                }
            }
        }
    }

    /// `metrics.json`'s block (`None` for `goto`), with the leader's flight path.
    pub fn metrics(&self, leader_path: f64) -> Option<TaskMetrics> {
        if self.is_goto() {
            return None;
        }
        let last = self.waypoints.len() - 1;
        let first_lap = self.passes.iter().find(|p| p.waypoint == last);
        Some(TaskMetrics {
            kind: self.task.kind.as_str(),
            waypoints: self.waypoints.len(),
            passes: self.passes.clone(),
            laps: self.laps(),
            first_lap_iterations: first_lap
                .zip(self.flight_from)
                .map(|(p, from)| p.iteration - from + 1),
            coverage: self.coverage.as_ref().map(|c| {
                let (free, seen) = (c.free_cells(), c.seen_cells());
                CoverageMetrics {
                    cell: self.task.scan.as_ref().map_or(0.0, |a| a.cell),
                    free_cells: free,
                    seen_cells: seen,
                    fraction: seen as f64 / free.max(1) as f64,
                    lanes: self.lane.last().map_or(0, |l| l + 1),
                    swath: self.first_swath.unwrap_or(0.0),
                    leader_path_length: leader_path - self.given.map_or(0.0, |g| g.1),
                }
            }),
            pursuit: self.chase.as_ref().map(|c| c.metrics(self.flight_from)),
            given_at: self.given.map(|g| g.0),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn patrol(hold: u64) -> Tasking {
        let task = Task {
            kind: TaskKind::Patrol,
            waypoints: vec![DVec3::X, DVec3::Y, DVec3::Z],
            hold,
            until: Some(100),
            scan: None,
            pursuit: None,
        };
        Tasking::new(&task, &[], &[], 5.0)
    }

    #[test]
    fn a_patrol_holds_goes_on_and_laps() {
        let mut t = patrol(5);
        t.start(10);
        assert_eq!(t.goal(), DVec3::X);
        assert_eq!(t.pass(20), Passed::Next);
        // Held through rows 20..25: the goal changes when row 25's state is checked.
        assert!(t.holding() && !t.go_on(24));
        assert!(t.go_on(25) && !t.holding());
        assert_eq!(t.goal(), DVec3::Y);
        t.pass(30);
        t.go_on(35);
        t.pass(40);
        assert!(t.go_on(45));
        assert_eq!((t.goal(), t.index()), (DVec3::X, 0), "round again");
        let m = t.metrics(0.0).unwrap();
        // Flight rows 10 to 40, as the flight phase counts its iterations.
        assert_eq!((m.laps, m.first_lap_iterations), (1, Some(31)));
        assert_eq!(m.passes[2].lap, 0);
        t.pass(50);
        assert_eq!(t.metrics(0.0).unwrap().passes[3].lap, 1);
        assert!(!t.over(99) && t.over(100));
    }

    #[test]
    fn waypoints_end_at_the_last_and_goto_logs_no_block() {
        let task = Task {
            kind: TaskKind::Waypoints,
            waypoints: vec![DVec3::X, DVec3::Y],
            hold: 0,
            until: None,
            scan: None,
            pursuit: None,
        };
        let mut t = Tasking::new(&task, &[], &[], 5.0);
        assert_eq!(t.pass(3), Passed::Next);
        assert!(t.go_on(3), "no hold: on at once");
        assert_eq!(t.pass(9), Passed::Done);
        assert_eq!(t.metrics(0.0).unwrap().laps, 1);
        let mut g = Tasking::new(&Task::goto(DVec3::ONE), &[], &[], 5.0);
        assert_eq!(g.pass(7), Passed::Done);
        assert!(g.metrics(0.0).is_none());
    }
}
