//! Wind: a constant mean plus Dryden turbulence (MIL-F-8785C, low altitude), and the Gaussian
//! draws that drive it and the navigation error.
//!
//! Low-altitude Dryden (below 1,000 ft), with h the altitude in feet (at least 10):
//! - σ_w = 0.1·W₂₀, σ_u = σ_v = σ_w / (0.177 + 0.000823·h)^0.4, W₂₀ the wind speed at 20 ft
//!   (light 15 kt, moderate 30 kt, severe 45 kt);
//! - L_w = h, L_u = L_v = h / (0.177 + 0.000823·h)^1.2;
//! - u (along the mean wind, or +x in calm air) has the first-order form σ_u·√(2L_u/πV) /
//!   (1 + (L_u/V)s); v and w the second-order σ·√(L/πV)·(1 + √3(L/V)s) / (1 + (L/V)s)².
//!
//! The field is frozen and carried past the vehicle at V, the mean wind's speed but at least
//! 1 m/s (a hovering multicopter has no airspeed of its own to carry it). Each member meets its
//! own realisation, drawn from its own stream: gusts are not shared across the swarm (harsher
//! on the formation than a shared field would be).

use glam::DVec3;
use rand::{Rng, RngExt};

/// One draw of three independent standard normals (Box–Muller).
pub fn normal3(rng: &mut impl Rng) -> DVec3 {
    let mut pair = || {
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random();
        let r = (-2.0 * u1.ln()).sqrt();
        let a = std::f64::consts::TAU * u2;
        (r * a.cos(), r * a.sin())
    };
    let (a, b) = pair();
    let (c, _) = pair();
    DVec3::new(a, b, c)
}

/// The turbulence's intensity: W₂₀, m/s.
pub const LIGHT: f64 = 15.0 * KNOT;
/// Moderate turbulence's W₂₀, m/s.
pub const MODERATE: f64 = 30.0 * KNOT;
/// Severe turbulence's W₂₀, m/s.
pub const SEVERE: f64 = 45.0 * KNOT;
const KNOT: f64 = 1852.0 / 3600.0;
const FOOT: f64 = 0.3048;

/// The Dryden model's scales at one altitude and intensity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dryden {
    /// σ_u, σ_v, σ_w, m/s.
    pub sigma: DVec3,
    /// L_u, L_v, L_w, m.
    pub length: DVec3,
    /// The speed the field is carried at, m/s.
    pub speed: f64,
}

impl Dryden {
    /// MIL-F-8785C's low-altitude scales for W₂₀ (m/s) at `altitude` (m), carried at `speed`.
    pub fn new(w20: f64, altitude: f64, speed: f64) -> Dryden {
        let h = (altitude / FOOT).clamp(10.0, 1000.0);
        let k = 0.177 + 0.000823 * h;
        let sw = 0.1 * w20;
        let su = sw / k.powf(0.4);
        let lu = h / k.powf(1.2) * FOOT;
        Dryden {
            sigma: DVec3::new(su, su, sw),
            length: DVec3::new(lu, lu, h * FOOT),
            speed: speed.max(1.0),
        }
    }
}

/// One member's turbulence: the filters' states, in wind axes (u along the mean wind).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Gust {
    u: f64,
    v: [f64; 2],
    w: [f64; 2],
}

impl Gust {
    /// A state drawn from the filters' stationary distribution, so that the gusts are at full
    /// strength from the start (from rest, u's variance would take L_u/V, 36 s at 5 m in calm
    /// air, to build). The second-order pair's stationary covariance is σ²/2, σ²/4, σ²/4.
    pub fn start(d: &Dryden, rng: &mut impl Rng) -> Gust {
        let (a, b) = (normal3(rng), normal3(rng));
        let pair = |sigma: f64, n0: f64, n1: f64| {
            let x0 = sigma * std::f64::consts::FRAC_1_SQRT_2 * n0;
            [x0, x0 / 2.0 + sigma / (2.0 * std::f64::consts::SQRT_2) * n1]
        };
        Gust {
            u: d.sigma.x * a.x,
            v: pair(d.sigma.y, a.y, b.x),
            w: pair(d.sigma.z, a.z, b.y),
        }
    }

    /// Advances the filters by `h` seconds on the draws `n` and returns the gust, wind axes.
    pub fn step(&mut self, d: &Dryden, n: DVec3, h: f64) -> DVec3 {
        let tau = d.length / d.speed;
        let phi = (-h / tau.x).exp();
        self.u = phi * self.u + d.sigma.x * (1.0 - phi * phi).sqrt() * n.x;
        let second = |x: &mut [f64; 2], sigma: f64, tau: f64, n: f64| {
            let a = h / tau;
            x[0] += -a * x[0] + sigma * a.sqrt() * n;
            x[1] += a * (x[0] - x[1]);
            3f64.sqrt() * x[0] + (1.0 - 3f64.sqrt()) * x[1]
        };
        let v = second(&mut self.v, d.sigma.y, tau.y, n.y);
        let w = second(&mut self.w, d.sigma.z, tau.z, n.z);
        DVec3::new(self.u, v, w)
    }
}

/// Wind axes to world: u along the mean wind's horizontal direction (+x in calm air), v to its
/// left, w up.
pub fn to_world(mean: DVec3, gust: DVec3) -> DVec3 {
    let along = mean.truncate().try_normalize().unwrap_or(glam::DVec2::X);
    let left = along.perp();
    (along * gust.x + left * gust.y).extend(gust.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_scales_follow_mil_f_8785c() {
        // At 16.4 ft (5 m), light: σ_w = 0.772 m/s, σ_u = σ_w / 0.1905^0.4, L_u = h / 0.1905^1.2.
        let d = Dryden::new(LIGHT, 5.0, 0.0);
        let k: f64 = 0.177 + 0.000823 * (5.0 / FOOT);
        assert!((d.sigma.z - 0.7717).abs() < 1e-3, "{d:?}");
        assert!((d.sigma.x - d.sigma.z / k.powf(0.4)).abs() < 1e-12);
        assert!((d.length.z - 5.0).abs() < 1e-9);
        assert!((d.length.x - 5.0 / k.powf(1.2)).abs() < 1e-9);
        assert_eq!(d.speed, 1.0, "a calm field is carried at 1 m/s");
    }

    /// Long runs of each filter give the specified variances (within sampling error).
    #[test]
    fn the_gusts_have_the_specified_variance() {
        let d = Dryden::new(MODERATE, 10.0, 5.0);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut g = Gust::start(&d, &mut rng);
        let (h, n) = (0.01, 400_000);
        let mut sum2 = DVec3::ZERO;
        for _ in 0..n {
            let x = g.step(&d, normal3(&mut rng), h);
            sum2 += x * x;
        }
        let ratio = (sum2 / n as f64).powf(0.5) / d.sigma;
        assert!(
            ratio.cmpgt(DVec3::splat(0.9)).all() && ratio.cmplt(DVec3::splat(1.1)).all(),
            "σ measured / σ specified: {ratio}"
        );
    }

    /// Started from the stationary state, the ensemble has the full variance at once.
    #[test]
    fn a_started_gust_is_at_full_strength_from_the_first_step() {
        let d = Dryden::new(LIGHT, 5.0, 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let n = 40_000;
        let mut sum2 = DVec3::ZERO;
        for _ in 0..n {
            let mut g = Gust::start(&d, &mut rng);
            let x = g.step(&d, normal3(&mut rng), 0.002);
            sum2 += x * x;
        }
        let ratio = (sum2 / n as f64).powf(0.5) / d.sigma;
        assert!(
            ratio.cmpgt(DVec3::splat(0.97)).all() && ratio.cmplt(DVec3::splat(1.03)).all(),
            "σ at the start / σ specified: {ratio}"
        );
    }

    #[test]
    fn normals_have_unit_variance() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let n = 100_000;
        let (mut s, mut s2) = (DVec3::ZERO, DVec3::ZERO);
        for _ in 0..n {
            let x = normal3(&mut rng);
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs().max_element() < 0.02 && (var - 1.0).abs().max_element() < 0.02);
    }
}
