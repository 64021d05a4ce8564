//! Per-member work in chunks: members `[k·size, (k+1)·size)` form chunk k, each with buffers of
//! its own that live from step to step, so that a steady step allocates nothing. A large swarm's
//! chunks run on rayon; a member's result depends only on the state before the stage, and each
//! chunk writes only its own members' entries, so the bits are the same on any thread count.

use rayon::prelude::*;

use crate::control::{Neighbour, Sensed};
use crate::world::Obstacle;

/// Below this many members a stage runs on one thread: the work is too small to share.
pub(crate) const PARALLEL_FROM: usize = 256;

/// One chunk's buffers.
#[derive(Clone, Debug, Default)]
pub(crate) struct Chunk {
    /// The first member of the chunk.
    pub first: usize,
    /// Each member's sensed bodies (member numbers) of this step:
    /// `sensed[sensed_start[k]..sensed_start[k + 1]]` for the chunk's k-th member.
    pub sensed_start: Vec<u32>,
    pub sensed: Vec<u32>,
    /// Resilient mode: each member's neighbours as it trusts them, built once per step.
    pub trusted_start: Vec<u32>,
    pub trusted: Vec<Neighbour>,
    /// A member's view is built in these, member after member.
    pub neighbours: Vec<Neighbour>,
    pub bodies: Vec<Sensed>,
    pub obstacles: Vec<Obstacle>,
    /// The flocking baseline's α-neighbours of a member, and the bodies it keeps clear of.
    pub mates: Vec<crate::flocking::Mate>,
    pub points: Vec<glam::DVec3>,
    /// A number the chunk's members add up (pull/push terms that hit a singularity).
    pub count: u32,
}

impl Chunk {
    /// The sensed bodies of the chunk's member `i` (a member of this chunk).
    pub fn sensed_of(&self, i: usize) -> &[u32] {
        let k = i - self.first;
        &self.sensed[self.sensed_start[k] as usize..self.sensed_start[k + 1] as usize]
    }

    /// The trusted neighbours of the chunk's member `i` (resilient mode).
    pub fn trusted_of(&self, i: usize) -> &[Neighbour] {
        let k = i - self.first;
        &self.trusted[self.trusted_start[k] as usize..self.trusted_start[k + 1] as usize]
    }
}

/// The chunks of a swarm of `n`.
#[derive(Clone, Debug)]
pub(crate) struct Chunks {
    n: usize,
    size: usize,
    list: Vec<Chunk>,
}

impl Chunks {
    /// Chunks for `n` members: one below [`PARALLEL_FROM`], else about eight per thread.
    pub fn new(n: usize) -> Chunks {
        let size = if n < PARALLEL_FROM {
            n.max(1)
        } else {
            n.div_ceil(8 * rayon::current_num_threads()).max(64)
        };
        let list = (0..n.div_ceil(size).max(1))
            .map(|k| Chunk {
                first: k * size,
                ..Chunk::default()
            })
            .collect();
        Chunks { n, size, list }
    }

    /// The chunks, for a look inside.
    #[cfg(test)]
    pub fn list(&self) -> &[Chunk] {
        &self.list
    }

    /// Every chunk's `count`, summed (and reset).
    pub fn take_count(&mut self) -> u32 {
        self.list
            .iter_mut()
            .map(|c| std::mem::take(&mut c.count))
            .sum()
    }

    /// Calls `f(chunk, members, out)` for every chunk, with `out` the chunk's entries of `column`
    /// (`column[i]` for member `i`); in parallel when there is more than one chunk.
    pub fn run<T: Send>(
        &mut self,
        column: &mut [T],
        f: impl Fn(&mut Chunk, std::ops::Range<usize>, &mut [T]) + Sync + Send,
    ) {
        debug_assert_eq!(column.len(), self.n);
        let size = self.size;
        let n = self.n;
        let span = |c: &Chunk| c.first..(c.first + size).min(n);
        if self.list.len() == 1 {
            let c = &mut self.list[0];
            let members = span(c);
            f(c, members, column);
            return;
        }
        self.list
            .par_iter_mut()
            .zip(column.par_chunks_mut(size))
            .for_each(|(c, out)| {
                let members = span(c);
                f(c, members, out)
            });
    }

    /// As [`Chunks::run`] for member `i` alone, in its own chunk (`out` is `column[i..=i]`).
    pub fn run_one<T: Send>(
        &mut self,
        i: usize,
        column: &mut [T],
        f: impl Fn(&mut Chunk, std::ops::Range<usize>, &mut [T]),
    ) {
        let c = &mut self.list[i / self.size];
        f(c, i..i + 1, &mut column[i..i + 1]);
    }

    /// As [`Chunks::run`] with two columns.
    pub fn run2<A: Send, B: Send>(
        &mut self,
        a: &mut [A],
        b: &mut [B],
        f: impl Fn(&mut Chunk, std::ops::Range<usize>, &mut [A], &mut [B]) + Sync + Send,
    ) {
        let size = self.size;
        let n = self.n;
        let span = |c: &Chunk| c.first..(c.first + size).min(n);
        if self.list.len() == 1 {
            let c = &mut self.list[0];
            let members = span(c);
            f(c, members, a, b);
            return;
        }
        self.list
            .par_iter_mut()
            .zip(a.par_chunks_mut(size))
            .zip(b.par_chunks_mut(size))
            .for_each(|((c, a), b)| {
                let members = span(c);
                f(c, members, a, b)
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_member_is_visited_once_in_its_own_chunk() {
        for n in [1, 5, 255, 256, 1000, 4097] {
            let mut chunks = Chunks::new(n);
            let mut seen = vec![0u32; n];
            chunks.run(&mut seen, |c, members, out| {
                assert_eq!(members.start, c.first);
                for (k, i) in members.enumerate() {
                    out[k] += 1 + (i as u32 % 3);
                }
            });
            assert!(
                seen.iter()
                    .enumerate()
                    .all(|(i, &s)| s == 1 + (i as u32 % 3)),
                "n = {n}"
            );
        }
    }
}
