//! The flocking baseline: Olfati-Saber's flocking with a virtual leader, algorithm 2 of
//! "Flocking for multi-agent dynamic systems: algorithms and theory" (IEEE TAC 51(3), 2006),
//! with the obstacles as its algorithm 3's β-agents. Numbers in brackets are that paper's
//! equations.
//!
//! Member i's control is `u_i = u_α + u_β + u_γ`:
//! - the α-lattice gradient `c1α Σ_j φ_α(‖q_j − q_i‖_σ) n_ij` and velocity consensus
//!   `c2α Σ_j a_ij (p_j − p_i)` over the members within `r = κ d` [(23), (24)];
//! - the obstacles' β-agents (each obstacle's surface point nearest to the member, moving with
//!   the member's velocity projected on the surface) [(55)–(60)], and as β-agents too the
//!   bodies it senses but does not flock with (a member that lost its link: SPEC 4.6's
//!   physical obstacle);
//! - the γ-agent's navigational feedback `−c1γ (q_i − q_r) − c2γ (p_i − p_r)` [(25)]: the γ-agent
//!   is the virtual leader, flying the same course as VLT's, but never held by a 2 % rule.
//!
//! A point member has no velocity of its own to agree on (its velocity is its control), so it
//! flies the first-order flow `q̇_i = p_r + c1α Σ φ_α n_ij + c1β Σ φ_β n̂_ik − c1γ (q_i − q_r)`:
//! only the gradient and navigational terms apply. A member with inertia flies all of them, and
//! its velocity set-point is `p_i + u_i dt`.
//!
//! Every algorithm gathers at one altitude by the same consensus (Eqs. 5–7): the γ-agent's
//! feedback acts in x–y, and a member's vertical step is the consensus step it is given, plus the
//! α- and β-terms' vertical parts (which keep members apart in 3-D).

use glam::DVec3;

use crate::world::Obstacle;

/// The flocking constants (`[flocking]` in a scenario). The shape constants are the paper's
/// (its Section VIII: a = b = 5, h = 0.2 for φ_α and 0.9 for φ_β, ε = 0.1, κ = 1.2, d' = 0.6 d).
/// The gains are chosen for echelon's units (map units, a 0.1 s step): a seven-member hexagon
/// flown by the first-order flow at dt = 0.1 settles with c1α up to 1 and oscillates at 2, so
/// c1α = 0.5; and c1γ = 0.05 keeps the γ-agent's pull from compressing it by more than 2 % of
/// ε_r (1.6 %; 3.0 % at c1γ = 0.1: the tests hold these). The σ-gradient vanishes at contact, so the repulsions do
/// too: c1β = 5 makes a body two radii (0.2) away push at about 1.35 units/s, more than the
/// 1 unit/s (λ/dt) the flock rides with its γ-agent (at c1β = 1, members touched a hovering
/// comm-lost member in 3 of 200 fault runs of field-6uav-3down; the README has the command).
/// Every c2 is 2√c1, critically damped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// a and b of the action function φ (0 < a ≤ b).
    pub a: f64,
    /// See [`Gains::a`].
    pub b: f64,
    /// Where the bump function of φ_α starts to fall, as a fraction of r_α.
    pub h_alpha: f64,
    /// Where the bump function of φ_β starts to fall, as a fraction of d_β.
    pub h_beta: f64,
    /// ε of the σ-norm.
    pub epsilon: f64,
    /// κ = r / d: the interaction range over the lattice spacing.
    pub kappa: f64,
    /// d' / d: the distance kept from obstacles over the lattice spacing.
    pub obstacle_ratio: f64,
    /// c1α, c2α: the lattice gradient and the velocity consensus.
    pub c1_alpha: f64,
    /// See [`Gains::c1_alpha`].
    pub c2_alpha: f64,
    /// c1β, c2β: the obstacles' gradient and velocity terms.
    pub c1_beta: f64,
    /// See [`Gains::c1_beta`].
    pub c2_beta: f64,
    /// c1γ, c2γ: the navigational feedback to the γ-agent.
    pub c1_gamma: f64,
    /// See [`Gains::c1_gamma`].
    pub c2_gamma: f64,
}

impl Default for Gains {
    fn default() -> Gains {
        let (c1_alpha, c1_beta, c1_gamma) = (0.5, 5.0, 0.05);
        Gains {
            a: 5.0,
            b: 5.0,
            h_alpha: 0.2,
            h_beta: 0.9,
            epsilon: 0.1,
            kappa: 1.2,
            obstacle_ratio: 0.6,
            c1_alpha,
            c2_alpha: 2.0 * f64::sqrt(c1_alpha),
            c1_beta,
            c2_beta: 2.0 * f64::sqrt(c1_beta),
            c1_gamma,
            c2_gamma: 2.0 * f64::sqrt(c1_gamma),
        }
    }
}

/// σ₁(z) = z / √(1 + z²) [(15)].
pub fn sigma_1(z: f64) -> f64 {
    z / (1.0 + z * z).sqrt()
}

/// The bump function ρ_h [(10)]: 1 on [0, h), a half cosine down to 0 on [h, 1], 0 beyond.
pub fn bump(z: f64, h: f64) -> f64 {
    if (0.0..h).contains(&z) {
        1.0
    } else if (h..=1.0).contains(&z) {
        0.5 * (1.0 + (std::f64::consts::PI * (z - h) / (1.0 - h)).cos())
    } else {
        0.0
    }
}

/// The lattice a flock of spacing d keeps: the gains with every derived constant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lattice {
    /// The constants.
    pub gains: Gains,
    /// d, the lattice spacing (the formation's `spacing`), map units.
    pub d: f64,
    /// r = κ d, the interaction range, map units.
    pub r: f64,
    d_alpha: f64,
    r_alpha: f64,
    d_beta: f64,
    c: f64,
}

impl Lattice {
    /// The lattice of spacing `d` with `gains`.
    pub fn new(d: f64, gains: Gains) -> Lattice {
        let g = gains;
        let sigma = |z: f64| ((1.0 + g.epsilon * z * z).sqrt() - 1.0) / g.epsilon;
        Lattice {
            gains,
            d,
            r: g.kappa * d,
            d_alpha: sigma(d),
            r_alpha: sigma(g.kappa * d),
            d_beta: sigma(g.obstacle_ratio * d),
            c: (g.a - g.b).abs() / (4.0 * g.a * g.b).sqrt(),
        }
    }

    /// ‖z‖_σ = (√(1 + ε‖z‖²) − 1) / ε [(8)]: differentiable everywhere, unlike ‖z‖.
    pub fn sigma_norm(&self, z: DVec3) -> f64 {
        let e = self.gains.epsilon;
        ((1.0 + e * z.length_squared()).sqrt() - 1.0) / e
    }

    /// σ_ε(z) = ∇‖z‖_σ = z / √(1 + ε‖z‖²) [(9)]: n_ij for z = q_j − q_i.
    pub fn sigma_gradient(&self, z: DVec3) -> DVec3 {
        z / (1.0 + self.gains.epsilon * z.length_squared()).sqrt()
    }

    /// φ_α(z) = ρ_h(z / r_α) φ(z − d_α), with φ(z) = ½[(a + b) σ₁(z + c) + (a − b)] [(15), (16)]:
    /// the pairwise action at σ-distance z, attracting (positive) beyond d_α and up to r_α.
    pub fn phi_alpha(&self, z: f64) -> f64 {
        let g = &self.gains;
        let phi = 0.5 * ((g.a + g.b) * sigma_1(z - self.d_alpha + self.c) + (g.a - g.b));
        bump(z / self.r_alpha, g.h_alpha) * phi
    }

    /// a_ij = ρ_h(‖q_j − q_i‖_σ / r_α) [(11)], the spatial adjacency of a pair `z` apart.
    pub fn adjacency(&self, z: DVec3) -> f64 {
        bump(self.sigma_norm(z) / self.r_alpha, self.gains.h_alpha)
    }

    /// φ_β(z) = ρ_h(z / d_β)(σ₁(z − d_β) − 1) [(56)]: the repulsion of an obstacle at σ-distance
    /// z, never attracting, zero from d_β = ‖d'‖_σ.
    pub fn phi_beta(&self, z: f64) -> f64 {
        bump(z / self.d_beta, self.gains.h_beta) * (sigma_1(z - self.d_beta) - 1.0)
    }

    /// Whether two members `distance` apart are α-neighbours (within r).
    pub fn neighbours(&self, distance: f64) -> bool {
        distance < self.r
    }
}

/// Another member as a member knows it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mate {
    /// Where it is.
    pub position: DVec3,
    /// Its velocity (zero for a point member, which has none to agree on).
    pub velocity: DVec3,
}

/// What member i knows when it takes its flocking step.
#[derive(Clone, Copy, Debug)]
pub struct FlockView<'a> {
    /// Its own position.
    pub position: DVec3,
    /// Its own velocity, with inertia; `None` for a point member (the first-order flow).
    pub velocity: Option<DVec3>,
    /// The members within r.
    pub mates: &'a [Mate],
    /// The obstacles near it (only those within d' act).
    pub obstacles: &'a [Obstacle],
    /// The bodies it senses and does not flock with, as points to keep d' from.
    pub bodies: &'a [DVec3],
    /// The γ-agent after its step this iteration, and that step.
    pub gamma: DVec3,
    /// See [`FlockView::gamma`].
    pub gamma_step: DVec3,
    /// Its altitude consensus step (Eqs. 5–6).
    pub climb: f64,
}

/// The control u_i [(59)] in map units per second² (per second for a point member: its
/// velocity beyond the γ-agent's, p_r left out), at time step `dt`.
pub fn control(view: &FlockView, lattice: &Lattice, dt: f64) -> DVec3 {
    let g = &lattice.gains;
    let q = view.position;
    let p = view.velocity.unwrap_or(DVec3::ZERO);
    let second_order = view.velocity.is_some();
    let mut u = DVec3::ZERO;
    for m in view.mates {
        let z = m.position - q;
        u += g.c1_alpha * lattice.phi_alpha(lattice.sigma_norm(z)) * lattice.sigma_gradient(z);
        if second_order {
            u += g.c2_alpha * lattice.adjacency(z) * (m.velocity - p);
        }
    }
    let surfaces = (view.obstacles.iter())
        .filter(|o| o.signed_distance(q) > 0.0)
        .map(|o| o.nearest_surface_point(q));
    // Inside an obstacle is the guard's business.
    for hat in surfaces.chain(view.bodies.iter().copied()) {
        let z = hat - q;
        let zs = lattice.sigma_norm(z);
        if zs >= lattice.d_beta || z == DVec3::ZERO {
            continue;
        }
        u += g.c1_beta * lattice.phi_beta(zs) * lattice.sigma_gradient(z);
        if second_order {
            // The β-agent moves with the member's velocity along the surface [(54)].
            let a = -z.normalize_or_zero();
            let p_hat = p - a * a.dot(p);
            let b = bump(zs / lattice.d_beta, g.h_beta);
            u += g.c2_beta * b * (p_hat - p);
        }
    }
    // In x–y: the altitude is the consensus's.
    let flat = |v: DVec3| v.truncate().extend(0.0);
    u -= g.c1_gamma * flat(q - view.gamma);
    if second_order {
        u -= g.c2_gamma * flat(p - view.gamma_step / dt);
    }
    u
}

/// Member i's step this iteration: the γ-agent's x–y step and the climb, plus the flow's,
/// clamped to `max_step`. The flow is `u dt` for a point member. For one with inertia it is
/// `(p_i + u dt) dt` less the γ-agent's step in x–y, and `u dt²` in z (its altitude is the
/// consensus's: the climb is a position step, not a velocity to agree on).
pub fn member_step(view: &FlockView, lattice: &Lattice, dt: f64, max_step: f64) -> DVec3 {
    let u = control(view, lattice, dt);
    let ride = view.gamma_step.truncate().extend(view.climb);
    let own = match view.velocity {
        None => u * dt,
        Some(p) => {
            let xy = (p + u * dt) * dt - view.gamma_step;
            xy.truncate().extend(u.z * dt * dt)
        }
    };
    ride + own.clamp_length_max(max_step)
}

/// The lattice deviation of a member at `x` [(Definition 3), the scalar reading of echelon's
/// Eq. 22]: the mean |d − ‖x − x_j‖| over the members within r; `None` with none.
pub fn lattice_phi(
    x: DVec3,
    others: impl IntoIterator<Item = DVec3>,
    lattice: &Lattice,
) -> Option<f64> {
    let mut phi = Deviation::new(x);
    others.into_iter().for_each(|y| phi.add(y, lattice));
    phi.value()
}

/// Member i's lattice φ from the swarm's positions, as the record measures it: over the other
/// active `members` within r; `None` with none.
pub fn recorded_phi(
    i: usize,
    position: &[DVec3],
    status: &[crate::world::Status],
    members: &[usize],
    lattice: &Lattice,
) -> Option<f64> {
    let others = (members.iter())
        .filter(|&&j| j != i && status[j] == crate::world::Status::Active)
        .map(|&j| position[j]);
    lattice_phi(position[i], others, lattice)
}

/// [`lattice_phi`] summed one member at a time.
#[derive(Clone, Copy, Debug)]
pub struct Deviation {
    x: DVec3,
    sum: f64,
    n: usize,
}

impl Deviation {
    /// The sum for a member at `x`.
    pub fn new(x: DVec3) -> Deviation {
        Deviation { x, sum: 0.0, n: 0 }
    }

    /// Another member at `y` (counted if within r).
    pub fn add(&mut self, y: DVec3, lattice: &Lattice) {
        let r = (self.x - y).length();
        if lattice.neighbours(r) {
            self.sum += (lattice.d - r).abs();
            self.n += 1;
        }
    }

    /// φ, or `None` with no member within r.
    pub fn value(self) -> Option<f64> {
        (self.n > 0).then(|| self.sum / self.n as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lattice() -> Lattice {
        Lattice::new(1.5, Gains::default())
    }

    #[test]
    fn the_sigma_gradient_is_the_sigma_norms_gradient_by_finite_differences() {
        let l = lattice();
        let z = DVec3::new(0.7, -1.3, 0.4);
        let h = 1e-6;
        let fd = DVec3::new(
            l.sigma_norm(z + DVec3::X * h) - l.sigma_norm(z - DVec3::X * h),
            l.sigma_norm(z + DVec3::Y * h) - l.sigma_norm(z - DVec3::Y * h),
            l.sigma_norm(z + DVec3::Z * h) - l.sigma_norm(z - DVec3::Z * h),
        ) / (2.0 * h);
        assert!((fd - l.sigma_gradient(z)).length() < 1e-8, "{fd}");
        // And it is ‖z‖ for small z, to second order.
        let small = DVec3::new(1e-3, 0.0, 0.0);
        assert!((l.sigma_norm(small) - 0.5 * 1e-6).abs() < 1e-12);
    }

    #[test]
    fn the_bump_is_one_then_falls_smoothly_to_zero() {
        let h = 0.2;
        assert_eq!(bump(0.0, h), 1.0);
        assert_eq!(bump(0.19, h), 1.0);
        assert!((bump(0.6, h) - 0.5).abs() < 1e-12, "half way down");
        assert!(bump(1.0, h).abs() < 1e-15);
        assert_eq!(bump(1.2, h), 0.0);
        assert_eq!(bump(-0.1, h), 0.0);
        // Continuous at h and at 1.
        assert!((bump(h + 1e-9, h) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn phi_alpha_vanishes_at_the_spacing_attracts_beyond_repels_within_and_ends_at_r() {
        let l = lattice();
        let at = |x: f64| l.phi_alpha(l.sigma_norm(DVec3::X * x));
        assert!(at(1.5).abs() < 1e-12, "{}", at(1.5));
        assert!(at(1.6) > 0.0 && at(1.4) < 0.0);
        assert!(at(0.1) < -3.0, "repelling close in: {}", at(0.1));
        assert_eq!(at(1.81), 0.0, "beyond r = 1.8");
        // With a = b, φ is an odd function of z − d_α (c = 0), before the bump.
        let k = Lattice::new(1.5, Gains::default());
        assert_eq!(k.c, 0.0);
    }

    #[test]
    fn the_lattice_force_is_minus_the_gradient_of_the_pair_potential() {
        // ψ_α(z) = ∫_{d_α}^{z} φ_α(s) ds [(16)]; the force on i, c1α φ_α(‖q_j − q_i‖_σ) n_ij,
        // is −c1α ∇_{q_i} ψ_α(‖q_j − q_i‖_σ): checked by finite differences of a Simpson sum.
        let l = lattice();
        let psi = |z: f64| {
            let n = 2000;
            let (a, b) = (l.d_alpha, z);
            let h = (b - a) / n as f64;
            (0..=n)
                .map(|k| {
                    let w = if k == 0 || k == n {
                        1.0
                    } else if k % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    w * l.phi_alpha(a + k as f64 * h)
                })
                .sum::<f64>()
                * h
                / 3.0
        };
        let qj = DVec3::new(1.2, 0.6, 0.1);
        let qi = DVec3::new(0.1, -0.2, 0.0);
        let energy = |q: DVec3| l.gains.c1_alpha * psi(l.sigma_norm(qj - q));
        let h = 1e-5;
        let grad = DVec3::new(
            energy(qi + DVec3::X * h) - energy(qi - DVec3::X * h),
            energy(qi + DVec3::Y * h) - energy(qi - DVec3::Y * h),
            energy(qi + DVec3::Z * h) - energy(qi - DVec3::Z * h),
        ) / (2.0 * h);
        let view = FlockView {
            position: qi,
            velocity: None,
            mates: &[Mate {
                position: qj,
                velocity: DVec3::ZERO,
            }],
            obstacles: &[],
            bodies: &[],
            gamma: qi,
            gamma_step: DVec3::ZERO,
            climb: 0.0,
        };
        let u = control(&view, &l, 0.1);
        assert!((u + grad).length() < 1e-6, "u {u}, −∇ {}", -grad);
        assert!(u.length() > 0.01);
    }

    #[test]
    fn phi_beta_only_repels_and_ends_at_d_prime() {
        let l = lattice();
        let at = |x: f64| l.phi_beta(l.sigma_norm(DVec3::X * x));
        assert!(at(0.2) < at(0.5) && at(0.5) < 0.0);
        assert_eq!(at(0.9), 0.0, "d' = 0.6 · 1.5");
        assert!((0..100).all(|k| at(k as f64 * 0.01) <= 0.0));
    }

    #[test]
    fn an_obstacle_pushes_a_member_straight_away_from_its_nearest_surface_point() {
        let l = lattice();
        let cylinder = Obstacle::Cylinder {
            base: glam::DVec2::new(0.0, 0.0),
            radius: 1.0,
            height: 10.0,
        };
        let q = DVec3::new(1.4, 0.0, 5.0);
        let view = FlockView {
            position: q,
            velocity: None,
            mates: &[],
            obstacles: &[cylinder],
            bodies: &[],
            gamma: q,
            gamma_step: DVec3::ZERO,
            climb: 0.0,
        };
        let u = control(&view, &l, 0.1);
        assert!(u.x > 0.0 && u.y.abs() < 1e-12 && u.z.abs() < 1e-12, "{u}");
    }

    #[test]
    fn a_sensed_body_repels_within_d_prime_and_outruns_the_ride_two_radii_away() {
        let l = lattice();
        let body = [DVec3::new(0.0, 0.0, 5.0)];
        let view = |x: f64| FlockView {
            position: DVec3::new(x, 0.0, 5.0),
            velocity: None,
            mates: &[],
            obstacles: &[],
            bodies: &body,
            gamma: DVec3::new(x, 0.0, 5.0),
            gamma_step: DVec3::ZERO,
            climb: 0.0,
        };
        assert_eq!(
            control(&view(0.95), &l, 0.1),
            DVec3::ZERO,
            "beyond d' = 0.9"
        );
        let u = control(&view(0.2), &l, 0.1);
        assert!(u.x > 1.0 && u.y == 0.0 && u.z == 0.0, "{u}");
    }

    #[test]
    fn the_navigational_feedback_is_a_spring_and_damper_to_the_gamma_agent() {
        let l = lattice();
        let g = l.gains;
        let view = FlockView {
            position: DVec3::new(2.0, 0.0, 1.0),
            velocity: Some(DVec3::new(0.0, 0.5, 0.0)),
            mates: &[],
            obstacles: &[],
            bodies: &[],
            gamma: DVec3::ZERO,
            gamma_step: DVec3::new(0.1, 0.0, 0.0),
            climb: 0.0,
        };
        let u = control(&view, &l, 0.1);
        // In x–y only: the altitude 1 above the γ-agent is the consensus's to close.
        let want = -g.c1_gamma * DVec3::new(2.0, 0.0, 0.0)
            - g.c2_gamma * (DVec3::new(0.0, 0.5, 0.0) - DVec3::new(1.0, 0.0, 0.0));
        assert!((u - want).length() < 1e-12, "{u} vs {want}");
        // A point member rides the γ-agent's step, plus the spring alone.
        let point = FlockView {
            velocity: None,
            climb: -0.2,
            ..view
        };
        let step = member_step(&point, &l, 0.1, 0.3);
        let want = DVec3::new(0.1, 0.0, -0.2) - 0.1 * g.c1_gamma * DVec3::new(2.0, 0.0, 0.0);
        assert!((step - want).length() < 1e-12, "{step}");
    }
}
