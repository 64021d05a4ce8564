//! The flocking baseline's parts of the stages ([`crate::flocking`]): a member's step from what
//! it hears, the lattice error its views and the record measure, and the rule that says the
//! flock has settled (it has no formation error to bring under 2 %: a lattice pulled by its
//! γ-agent stays a little compressed).

use glam::DVec3;

use super::parallel::Chunk;
use super::sense::Seen;
use crate::flocking::{Deviation, FlockView, Lattice, Mate, member_step};
use crate::gathering::follower_altitude_step;
use crate::world::Status;

/// The two windows of E that say whether the flock has settled, iterations each.
pub(crate) const SETTLE_WINDOW: usize = 25;

/// How close the two windows' means must be: 5 % of the later one, or 0.2 % of ε_r, whichever
/// is wider (noise in E, turbulence say, moves a mean of 25 far less than a flock still
/// settling does).
const SETTLE_BAND: (f64, f64) = (0.05, 0.002);

/// A flock's own state.
#[derive(Clone, Debug)]
pub(crate) struct Flock {
    pub lattice: Lattice,
    /// Every member's velocity this step, with inertia (empty for point members): that of
    /// the reference it flies, which the leash pulls back to where its vehicle is (see
    /// [`Flock::track`]).
    pub velocity: Vec<DVec3>,
    /// Every member's reference at the last step.
    last: Vec<DVec3>,
    /// E over the last two windows, since the flock was last one (oldest first).
    recent: std::collections::VecDeque<f64>,
}

impl Flock {
    /// A flock keeping `lattice`.
    pub fn new(lattice: Lattice) -> Flock {
        Flock {
            lattice,
            velocity: Vec::new(),
            last: Vec::new(),
            recent: std::collections::VecDeque::with_capacity(2 * SETTLE_WINDOW + 1),
        }
    }

    /// Takes the members' references this step (`position`, under a vehicle model), and so
    /// their velocities since the last step (zero at the first). Not the vehicles' measured
    /// velocities: fed back through the cascade's lag at the controller's rate, those set a
    /// quadrotor flock oscillating (the README has the measurement).
    pub fn track(&mut self, position: &[DVec3], dt: f64) {
        if self.last.is_empty() {
            self.last = position.to_vec();
        }
        self.velocity.clear();
        let moved = position.iter().zip(&self.last);
        self.velocity
            .extend(moved.map(|(now, then)| (*now - *then) / dt));
        self.last.copy_from_slice(position);
    }

    /// Takes this step's E and whether the flock is one (see [`connected`]): whether it has
    /// settled (one flock, with E under `threshold`, or the mean E of the last
    /// [`SETTLE_WINDOW`] iterations within its band of the mean of the window before).
    pub fn settle(&mut self, error: f64, threshold: f64, one: bool) -> bool {
        if !one {
            self.recent.clear();
            return false;
        }
        if self.recent.len() == 2 * SETTLE_WINDOW {
            self.recent.pop_front();
        }
        self.recent.push_back(error);
        if error < threshold {
            return true;
        }
        if self.recent.len() < 2 * SETTLE_WINDOW {
            return false;
        }
        let mean = |k: usize| {
            let window = self
                .recent
                .range(k * SETTLE_WINDOW..(k + 1) * SETTLE_WINDOW);
            window.sum::<f64>() / SETTLE_WINDOW as f64
        };
        let (before, after) = (mean(0), mean(1));
        (after - before).abs() <= (SETTLE_BAND.0 * after).max(SETTLE_BAND.1)
    }
}

/// Member i's flocking step, with the leader's step of this iteration: its α-neighbours are
/// the members it hears within r, the members it senses that lost their link are β-agents;
/// its climb is the altitude consensus over every member it hears and the γ-agent. `None` if
/// it cannot place the γ-agent.
pub(crate) fn step(
    seen: &Seen,
    i: usize,
    heard: u64,
    leader_step: DVec3,
    chunk: &mut Chunk,
    flock: &Flock,
) -> Option<DVec3> {
    let p = seen.params;
    let (gamma, gamma_step, _) = seen.anchor_of(i, leader_step)?;
    let x = seen.swarm.position[i];
    let velocity = |j: usize| flock.velocity.get(j).copied();
    let k = i - chunk.first;
    let Chunk {
        mates,
        obstacles,
        sensed,
        sensed_start,
        points,
        ..
    } = chunk;
    mates.clear();
    // What it senses and does not hear: a member that lost its link, hovering or falling.
    points.clear();
    let ids = &sensed[sensed_start[k] as usize..sensed_start[k + 1] as usize];
    let status = &seen.swarm.status;
    let lost = ids
        .iter()
        .map(|&j| j as usize)
        .filter(|&j| status[j] == Status::CommLost);
    points.extend(lost.map(|j| seen.swarm.position[j]));
    let (mut heights, mut heard_count) = (0.0, 0usize);
    let lattice = &flock.lattice;
    seen.each_heard(i, heard, |l, q| {
        heights += q.z;
        heard_count += 1;
        if lattice.neighbours((q - x).length()) {
            mates.push(Mate {
                position: q,
                velocity: velocity(l.member).unwrap_or(DVec3::ZERO),
            });
        }
    });
    let gamma = gamma + gamma_step;
    let mean = (heights + gamma.z) / (heard_count + 1) as f64;
    let view = FlockView {
        position: x,
        velocity: velocity(i),
        mates,
        obstacles: seen.obstacles_near(x, obstacles),
        bodies: points,
        gamma,
        gamma_step,
        climb: follower_altitude_step(x.z, [mean], p.max_step),
    };
    Some(member_step(&view, lattice, p.dt, p.max_step))
}

/// Member i's lattice φ from its view: over the members it hears within r; `None` with none.
pub(crate) fn view_phi(seen: &Seen, i: usize, heard: u64, lattice: &Lattice) -> Option<f64> {
    let mut phi = Deviation::new(seen.swarm.position[i]);
    seen.each_heard(i, heard, |_, q| phi.add(q, lattice));
    phi.value()
}

/// Whether the active members among `members` make one flock: a connected graph of pairs
/// within r (a lone member is one). A flock has at most 64 members
/// ([`crate::Scenario::check_flocking`]), so the sets are bit masks and a step allocates
/// nothing.
pub(crate) fn connected(
    position: &[DVec3],
    status: &[Status],
    members: &[usize],
    lattice: &Lattice,
) -> bool {
    let active = (members.iter())
        .filter(|&&m| status[m] == Status::Active)
        .fold(0u64, |set, &m| set | 1 << m);
    if active == 0 {
        return true;
    }
    // Grow the reached set from the lowest active member until it stops growing.
    let mut reached = active & active.wrapping_neg();
    let mut frontier = reached;
    while frontier != 0 {
        let i = frontier.trailing_zeros() as usize;
        frontier &= frontier - 1;
        let mut rest = active & !reached;
        while rest != 0 {
            let j = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            if lattice.neighbours((position[i] - position[j]).length()) {
                reached |= 1 << j;
                frontier |= 1 << j;
            }
        }
    }
    reached == active
}

/// The centre of the active members: what the γ-agent's feedback brings to it.
pub(crate) fn centre(position: &[DVec3], status: &[Status]) -> Option<DVec3> {
    let (sum, n) = position
        .iter()
        .zip(status)
        .filter(|(_, s)| **s == Status::Active)
        .fold((DVec3::ZERO, 0usize), |(s, n), (p, _)| (s + *p, n + 1));
    (n > 0).then(|| sum / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flocking::Gains;

    #[test]
    fn a_flock_settles_once_its_error_holds_still_or_falls_under_the_threshold() {
        let lattice = Lattice::new(1.5, Gains::default());
        let w = SETTLE_WINDOW;
        // Falling by 1 % an iteration: the windows' means 22 % apart, never settled.
        let mut f = Flock::new(lattice);
        for k in 0..200 {
            assert!(
                !f.settle(0.5 * 0.99f64.powi(k), 0.02, true),
                "falling at {k}"
            );
        }
        // Noisy about 0.1 (±10 %): settled once both windows are full, not before.
        let mut f = Flock::new(lattice);
        let settled: Vec<bool> = (0..3 * w)
            .map(|k| f.settle(0.1 + 0.01 * [1.0, -1.0][k % 2], 0.02, true))
            .collect();
        assert_eq!(settled.iter().position(|s| *s), Some(2 * w - 1));
        assert!(settled[2 * w - 1..].iter().all(|s| *s));
        // A jump (a member lost) puts the later window's mean far off: not settled.
        assert!(!f.settle(0.3, 0.02, true));
        assert!(f.settle(0.01, 0.02, true), "under the threshold at once");
        // A flock in two starts over.
        assert!(!f.settle(0.01, 0.02, false), "not while in two");
        assert!(f.settle(0.01, 0.02, true));
        assert!(!f.settle(0.05, 0.02, true), "the windows fill again first");
    }

    #[test]
    fn a_flock_is_one_while_a_chain_of_pairs_within_r_links_every_active_member() {
        let l = Lattice::new(1.5, Gains::default());
        let x = |v: f64| DVec3::new(v, 0.0, 0.0);
        let mut status = vec![Status::Active; 4];
        // A chain 1.7 apart (r = 1.8): one flock; the last one 1.9 on, two.
        let chain = [x(0.0), x(1.7), x(3.4), x(5.3)];
        assert!(connected(&chain, &status, &[0, 1, 2], &l));
        assert!(!connected(&chain, &status, &[0, 1, 2, 3], &l));
        // A lost member breaks no chain, and links none.
        status[3] = Status::Crashed;
        assert!(connected(&chain, &status, &[0, 1, 2, 3], &l));
        status[1] = Status::CommLost;
        assert!(!connected(&chain, &status, &[0, 1, 2, 3], &l));
    }
}
