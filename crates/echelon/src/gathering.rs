//! Gathering at a common altitude (SPEC 4.1, Eqs. 5–7).
//!
//! The leader (LT: a real UAV; VLT: the virtual leader) is set to z* (Eq. 7); every follower moves
//! to the mean of its neighbours' altitudes, the leader included (Eqs. 5–6). The step is clamped
//! to `max_step`: unclamped, the first consensus step can move a member by more than a unit.

use crate::topology::neighbour_mean;

/// The gathering is over when every member is this close to z* (and the formation error is
/// under the threshold).
pub const ALTITUDE_TOLERANCE: f64 = 1e-3;

/// Eqs. 5–6: the follower's altitude step `−(1/|N_i|) Σ_j (z_i − z_j)`, clamped to `max_step`.
/// `neighbours` are the altitudes it received, the leader's included. Zero if it heard no one.
#[inline]
pub fn follower_altitude_step(
    z: f64,
    neighbours: impl IntoIterator<Item = f64>,
    max_step: f64,
) -> f64 {
    match neighbour_mean(neighbours) {
        Some(mean) => (mean - z).clamp(-max_step, max_step),
        None => 0.0,
    }
}

/// Eq. 7 for a physical leader: move toward z*, at most `max_step` per iteration.
pub fn leader_altitude_step(z: f64, altitude: f64, max_step: f64) -> f64 {
    (altitude - z).clamp(-max_step, max_step)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follower_step_is_mean_of_differences() {
        // z_i = 1, neighbours 2 and 6: z_ia = ((1-2) + (1-6))/2 = -3, so the step is +3.
        assert_eq!(follower_altitude_step(1.0, [2.0, 6.0], 10.0), 3.0);
        assert_eq!(follower_altitude_step(1.0, [2.0, 6.0], 0.3), 0.3);
        assert_eq!(follower_altitude_step(1.0, [], 0.3), 0.0);
    }

    #[test]
    fn followers_with_a_fixed_leader_converge_to_its_altitude() {
        let altitude = 5.0;
        let mut z = vec![0.0, 3.0, 1.0, 2.5, 0.4];
        for _ in 0..200 {
            let next: Vec<f64> = (0..z.len())
                .map(|i| {
                    let others = z
                        .iter()
                        .enumerate()
                        .filter(|&(j, _)| j != i)
                        .map(|(_, &v)| v)
                        .chain([altitude]);
                    z[i] + follower_altitude_step(z[i], others, 0.3)
                })
                .collect();
            z = next;
        }
        assert!(z.iter().all(|v| (v - altitude).abs() < ALTITUDE_TOLERANCE));
    }

    #[test]
    fn leader_moves_toward_altitude_clamped() {
        assert_eq!(leader_altitude_step(1.0, 5.0, 0.3), 0.3);
        assert_eq!(leader_altitude_step(4.9, 5.0, 0.3), 5.0 - 4.9);
    }
}
