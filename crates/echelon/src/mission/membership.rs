//! Stage 3, membership (SPEC 4.6): a formation member silent for more than `heartbeat_timeout`
//! iterations is lost, one declared lost that is heard again rejoins, and the survivors re-form:
//! a new shape for the new count, new slots, new desired distances. LT without its leader has
//! no one to follow: it fails.

use glam::{DVec2, DVec3};

use super::consensus::Consensus;
use super::course::{Course, Reshape};
use super::formed::{Formed, assign_for, slot_positions};
use super::log::Log;
use crate::formation::EXACT_MAX;
use crate::params::Coordination;
use crate::potential::PushProfile;
use crate::radio::Radio;
use crate::record::{EventKind, Phase, Reformation, Scope, Slot};
use crate::scenario::Scenario;
use crate::world::Status;

/// Step t's membership changes, and the re-formation they call for: by the centralised rule
/// (anyone's last receipt), or as the members decide them in distributed coordination
/// (`consensus`), who then assign the new slots from the old ones, what every member knows alike.
pub(crate) fn update(
    t: u64,
    phase: Phase,
    radio: &Radio,
    consensus: Option<&mut Consensus>,
    dropped: &mut [bool],
    course: &mut Course,
    r: &mut Reshape,
) {
    let p = &r.scenario.params;
    let timeout = p.heartbeat_timeout;
    let formation = &r.formed.formation;
    let (lost, returning) = match consensus {
        Some(c) => c.membership(t, r.status, formation, dropped),
        None => {
            // Everyone's starting state counts as heard until the first states sent in flight
            // can have arrived: the radio's delay alone must not make a member seem silent.
            let comm = &r.scenario.comm;
            let first = comm.delay + comm.delay_jitter;
            let silent = |j: usize| {
                (radio.last_arrival(j)).is_none_or(|at| t.saturating_sub(at.max(first)) > timeout)
            };
            let mut lost: Vec<usize> = formation
                .members()
                .iter()
                .copied()
                .filter(|&j| silent(j))
                .collect();
            // A member flying with no other active member has no one to hear it: its silence
            // is nobody's news (it knows itself to be flying, as a member does that votes to
            // keep itself in distributed coordination). So with every active member silent at
            // once (two in one burst): no one is left who has not heard, and no one is lost
            // ("no members left" ended such a mission while both flew). Looked at only when
            // someone is silent.
            if !lost.is_empty() {
                let active = |j: &usize| r.status[*j] == Status::Active;
                let members = formation.members();
                if members
                    .iter()
                    .filter(|j| active(j))
                    .all(|j| lost.contains(j))
                {
                    lost.retain(|j| !active(j));
                }
                // An LT leader silent with no fault behind it (a burst of loss) is not lost:
                // its followers keep its last state and follow on once it is heard again.
                // Declared lost, it ended the mission with the reason "leader lost" while it
                // flew on.
                if let Some(l) = r.leader.uav()
                    && !r.log.awaits_detection(l)
                {
                    lost.retain(|&j| j != l);
                }
            }
            // Members declared lost that are heard again (a long burst of loss, not a fault).
            let returning = (0..dropped.len())
                .filter(|&j| r.status[j] == Status::Active && !formation.contains(j) && dropped[j])
                .filter(|&j| !silent(j))
                .collect();
            (lost, returning)
        }
    };
    if lost.is_empty() && returning.is_empty() {
        return;
    }
    let from_slots = p.coordination == Coordination::Distributed;
    let detail = if from_slots {
        let window = p.agreement_window;
        format!(
            "silent for more than {timeout} iterations: the survivors re-form together, \
             {window} iterations after the first notice"
        )
    } else {
        format!("silent for more than {timeout} iterations")
    };
    // Losing a member to silence with no fault behind it (a burst of loss) or taking one back
    // is a re-formation like a fault's: its recovery window is left out of the flight
    // maximum. A fault's loss has its own window, from the fault to its recovery; a second
    // one, which closes a row later at the soonest, took the recovered row itself out.
    if !returning.is_empty() || lost.iter().any(|&j| !r.log.awaits_detection(j)) {
        r.log.reshape(t);
    }
    for &j in &returning {
        dropped[j] = false;
        r.formed.formation.add(j);
        r.log.event(t, EventKind::Rejoined, Some(j), "heard again");
    }
    for &j in &lost {
        dropped[j] = true;
        r.formed.formation.remove(j);
        r.log
            .event(t, EventKind::Detected, Some(j), detail.as_str());
        r.log.detected(t, j);
    }
    r.formed.touched();
    if let Some(l) = r.leader.uav()
        && lost.contains(&l)
    {
        let reason = format!("leader {l} lost: the followers have no one to follow");
        r.log.fail(t, reason);
        return;
    }
    reform(t, phase, &lost, from_slots, course, r);
}

/// New shape for the new count, new slots, new desired distances (SPEC 4.2, 4.6); a large
/// swarm repairs a loss where it happened.
fn reform(
    t: u64,
    phase: Phase,
    lost: &[usize],
    from_slots: bool,
    course: &mut Course,
    r: &mut Reshape,
) {
    // Everyone the survivors still count as a member: one that failed but is not yet
    // detected keeps a slot until its own heartbeat runs out (then another re-formation).
    let members = r.formed.formation.members().to_vec();
    if members.is_empty() {
        r.log.fail(t, "no members left".into());
        return;
    }
    let in_place =
        members.len() > EXACT_MAX && members.iter().all(|&m| r.formed.formation.contains(m));
    if in_place {
        let formed = &mut *r.formed;
        if let Some(records) = formed
            .regime
            .repair(&mut formed.formation, r.positions, lost)
        {
            // Each loss is repaired in its subswarm, or in the one that subswarm merged into
            // (one left empty needs no repair).
            if let Some(sub) = formed.formation.subswarms() {
                for &uav in lost {
                    let Some(g) = sub.lost_from(uav) else {
                        continue;
                    };
                    let s = (records.iter())
                        .find_map(|rec| match rec.scope {
                            Scope::Subswarm {
                                subswarm, merged, ..
                            } if subswarm == g || merged == Some(g) => Some(subswarm),
                            _ => None,
                        })
                        .unwrap_or(g);
                    r.log.repaired_in(uav, s);
                }
            }
            for record in records {
                r.log.event(t, EventKind::Reformation, None, record);
            }
            r.log.reformed(t);
            return;
        }
    }
    let anchor = r.leader.anchor(r.positions);
    let slots: Vec<DVec3>;
    let positions = if from_slots {
        slots = slot_positions(&r.formed.formation, anchor, r.positions);
        &slots[..]
    } else {
        r.positions
    };
    let formation = assign_for(
        r.scenario,
        &course.shape,
        course.spacing,
        &members,
        positions,
        anchor,
        r.leader.uav(),
    );
    r.formed.replace(formation, anchor);
    r.log.whole = Some(t);
    let record = r.formed.record();
    r.log.event(t, EventKind::Reformation, None, record);
    if phase == Phase::Flight {
        // A scan's swath is the formation's: a smaller one needs closer lanes.
        course.relane(t, r);
    }
    if phase == Phase::Flight
        && let Err(reason) = course.replan_or_skip(t, true, r)
    {
        // A new size needs a new path (SPEC 4.5); none fits even squeezed.
        r.log.fail(t, reason);
    }
    r.log.reformed(t);
    course.last_progress = t;
}

/// Step t: a large swarm's rings yield round the obstacles in force (`formation.yield`). Their
/// slots keep the push's balance distance plus a body's diameter from an obstacle's surface, so
/// that a member near its slot is not pushed there (SPEC 4.3's push, gated as `member_control`
/// says); a ring takes its new slots once one is a body radius behind where its gaps put it
/// (half the diameter the clearance allows for). Each change is an event listing the slots
/// that moved.
pub(crate) fn yield_round(t: u64, formed: &mut Formed, scenario: &Scenario, log: &mut Log) {
    let p = &scenario.params;
    let clearance = PushProfile::of(p).balance() + 2.0 * p.uav_radius;
    let tolerance = p.uav_radius;
    let Formed {
        formation,
        regime,
        slid,
        sliding,
        ..
    } = formed;
    // The last step's slides are over.
    for m in sliding.drain(..) {
        slid[m] = DVec2::ZERO;
    }
    let Some((leaders, heading)) = regime.subswarm_leaders() else {
        return;
    };
    let obstacles = &scenario.obstacles;
    let changes =
        formation.yield_subswarms(leaders, heading, p.lambda, obstacles, clearance, tolerance);
    if changes.is_empty() {
        return;
    }
    slid.resize(scenario.count, DVec2::ZERO);
    for (subswarm, slots) in changes {
        for &(m, _, d) in &slots {
            slid[m] = d;
            sliding.push(m);
        }
        let record = Reformation {
            shape: formation.shape.clone(),
            scope: Scope::Yield { subswarm },
            slots: (slots.iter())
                .map(|&(member, offset, _)| Slot::new(member as u32, offset, Some(subswarm as u32)))
                .collect(),
        };
        log.event(t, EventKind::Yield, None, record);
    }
    formed.touched();
}

#[cfg(test)]
mod tests {
    use crate::mission::fixture::square;
    use crate::record::EventKind;
    use crate::world::Status;

    #[test]
    fn a_member_silent_past_the_heartbeat_is_lost_and_the_others_re_form() {
        let mut m = square("[[faults]]\nat = 5\nuav = 2\nkind = \"crash\"\n");
        for _ in 0..4 {
            m.step();
        }
        assert_eq!(m.formation().members(), &[0, 1, 2, 3], "not yet due");
        // Last heard at step 4: lost once silent for more than 3 iterations, at step 8.
        for t in 5..=8 {
            m.step();
            let lost = !m.formation().contains(2);
            assert_eq!(lost, t == 8, "step {t}");
        }
        assert_eq!(m.status(2), Status::Crashed);
        assert_eq!(m.formation().members(), &[0, 1, 3]);
        assert_eq!(m.formation().shape, "triangle", "a new shape for three");
        let at_8: Vec<EventKind> = m
            .log
            .events
            .iter()
            .filter(|e| e.iteration == 8)
            .map(|e| e.kind)
            .collect();
        assert_eq!(
            at_8,
            [EventKind::Detected, EventKind::Reformation, EventKind::Plan]
        );
        let r = &m.log.reports[0];
        assert_eq!((r.iteration, r.detected, r.reformed), (5, Some(8), Some(8)));
    }

    #[test]
    fn a_delay_past_the_heartbeat_loses_no_one_and_a_crash_is_still_found() {
        // Every state arrives 5 iterations after it was sent, past the heartbeat of 3.
        let mut m = square("[comm]\ndelay = 5\n[[faults]]\nat = 20\nuav = 2\nkind = \"crash\"\n");
        for t in 1..=19 {
            m.step();
            assert_eq!(m.formation().members(), &[0, 1, 2, 3], "step {t}");
        }
        // Last sent at 19, last arrived at 24: silent for more than 3 iterations at 28.
        for t in 20..=28 {
            m.step();
            assert_eq!(!m.formation().contains(2), t == 28, "step {t}");
        }
    }

    #[test]
    fn a_swarm_cut_in_halves_keeps_everyone_in_distributed_coordination() {
        // Each half stops hearing the other: each member's notice is held by the other half,
        // half of the voters once the member itself counts (it keeps itself), so no majority.
        let mut m = square(
            "[params]\ncoordination = \"distributed\"\n[comm]\nloss = 0.0\n\
             [[comm.partition]]\nfrom = 10\nuntil = 60\ngroups = [[0, 1]]\n",
        );
        for t in 1..=70 {
            m.step();
            assert_eq!(m.formation().members(), &[0, 1, 2, 3], "step {t}");
        }
        assert!(m.outcome().is_none());
    }

    #[test]
    fn members_each_out_of_range_of_all_the_others_keep_flying_in_distributed_coordination() {
        // Side 1.5, range 1: no one hears anyone, so each member holds a notice against each
        // other and every member's is held by all the others. Dropping them by majority had
        // dropped all four ("no members left"); each is alone, as in the centralised mode,
        // where a swarm silent all at once loses no one.
        for coordination in ["centralised", "distributed"] {
            let mut m = square(&format!(
                "[params]\ncoordination = \"{coordination}\"\ncomm_range = 1.0\n\
                 [comm]\nloss = 0.0\n"
            ));
            for t in 1..=60 {
                m.step();
                assert_eq!(
                    m.formation().members(),
                    &[0, 1, 2, 3],
                    "{coordination}, step {t}"
                );
            }
            while m.step() {}
            let o = m.outcome().expect("an outcome");
            assert!(o.success, "{coordination}: {}", o.reason);
            assert_eq!(m.formation().members(), &[0, 1, 2, 3], "{coordination}");
            // Each alone, no one decided against the others: no late member is counted.
            if let Some(c) = &m.consensus {
                assert_eq!(c.agreement.late_members, 0);
            }
        }
    }

    #[test]
    fn a_member_cut_off_from_the_rest_is_dropped_and_its_own_notices_do_not_vote() {
        // Member 0 hears no one from 10 on, and no one hears it: the three others drop it.
        // It holds a notice against each of them too, but a member that hears no one tells
        // nothing of the others: it is no voter on them, and no late member either.
        let mut m = square(
            "[params]\ncoordination = \"distributed\"\n[comm]\nloss = 0.0\n\
             [[comm.partition]]\nfrom = 10\nuntil = 2000\ngroups = [[0]]\n",
        );
        for _ in 1..=40 {
            m.step();
        }
        assert_eq!(m.formation().members(), &[1, 2, 3]);
        let c = m.consensus.as_ref().unwrap();
        assert_eq!(c.agreement.late_members, 0);
    }

    #[test]
    fn leader_tracking_without_its_leader_fails_at_detection() {
        let mut m = square("[[faults]]\nat = 3\nuav = 0\nkind = \"crash\"\n");
        m = {
            let mut s = m.scenario.clone();
            s.algorithm = crate::scenario::Algorithm::Lt;
            s.leader = Some(0);
            crate::Mission::new(s).unwrap()
        };
        while m.step() {}
        let o = m.outcome().unwrap();
        assert!(!o.success);
        assert!(o.reason.contains("leader 0 lost"), "{}", o.reason);
        assert_eq!(
            o.iteration, 6,
            "last heard at 2, silent for more than 3 iterations at 6"
        );
        assert_eq!(
            m.iteration(),
            6,
            "the step that detects it is recorded, holding"
        );
    }
}
