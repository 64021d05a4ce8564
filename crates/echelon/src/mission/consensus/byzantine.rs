//! Byzantine members under distributed coordination: what a liar says of its estimates, and how
//! the resilient mode keeps the honest members' estimates clear of it.
//!
//! A liar lies in everything it says of the swarm, not in its position alone: its
//! virtual-leader estimate is off by as much as its position (the same offset or noise; at
//! z = 0 for the pull), its E is that offset over ε_r (at most 1, a member ε_r from where it
//! should be) and its altitude error its claimed height's distance from z*, fresh every
//! iteration. Believed, the E alone holds every member's virtual leader by the 2 % rule.
//! Its heartbeat rows and notices stay honest (forged loss notices are not defended).
//!
//! The resilient mode (`params.resilient`, f = `resilient_f`) filters the estimates as it
//! filters positions: the virtual leader by W-MSR on each axis (of the received estimates
//! above its own the f largest are left out, below it the f smallest), and E and the altitude
//! error by a trimmed max (at each age the f largest heard values are left out). With at most
//! f liars among a member's neighbours, what it keeps lies within the honest range, and a
//! value only liars hold never spreads. Its own values count among those it trims, so members
//! that heard the same keep the same. The price: one member's error alone no longer holds the
//! virtual leader, its own included (E is the (f + 1)-th largest φ heard of, as it must be when
//! one member's word cannot be told from a lie), and the swarm leaves gathering only once every
//! member's own errors are under the thresholds too.

use glam::DVec3;

use super::window::Window;
use super::{Consensus, Said};
use crate::faults::Lie;
use crate::resilience::w_msr;

/// The resilient mode's buffers for one member's receipt, kept from step to step.
#[derive(Clone, Debug, Default)]
pub(super) struct Scratch {
    /// What it heard: the index of the iteration's `Said`, the sender, how much older.
    pub heard: Vec<(usize, usize, usize)>,
    /// The formation members' estimates it heard, carried forward.
    pub theirs: Vec<DVec3>,
    column: Vec<f64>,
}

impl Consensus {
    /// Member i's receipt in the resilient mode, once what it heard is in the scratch: its
    /// windows merged trimmed, its virtual-leader estimate (`own`, `member` of the formation)
    /// the W-MSR mean.
    pub(super) fn take_trimmed(&mut self, i: usize, own: DVec3, member: bool, f: usize) {
        let (
            Scratch {
                heard,
                theirs,
                column,
            },
            said,
        ) = (&mut self.scratch, &self.said);
        let of = |pick: fn(&Said) -> &Window| {
            (heard.iter()).map(move |&(k, j, older)| (pick(&said[k]).of(j), older))
        };
        self.error.merge_trimmed(i, of(|s| &s.error), f, column);
        self.altitude
            .merge_trimmed(i, of(|s| &s.altitude), f, column);
        if self.vlt
            && let Some(e) = trimmed_mean(own, member, theirs, f, column)
        {
            self.estimate[i] = e;
        }
        heard.clear();
        theirs.clear();
    }
}

/// What the members said their positions were this step, where one lies.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Claims<'a> {
    /// Who lies, and how.
    pub lies: &'a [Option<Lie>],
    /// Each member's position as it broadcast it (a liar's lie, everyone else's truth).
    pub positions: &'a [DVec3],
}

impl Said {
    /// The liars' estimates, as they say them: off by what their positions are (see the
    /// module's documentation). `position`: where each member truly is.
    pub(super) fn lie(&mut self, claims: Claims, position: &[DVec3], epsilon_r: f64, z: f64) {
        let liars = claims.lies.iter().enumerate().filter(|(_, l)| l.is_some());
        for (j, _) in liars {
            let claimed = claims.positions[j];
            let off = claimed - position[j];
            if let Some(e) = self.estimate.get_mut(j) {
                *e += off;
            }
            self.error.measure(j, (off.length() / epsilon_r).min(1.0));
            self.altitude.measure(j, (claimed.z - z).abs());
        }
    }
}

/// The resilient mode's virtual-leader consensus: each axis W-MSR-filtered against the
/// member's own estimate, then the mean of what is left (with its own, for a formation member:
/// one dropped follows and does not pull). `None` where nothing is left to average.
pub(super) fn trimmed_mean(
    own: DVec3,
    member: bool,
    theirs: &[DVec3],
    f: usize,
    column: &mut Vec<f64>,
) -> Option<DVec3> {
    let mut mean = DVec3::ZERO;
    for axis in 0..3 {
        column.clear();
        column.extend(theirs.iter().map(|e| e[axis]));
        let kept = w_msr(own[axis], column, f);
        let (mut sum, mut count) = if member { (own[axis], 1.0) } else { (0.0, 0.0) };
        for v in kept {
            sum += v;
            count += 1.0;
        }
        if count == 0.0 {
            return None;
        }
        mean[axis] = sum / count;
    }
    Some(mean)
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::trimmed_mean;
    use crate::faults::Lie;
    use crate::mission::fixture::square;

    /// The step a liar starts lying, in a square of four flying distributed coordination: what
    /// the honest members act on and average, before their own views (which hold its false
    /// position too) have measured anything.
    fn first_lie(resilient: bool, lie: Option<Lie>) -> (Vec<(f64, f64)>, Vec<DVec3>) {
        let mut m = square(&format!(
            "[params]\ncoordination = \"distributed\"\nresilient = {resilient}\n"
        ));
        m.step();
        m.swarm.lies[3] = lie;
        m.step();
        let c = m.consensus.as_ref().unwrap();
        (c.acts_on[..3].to_vec(), c.estimate[..3].to_vec())
    }

    #[test]
    fn a_liars_claims_hold_everyone_in_the_default_mode_and_no_one_in_the_resilient_one() {
        let eps = square("").params().epsilon_r;
        for lie in [Lie::Offset, Lie::Random, Lie::Pull] {
            let (acts, estimates) = first_lie(false, Some(lie));
            let (honest_acts, honest) = first_lie(false, None);
            for i in 0..3 {
                // It claims an E its lie is worth (ε_r off, at most 1), and everyone takes it.
                assert!(
                    acts[i].0 > 0.05 && honest_acts[i].0 < 0.02,
                    "{lie:?} {i}: {acts:?}"
                );
                // Its estimate, off as its position is, drags theirs by a quarter of that.
                let dragged = (estimates[i] - honest[i]).length();
                assert!(dragged > 0.01 * eps, "{lie:?} {i}: {dragged}");
            }
            let (acts, estimates) = first_lie(true, Some(lie));
            let (honest_acts, honest) = first_lie(true, None);
            for i in 0..3 {
                assert_eq!(acts[i], honest_acts[i], "{lie:?} {i}");
                assert!((estimates[i] - honest[i]).length() < 1e-12, "{lie:?} {i}");
            }
        }
    }

    #[test]
    fn a_liars_estimate_is_left_out_on_every_axis_it_is_extreme_on() {
        let own = DVec3::new(1.0, 0.0, 5.0);
        let honest = [DVec3::new(1.2, 0.1, 5.0), DVec3::new(0.9, -0.1, 5.0)];
        let liar = DVec3::new(9.0, 0.05, 0.0);
        let theirs = [honest[0], liar, honest[1]];
        let mut column = Vec::new();
        let m = trimmed_mean(own, true, &theirs, 1, &mut column).unwrap();
        // x: 9.0 is the largest above 1.0, left out; 0.9, the one below, too: (1.0 + 1.2) / 2.
        // y: of 0.1 and 0.05 above 0.0 the larger is left out, -0.1 below too: 0.05 / 2.
        // z: 0.0 below 5.0 is left out: the three at 5.0.
        let close = |a: DVec3, b: DVec3| (a - b).length() < 1e-12;
        assert!(close(m, DVec3::new(1.1, 0.025, 5.0)), "{m}");
        // With f = 0 it is the plain mean of the four.
        let plain = (own + theirs.iter().sum::<DVec3>()) / 4.0;
        let m0 = trimmed_mean(own, true, &theirs, 0, &mut column).unwrap();
        assert!((m0 - plain).length() < 1e-12, "{m0} {plain}");
        // Dropped from the formation, its own counts for no one; hearing no one, nothing.
        let follow = trimmed_mean(own, false, &theirs, 1, &mut column).unwrap();
        assert!(close(follow, DVec3::new(1.2, 0.05, 5.0)), "{follow}");
        assert_eq!(trimmed_mean(own, false, &[], 1, &mut column), None);
    }
}
