//! A* over the grid's free cells: 8-connected, no corner cutting.

use pathfinding::prelude::astar;

use super::Grid;

/// The moves in the order the successors are offered (the order decides ties).
const MOVES: [(i32, i32); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

impl Grid {
    /// The cheapest path of free cells from `from` to `to` (both free; both ends included).
    /// Costs in thousandths of a cell: 1000 straight, 1414 diagonal; octile heuristic.
    pub(super) fn search(&self, from: (i32, i32), to: (i32, i32)) -> Option<Vec<(i32, i32)>> {
        let successors = |&(x, y): &(i32, i32)| {
            let mut out = Vec::with_capacity(8);
            for (dx, dy) in MOVES {
                let q = (x + dx, y + dy);
                // No corner cutting: a diagonal needs both sides free.
                if self.free(q)
                    && (dx == 0 || dy == 0 || (self.free((x + dx, y)) && self.free((x, y + dy))))
                {
                    out.push((q, if dx == 0 || dy == 0 { 1000u64 } else { 1414 }));
                }
            }
            out
        };
        let heuristic = |&(x, y): &(i32, i32)| {
            let (dx, dy) = (
                (x - to.0).unsigned_abs() as u64,
                (y - to.1).unsigned_abs() as u64,
            );
            1000 * dx.max(dy) + 414 * dx.min(dy)
        };
        astar(&from, successors, heuristic, |c| *c == to).map(|(cells, _)| cells)
    }
}
