//! The `[comm]` table: the radio's loss, delay and noise, and its `[[comm.partition]]`s.

use super::raw::{RawComm, RawPartition};
use super::validate::Check;
use super::{LOSSY_MAX, ScenarioError};
use crate::radio::{Comm, Partition};

pub(super) fn validate_comm(r: &RawComm, count: usize, c: &Check) -> Result<Comm, ScenarioError> {
    let probability = |key: &str, v: Option<f64>| match v {
        Some(v) if !(0.0..=1.0).contains(&v) => c.fail(
            format!("comm.{key}"),
            format!("is a probability, from 0 to 1, got {v}"),
        ),
        Some(v) => Ok(v),
        None => Ok(0.0),
    };
    let comm = Comm {
        loss: probability("loss", r.loss)?,
        burst_p: probability("burst_p", r.burst_p)?,
        burst_r: probability("burst_r", r.burst_r)?,
        burst_loss: probability("burst_loss", r.burst_loss)?,
        delay: r.delay.unwrap_or(0),
        delay_jitter: r.delay_jitter.unwrap_or(0),
        noise: match r.noise {
            Some(v) if !(v.is_finite() && v >= 0.0) => {
                return c.fail(
                    "comm.noise",
                    format!("must be a finite standard deviation ≥ 0, got {v}"),
                );
            }
            Some(v) => v,
            None => 0.0,
        },
        partitions: r
            .partition
            .iter()
            .enumerate()
            .map(|(k, p)| validate_partition(p, k, count, c))
            .collect::<Result<_, _>>()?,
    };
    if comm.burst_p > 0.0 && comm.burst_r == 0.0 {
        return c.fail(
            "comm.burst_r",
            "must be positive with burst_p: a link that turns bad would stay bad for ever",
        );
    }
    if comm.delay.saturating_add(comm.delay_jitter) > 1000 {
        return c.fail("comm.delay", "delay + delay_jitter above 1000 iterations");
    }
    if !comm.is_perfect() && count > LOSSY_MAX {
        // Each receiver keeps a mailbox per sender and each link draws its loss every
        // iteration: n² of each. Ten thousand members would need 10⁸ mailboxes.
        return c.fail(
            "comm",
            format!(
                "an imperfect radio models every pair of members: at most {LOSSY_MAX} members \
                 with loss, delay, noise or partitions, not {count}"
            ),
        );
    }
    Ok(comm)
}

fn validate_partition(
    p: &RawPartition,
    k: usize,
    count: usize,
    c: &Check,
) -> Result<Partition, ScenarioError> {
    let key = |name: &str| format!("comm.partition[{k}].{name}");
    if p.until <= p.from {
        return c.fail(
            key("until"),
            format!("must be after from ({}), got {}", p.from, p.until),
        );
    }
    if p.groups.is_empty() || p.groups.iter().any(Vec::is_empty) {
        return c.fail(
            key("groups"),
            "needs at least one group, none of them empty",
        );
    }
    let mut seen = vec![false; count];
    for &m in p.groups.iter().flatten() {
        if m >= count {
            return c.fail(
                key("groups"),
                format!("member {m} does not exist (swarm.count = {count})"),
            );
        }
        if std::mem::replace(&mut seen[m], true) {
            return c.fail(key("groups"), format!("member {m} is in two groups"));
        }
    }
    Ok(Partition {
        from: p.from,
        until: p.until,
        groups: p.groups.clone(),
    })
}
