//! The task in flight (see [`crate::task`]): which waypoint the leader flies for, the holds at
//! those passed, the laps of a patrol, and the passes for `metrics.json`.

use glam::DVec3;

use crate::task::{Pass, Task, TaskKind, TaskMetrics};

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
    /// The waypoint flown for.
    next: usize,
    lap: u64,
    /// A waypoint was passed and the formation holds there through this row.
    holding: Option<u64>,
    passes: Vec<Pass>,
    /// The row flight started at.
    flight_from: Option<u64>,
}

impl Tasking {
    pub fn new(task: &Task) -> Tasking {
        Tasking {
            task: task.clone(),
            next: 0,
            lap: 0,
            holding: None,
            passes: Vec::new(),
            flight_from: None,
        }
    }

    /// The waypoint flown for (the target, for `goto`).
    pub fn goal(&self) -> DVec3 {
        self.task.waypoints[self.next]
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
        let last = self.next + 1 == self.task.waypoints.len();
        if last && self.task.kind != TaskKind::Patrol {
            return Passed::Done;
        }
        self.holding = Some(row + self.task.hold);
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
                if self.next == self.task.waypoints.len() {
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

    /// Laps completed: the last waypoint's passes.
    pub fn laps(&self) -> u64 {
        let last = self.task.waypoints.len() - 1;
        self.passes.iter().filter(|p| p.waypoint == last).count() as u64
    }

    /// `metrics.json`'s block (`None` for `goto`).
    pub fn metrics(&self) -> Option<TaskMetrics> {
        if self.is_goto() {
            return None;
        }
        let last = self.task.waypoints.len() - 1;
        let first_lap = self.passes.iter().find(|p| p.waypoint == last);
        Some(TaskMetrics {
            kind: self.task.kind.as_str(),
            waypoints: self.task.waypoints.len(),
            passes: self.passes.clone(),
            laps: self.laps(),
            first_lap_iterations: first_lap
                .zip(self.flight_from)
                .map(|(p, from)| p.iteration - from),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn patrol(hold: u64) -> Tasking {
        Tasking::new(&Task {
            kind: TaskKind::Patrol,
            waypoints: vec![DVec3::X, DVec3::Y, DVec3::Z],
            hold,
            until: Some(100),
        })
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
        let m = t.metrics().unwrap();
        assert_eq!((m.laps, m.first_lap_iterations), (1, Some(30)));
        assert_eq!(m.passes[2].lap, 0);
        t.pass(50);
        assert_eq!(t.metrics().unwrap().passes[3].lap, 1);
        assert!(!t.over(99) && t.over(100));
    }

    #[test]
    fn waypoints_end_at_the_last_and_goto_logs_no_block() {
        let mut t = Tasking::new(&Task {
            kind: TaskKind::Waypoints,
            waypoints: vec![DVec3::X, DVec3::Y],
            hold: 0,
            until: None,
        });
        assert_eq!(t.pass(3), Passed::Next);
        assert!(t.go_on(3), "no hold: on at once");
        assert_eq!(t.pass(9), Passed::Done);
        assert_eq!(t.metrics().unwrap().laps, 1);
        let mut g = Tasking::new(&Task::goto(DVec3::ONE));
        assert_eq!(g.pass(7), Passed::Done);
        assert!(g.metrics().is_none());
    }
}
