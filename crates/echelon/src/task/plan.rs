//! A timed plan (`[[plan]]`, SPEC 5): orders that take effect at given iterations of a
//! mission, in flight or still gathering. An order replaces the task, changes the formation's
//! shape or spacing, or changes the world: pop-up obstacles appear, others are cleared. The
//! swarm re-forms and re-plans from there, and `events.csv` records each change (an `order`
//! event), so every figure stays recomputable from the files.
//!
//! Obstacles keep one numbering over the whole mission: the scenario's `[[obstacles]]` first,
//! then each order's pop-ups in file order. An order clears obstacles by that number.

use crate::formation::ShapeKind;
use crate::world::Obstacle;

use super::Task;

/// One `[[plan]]` entry, validated.
#[derive(Clone, Debug, PartialEq)]
pub struct Order {
    /// The step that takes it into account: rows from `at` on fly under it (`plan[k].at`,
    /// at least 1, each later than the one before).
    pub at: u64,
    /// A new task (`plan[k].mission` or `plan[k].target`): the old one is dropped, done or not.
    pub task: Option<Retask>,
    /// The shape and spacing from here on (`plan[k].formation`; a key left out keeps the one
    /// in force).
    pub formation: Option<(ShapeKind, f64)>,
    /// Pop-up obstacles (`plan[k].obstacles`), numbered after every obstacle before them.
    pub add: Vec<Obstacle>,
    /// Obstacles cleared (`plan[k].remove_obstacles`), by their number.
    pub remove: Vec<usize>,
}

/// A task given by an order.
#[derive(Clone, Debug, PartialEq)]
pub struct Retask {
    /// The task.
    pub task: Task,
    /// Its last waypoint, which the formation faces from now on.
    pub target: glam::DVec3,
    /// How near each waypoint the (virtual) leader must come, map units.
    pub tolerance: f64,
}

/// One obstacle of a mission and the rows it stands in force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span {
    /// Its number (see the module's doc).
    pub number: usize,
    /// The obstacle.
    pub obstacle: Obstacle,
    /// In force from this row (0 for the scenario's own)...
    pub from: u64,
    /// ...until this one, if an order clears it.
    pub until: Option<u64>,
}

/// Every obstacle of the scenario's `base` and of its orders' pop-ups, in number order.
pub fn spans(base: &[Obstacle], plan: &[Order]) -> Vec<Span> {
    let mut spans: Vec<Span> = (base.iter().enumerate())
        .map(|(number, &obstacle)| Span {
            number,
            obstacle,
            from: 0,
            until: None,
        })
        .collect();
    for o in plan {
        for s in spans.iter_mut().filter(|s| o.remove.contains(&s.number)) {
            s.until = Some(o.at);
        }
        let next = spans.len();
        spans.extend(o.add.iter().enumerate().map(|(j, &obstacle)| Span {
            number: next + j,
            obstacle,
            from: o.at,
            until: None,
        }));
    }
    spans
}

/// The obstacles in force at row `row`: the scenario's and every order's pop-ups up to it, less
/// those cleared, each with its number, in number order.
pub fn obstacles_at(base: &[Obstacle], plan: &[Order], row: u64) -> Vec<(usize, Obstacle)> {
    (spans(base, plan).into_iter())
        .filter(|s| s.from <= row && s.until.is_none_or(|u| row < u))
        .map(|s| (s.number, s.obstacle))
        .collect()
}

/// Each order's first pop-up's number (see the module's doc).
pub fn first_numbers(base: usize, plan: &[Order]) -> Vec<usize> {
    plan.iter()
        .scan(base, |next, o| {
            let first = *next;
            *next += o.add.len();
            Some(first)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn sphere(x: f64) -> Obstacle {
        Obstacle::Sphere {
            center: DVec3::new(x, 0.0, 0.0),
            radius: 1.0,
        }
    }

    fn order(at: u64, add: Vec<Obstacle>, remove: Vec<usize>) -> Order {
        Order {
            at,
            task: None,
            formation: None,
            add,
            remove,
        }
    }

    #[test]
    fn obstacles_appear_and_clear_by_their_numbers() {
        let base = [sphere(0.0), sphere(1.0)];
        let plan = [
            order(10, vec![sphere(2.0), sphere(3.0)], vec![0]),
            order(20, vec![sphere(4.0)], vec![2]),
        ];
        let numbers = |row| -> Vec<usize> {
            obstacles_at(&base, &plan, row)
                .iter()
                .map(|(k, _)| *k)
                .collect()
        };
        assert_eq!(numbers(9), [0, 1]);
        assert_eq!(numbers(10), [1, 2, 3]);
        assert_eq!(numbers(25), [1, 3, 4]);
        assert_eq!(obstacles_at(&base, &plan, 25)[2].1, sphere(4.0));
        assert_eq!(first_numbers(2, &plan), [2, 4]);
    }
}
