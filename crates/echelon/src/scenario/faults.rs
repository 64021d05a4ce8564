//! The `[[faults]]` array: named faults and faults drawn at random, each UAV failing at most once.

use super::ScenarioError;
use super::raw::{FaultKindRaw, RawFault, fault_kind};
use super::validate::Check;
use crate::faults::{Fault, FaultSpec};

/// Each entry is a named fault (at, uav, kind) or a random one; `count` is the swarm's size.
pub(super) fn validate_faults(
    raw: &[RawFault],
    count: usize,
    c: &Check,
) -> Result<Vec<FaultSpec>, ScenarioError> {
    let mut faults = Vec::with_capacity(raw.len());
    let mut named: Vec<usize> = Vec::new();
    let mut drawn = 0usize;
    // The last random entry: the one a count too large for the swarm is blamed on.
    let mut last_random = None;
    for (k, f) in raw.iter().enumerate() {
        let key = format!("faults[{k}]");
        let lie_without_byzantine = f.lie.is_some()
            && !matches!(f.kind, Some(FaultKindRaw::Byzantine))
            || f.random
                .as_ref()
                .is_some_and(|r| r.lie.is_some() && !matches!(r.kind, FaultKindRaw::Byzantine));
        if lie_without_byzantine {
            return c.fail(format!("{key}.lie"), "only for kind = \"byzantine\"");
        }
        let spec = match (f.at, f.uav, f.kind, &f.random) {
            (None, None, None, Some(r)) => {
                let n = c.at_least_one(&format!("{key}.random.count"), r.count)? as usize;
                let [from, to] = r.window.0;
                if from > to || from == 0 {
                    return c.fail(
                        format!("{key}.random.window"),
                        "must be [from, to] with 1 ≤ from ≤ to",
                    );
                }
                drawn += n;
                last_random = Some((k, n));
                FaultSpec::Random {
                    count: n,
                    kind: fault_kind(r.kind, r.lie),
                    window: (from, to),
                }
            }
            (Some(at), Some(uav), Some(kind), None) => {
                let uav = uav as usize;
                if uav >= count {
                    return c.fail(
                        format!("{key}.uav"),
                        format!("names UAV {uav}, but there are {count} (0-based)"),
                    );
                }
                if named.contains(&uav) {
                    return c.fail(
                        format!("{key}.uav"),
                        format!("UAV {uav} already has a fault"),
                    );
                }
                named.push(uav);
                FaultSpec::At(Fault {
                    at: c.at_least_one(&format!("{key}.at"), at)?,
                    uav,
                    kind: fault_kind(kind, f.lie),
                })
            }
            (_, _, _, Some(_)) => {
                return c.fail(key, "a random fault takes no at, uav or kind beside random");
            }
            _ => {
                return c.fail(
                    key,
                    "needs at, uav and kind (or random = { count, kind, window })",
                );
            }
        };
        faults.push(spec);
    }
    if named.len() + drawn > count {
        let total = named.len() + drawn;
        // Named faults are of distinct UAVs, so a random count is what overruns the swarm.
        let (key, draws) = match last_random {
            Some((k, n)) => (
                format!("faults[{k}].random.count"),
                format!("draws {n}, making "),
            ),
            None => ("faults".to_string(), String::new()),
        };
        return c.fail(
            key,
            format!(
                "{draws}{total} faults for {count} UAVs ({} named, {drawn} drawn): each UAV \
                 fails at most once",
                named.len()
            ),
        );
    }
    Ok(faults)
}
