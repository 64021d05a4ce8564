//! Stage 3, membership (SPEC 4.6): a formation member silent for more than `heartbeat_timeout`
//! iterations is lost, one declared lost that is heard again rejoins, and the survivors re-form:
//! a new shape for the new count, new slots, new desired distances. LT without its leader has
//! no one to follow: it fails.

use super::course::{Course, Reshape};
use super::formed::assign_for;
use crate::formation::EXACT_MAX;
use crate::radio::Radio;
use crate::record::{EventKind, Phase};
use crate::world::Status;

/// Step t's membership changes, and the re-formation they call for.
pub(crate) fn update(
    t: u64,
    phase: Phase,
    radio: &Radio,
    dropped: &mut [bool],
    course: &mut Course,
    r: &mut Reshape,
) {
    let timeout = r.scenario.params.heartbeat_timeout;
    let silent = |j: usize| radio.last_arrival(j).is_none_or(|at| t - at > timeout);
    let formation = &r.formed.formation;
    let lost: Vec<usize> = formation
        .members()
        .iter()
        .copied()
        .filter(|&j| silent(j))
        .collect();
    // Members declared lost that are heard again (a long burst of loss, not a fault).
    let returning: Vec<usize> = (0..dropped.len())
        .filter(|&j| r.status[j] == Status::Active && !formation.contains(j) && dropped[j])
        .filter(|&j| !silent(j))
        .collect();
    if lost.is_empty() && returning.is_empty() {
        return;
    }
    // Losing a member to silence (no fault behind it) or taking one back is a re-formation
    // like a fault's: its recovery window is left out of the flight maximum.
    r.log.reshaping = Some(t);
    for &j in &returning {
        dropped[j] = false;
        r.formed.formation.add(j);
        r.log
            .event(t, EventKind::Rejoined, Some(j), "heard again".into());
    }
    for &j in &lost {
        dropped[j] = true;
        r.formed.formation.remove(j);
        let detail = format!("silent for more than {timeout} iterations");
        r.log.event(t, EventKind::Detected, Some(j), detail);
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
    reform(t, phase, &lost, course, r);
}

/// New shape for the new count, new slots, new desired distances (SPEC 4.2, 4.6); a large
/// swarm repairs a loss where it happened.
fn reform(t: u64, phase: Phase, lost: &[usize], course: &mut Course, r: &mut Reshape) {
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
            for record in records {
                r.log
                    .event(t, EventKind::Reformation, None, record.to_string());
            }
            r.log.reformed(t);
            return;
        }
    }
    let anchor = r.leader.anchor(r.positions);
    let formation = assign_for(
        r.scenario,
        &course.shape,
        course.spacing,
        &members,
        r.positions,
        anchor,
        r.leader.uav(),
    );
    r.formed.replace(formation, anchor);
    let record = r.formed.record().to_string();
    r.log.event(t, EventKind::Reformation, None, record);
    if phase == Phase::Flight
        && let Err(reason) = course.replan(t, true, r)
    {
        // A new size needs a new path (SPEC 4.5); none fits even squeezed.
        r.log.fail(t, reason);
    }
    r.log.reformed(t);
    course.last_progress = t;
}
