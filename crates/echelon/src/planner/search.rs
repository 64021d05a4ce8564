//! A* over the grid's free cells: 8-connected, no corner cutting.
//!
//! Not the `pathfinding` crate's `astar`, whose per-node hashing (an `IndexMap` of cells) cost
//! more than the rest of the planner together: this one keeps costs and parents in flat arrays
//! over the grid and is otherwise that function step for step (version 4.16): the same open
//! list (a std `BinaryHeap` with the same order), the same pushes in the same order, the same
//! stale-entry skip, a node re-opened only when strictly cheaper. The heap pops equal keys in
//! an order fixed by the sequence of pushes, pops and comparisons alone, so the same sequence
//! pops the same entries and ties break the same way: the same cell path.

use std::cell::RefCell;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::Grid;

/// Most entries of `blocked` for which [`Narrow`] holds every estimate and cost: a cost is at
/// most 1414 per cell (a node is first reached along at most every cell, and only ever
/// cheaper after), the heuristic at most 1414 per row or column, so both stay under 2^32.
const NARROW_CELLS: usize = (u32::MAX / 3000) as usize;

/// An open-list entry. The heap compares entries as `pathfinding`'s `SmallestCostHolder`: the
/// least estimated cost first, then the greatest cost; the index takes no part.
trait Entry: Ord {
    fn new(estimated: u64, cost: u64, index: usize) -> Self;
    fn cost(&self) -> u64;
    fn index(&self) -> usize;
}

/// `SmallestCostHolder` itself, for any grid.
struct Wide {
    estimated: u64,
    cost: u64,
    index: usize,
}

impl Entry for Wide {
    fn new(estimated: u64, cost: u64, index: usize) -> Self {
        Wide {
            estimated,
            cost,
            index,
        }
    }
    fn cost(&self) -> u64 {
        self.cost
    }
    fn index(&self) -> usize {
        self.index
    }
}

impl PartialEq for Wide {
    fn eq(&self, other: &Self) -> bool {
        self.estimated == other.estimated && self.cost == other.cost
    }
}

impl Eq for Wide {}

impl PartialOrd for Wide {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Wide {
    fn cmp(&self, other: &Self) -> Ordering {
        match other.estimated.cmp(&self.estimated) {
            Ordering::Equal => self.cost.cmp(&other.cost),
            s => s,
        }
    }
}

/// The same order in one 64-bit key (the complemented estimate above the cost) and half the
/// size, for grids of up to [`NARROW_CELLS`]: a cheaper heap.
struct Narrow {
    key: u64,
    index: u32,
}

impl PartialEq for Narrow {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
    }
}

impl Eq for Narrow {}

impl PartialOrd for Narrow {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Narrow {
    fn cmp(&self, other: &Self) -> Ordering {
        self.key.cmp(&other.key)
    }
}

impl Entry for Narrow {
    fn new(estimated: u64, cost: u64, index: usize) -> Self {
        debug_assert!(estimated <= u32::MAX.into() && cost <= estimated);
        Narrow {
            key: (u64::from(!(estimated as u32)) << 32) | cost,
            index: index as u32,
        }
    }
    fn cost(&self) -> u64 {
        self.key & u64::from(u32::MAX)
    }
    fn index(&self) -> usize {
        self.index as usize
    }
}

impl Grid {
    /// The cheapest path of free cells from `from` to `to` (both free; both ends included).
    /// Costs in thousandths of a cell: 1000 straight, 1414 diagonal; octile heuristic.
    pub(super) fn search(&self, from: (i32, i32), to: (i32, i32)) -> Option<Vec<(i32, i32)>> {
        if self.blocked_len() <= NARROW_CELLS {
            self.search_with::<Narrow>(from, to)
        } else {
            self.search_with::<Wide>(from, to)
        }
    }

    /// [`Self::search`] with the entries it uses on the largest grids.
    #[cfg(test)]
    pub(super) fn search_wide(&self, from: (i32, i32), to: (i32, i32)) -> Option<Vec<(i32, i32)>> {
        self.search_with::<Wide>(from, to)
    }

    fn search_with<E: Entry>(&self, from: (i32, i32), to: (i32, i32)) -> Option<Vec<(i32, i32)>> {
        SCRATCH.with_borrow_mut(|scratch| self.search_in::<E>(scratch, from, to))
    }

    fn search_in<E: Entry>(
        &self,
        scratch: &mut Scratch,
        from: (i32, i32),
        to: (i32, i32),
    ) -> Option<Vec<(i32, i32)>> {
        // Nodes are indices into `blocked`: its blocked ring lets a free cell's neighbours be
        // read without bounds checks.
        let stride = self.stride();
        let heuristic = |x: i32, y: i32| {
            let (dx, dy) = (
                (x - to.0).unsigned_abs() as u64,
                (y - to.1).unsigned_abs() as u64,
            );
            1000 * dx.max(dy) + 414 * dx.min(dy)
        };
        let (start, goal) = (self.index(from), self.index(to));
        let (nodes, stamp) = scratch.begin(self.blocked_len());
        nodes[start] = Node {
            cost: 0,
            parent: start,
            stamp,
        };
        let mut open = BinaryHeap::with_capacity(256);
        open.push(E::new(0, 0, start));
        while let Some(entry) = open.pop() {
            let (cost, i) = (entry.cost(), entry.index());
            if i == goal {
                let mut path = vec![self.coords(i)];
                let mut at = i;
                while at != start {
                    at = nodes[at].parent;
                    path.push(self.coords(at));
                }
                path.reverse();
                return Some(path);
            }
            // A node is pushed again when reached cheaper: skip its stale entries.
            if cost > nodes[i].cost {
                continue;
            }
            let (x, y) = self.coords(i);
            // The 3x3 block round i (rows y - 1, y, y + 1): free cells are interior, so it is
            // inside `blocked`.
            let block = |row: usize| self.blocked_around(row);
            let (south, here, north) = (block(i - stride), block(i), block(i + stride));
            // A macro, not a closure: LLVM stopped inlining the closure once the crate grew, and
            // the search cost a fifth more.
            macro_rules! relax {
                ($q:expr, $step:expr, $qx:expr, $qy:expr) => {{
                    let (q, new) = ($q, cost + $step);
                    let node = &mut nodes[q];
                    if node.stamp != stamp || new < node.cost {
                        *node = Node {
                            cost: new,
                            parent: i,
                            stamp,
                        };
                        open.push(E::new(new + heuristic($qx, $qy), new, q));
                    }
                }};
            }
            // The successors in the order the crate was given them (it decides ties): +x, -x,
            // +y, -y, then the diagonals (+1,+1), (+1,-1), (-1,+1), (-1,-1), each with both of
            // its sides free (no corner cutting).
            if !here[2] {
                relax!(i + 1, 1000, x + 1, y);
            }
            if !here[0] {
                relax!(i - 1, 1000, x - 1, y);
            }
            if !north[1] {
                relax!(i + stride, 1000, x, y + 1);
            }
            if !south[1] {
                relax!(i - stride, 1000, x, y - 1);
            }
            if !north[2] && !here[2] && !north[1] {
                relax!(i + stride + 1, 1414, x + 1, y + 1);
            }
            if !south[2] && !here[2] && !south[1] {
                relax!(i - stride + 1, 1414, x + 1, y - 1);
            }
            if !north[0] && !here[0] && !north[1] {
                relax!(i + stride - 1, 1414, x - 1, y + 1);
            }
            if !south[0] && !here[0] && !south[1] {
                relax!(i - stride - 1, 1414, x - 1, y - 1);
            }
        }
        None
    }
}

/// What the search knows of a node: its best cost and the parent it came by, valid only when
/// its stamp is the current search's.
#[derive(Clone, Copy, Default)]
struct Node {
    cost: u64,
    parent: usize,
    stamp: u32,
}

/// The search's node array, kept from one search to the next on each thread: clearing a fresh
/// one for every search cost more than the search (it touches a few thousand of some 30 000
/// cells). Stamps tell this search's nodes from older ones.
#[derive(Default)]
struct Scratch {
    nodes: Vec<Node>,
    stamp: u32,
}

impl Scratch {
    /// At least `len` nodes, none of them known to the search about to start, and its stamp.
    fn begin(&mut self, len: usize) -> (&mut [Node], u32) {
        if self.nodes.len() < len {
            self.nodes.resize(len, Node::default());
        }
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.nodes.fill(Node::default());
            self.stamp = 1;
        }
        (&mut self.nodes[..len], self.stamp)
    }
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::default();
}

#[cfg(test)]
mod tests {
    use glam::DVec2;

    use super::*;
    use crate::planner::reference;

    #[test]
    fn stamps_that_wrap_forget_every_older_node() {
        // An open 20x20 grid and one walled but for a gap, searched in turn on one scratch
        // whose stamps wrap.
        let open = vec![false; 400];
        let mut walled = open.clone();
        for y in 0..19 {
            walled[y * 20 + 10] = true;
        }
        let mut scratch = Scratch::default();
        for round in 0..6 {
            // Stamp 1 in round 0 and again after the wrap, in round 3.
            if round == 1 {
                scratch.stamp = u32::MAX - 1;
            }
            let cells = if round % 2 == 0 { &open } else { &walled };
            let fast = Grid::from_cells(DVec2::ZERO, 1.0, (20, 20), 0.0, cells);
            let slow = reference::Grid {
                origin: DVec2::ZERO,
                cell: 1.0,
                width: 20,
                height: 20,
                z: 0.0,
                blocked: cells.clone(),
            };
            assert_eq!(
                fast.search_in::<Narrow>(&mut scratch, (0, 0), (19, 0)),
                reference::cell_path(&slow, (0, 0), (19, 0)),
                "round {round}, stamp {}",
                scratch.stamp
            );
        }
        assert!(scratch.stamp < 10, "wrapped: {}", scratch.stamp);
    }
}
