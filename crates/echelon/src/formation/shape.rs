//! Formation shapes (SPEC 4.2): slot offsets from the virtual leader, in the formation frame
//! (+x toward the target, +y to its left). The first slot of a polygon is its "top" vertex.

use glam::DVec2;
use std::f64::consts::{FRAC_1_SQRT_2, TAU};

/// The shape a scenario asks for (`formation.shape`).
#[derive(Clone, Debug, PartialEq)]
pub enum ShapeKind {
    /// The paper's rule: 3 → triangle, 4 → square, even ≥ 6 → N-gon around the virtual leader,
    /// odd ≥ 5 → (N+1)-gon with the virtual leader on its top vertex; 2 → pair, 1 → point.
    /// Beyond 64 members, the grid.
    Auto,
    /// The paper's rule, but four members take its Fig. 5b's "virtual leader-centred
    /// triangle": three on a triangle round the virtual leader, one on it, every outer member
    /// `spacing` from the centre one (`formation.four = "centred-triangle"`).
    AutoCentred,
    /// Regular N-gon centred on the virtual leader (pair and point below 3).
    Polygon,
    /// A column along the direction of travel, the virtual leader at its middle.
    Line,
    /// A V with the virtual leader at the apex, arms at 45° behind it.
    Wedge,
    /// Rows and columns of `spacing`, centred on the virtual leader.
    Grid,
    /// A front: this many rows across the direction of travel, as many columns as it takes
    /// (a large swarm that must stay shallow along its path).
    Rows(usize),
    /// Concentric rings `spacing` apart round the virtual leader (a member on it), each as full
    /// as `spacing` along it allows, the outermost spread evenly round.
    Rings,
    /// A filled hexagon: the points of a triangular lattice of side `spacing` nearest the
    /// virtual leader (the densest packing at that spacing).
    Filled,
    /// Offsets given by the scenario, in the formation frame.
    Custom(Vec<DVec2>),
}

/// Slots for a number of members: a name for the events and the offsets, formation frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    /// The shape's name, for the events (`6-gon`, `grid 5x4`, …).
    pub name: String,
    /// The slots, formation frame, map units.
    pub offsets: Vec<DVec2>,
}

impl ShapeKind {
    /// The word for it in `formation.shape`.
    pub fn as_str(&self) -> &'static str {
        match self {
            ShapeKind::Auto | ShapeKind::AutoCentred => "auto",
            ShapeKind::Polygon => "polygon",
            ShapeKind::Line => "line",
            ShapeKind::Wedge => "wedge",
            ShapeKind::Grid => "grid",
            ShapeKind::Rows(_) => "rows",
            ShapeKind::Rings => "rings",
            ShapeKind::Filled => "filled",
            ShapeKind::Custom(_) => "custom",
        }
    }

    /// The kind to use for `n` members. A custom shape only fits the count it was written for;
    /// after a loss the swarm re-forms with the auto rule (SPEC 4.6).
    pub fn for_count(&self, n: usize) -> ShapeKind {
        match self {
            ShapeKind::Custom(offsets) if offsets.len() != n => ShapeKind::Auto.for_count(n),
            // A ring of thousands is no formation: a large swarm's auto shape is the grid.
            ShapeKind::Auto | ShapeKind::AutoCentred if n > super::EXACT_MAX => ShapeKind::Grid,
            other => other.clone(),
        }
    }

    /// The slots for `n` members at side length `spacing`. `Custom` must have exactly `n`
    /// offsets (see [`Self::for_count`]).
    pub fn slots(&self, n: usize, spacing: f64) -> Shape {
        let s = spacing;
        match self {
            // Odd N ≥ 5: the virtual leader takes the top vertex of an (N+1)-gon, the members
            // the other N.
            ShapeKind::Auto if n >= 5 && n % 2 == 1 => {
                let ring = polygon(n + 1, s).offsets;
                let top = ring[0];
                Shape {
                    name: format!("{}-gon, leader on a vertex", n + 1),
                    offsets: ring[1..].iter().map(|v| *v - top).collect(),
                }
            }
            ShapeKind::Auto => polygon(n, s),
            ShapeKind::AutoCentred if n == 4 => {
                // The triangle whose circumradius is the spacing, and its centre.
                let ring = polygon(3, s * 3f64.sqrt()).offsets;
                Shape {
                    name: "centred triangle".into(),
                    offsets: [DVec2::ZERO].into_iter().chain(ring).collect(),
                }
            }
            ShapeKind::AutoCentred => ShapeKind::Auto.slots(n, s),
            ShapeKind::Polygon => polygon(n, s),
            ShapeKind::Line => Shape {
                name: "line".into(),
                offsets: (0..n)
                    .map(|k| DVec2::new(((n as f64 - 1.0) / 2.0 - k as f64) * s, 0.0))
                    .collect(),
            },
            ShapeKind::Wedge => Shape {
                name: "wedge".into(),
                offsets: (0..n)
                    .map(|k| {
                        let rank = (k / 2 + 1) as f64;
                        let side = if k % 2 == 0 { 1.0 } else { -1.0 };
                        DVec2::new(-rank * s * FRAC_1_SQRT_2, side * rank * s * FRAC_1_SQRT_2)
                    })
                    .collect(),
            },
            ShapeKind::Grid | ShapeKind::Rows(_) => {
                let (rows, cols) = match self {
                    ShapeKind::Rows(r) => {
                        let r = (*r).clamp(1, n.max(1));
                        (r, n.div_ceil(r))
                    }
                    _ => {
                        let cols = (n as f64).sqrt().ceil().max(1.0) as usize;
                        (n.div_ceil(cols.max(1)), cols)
                    }
                };
                let kind = if matches!(self, ShapeKind::Rows(_)) {
                    "rows"
                } else {
                    "grid"
                };
                // Shifted so that the slots average to the leader (a short last row leaves the
                // rectangle's centre off their mean): a swarm spawned on its slots is in shape.
                let mut offsets: Vec<DVec2> = (0..n)
                    .map(|k| {
                        let (r, c) = ((k / cols) as f64, (k % cols) as f64);
                        DVec2::new(
                            ((rows as f64 - 1.0) / 2.0 - r) * s,
                            ((cols as f64 - 1.0) / 2.0 - c) * s,
                        )
                    })
                    .collect();
                let mean = offsets.iter().sum::<DVec2>() / n.max(1) as f64;
                for o in &mut offsets {
                    *o -= mean;
                }
                Shape {
                    name: format!("{kind} {rows}x{cols}"),
                    offsets,
                }
            }
            ShapeKind::Rings => rings(n, s),
            ShapeKind::Filled => filled(n, s),
            ShapeKind::Custom(offsets) => {
                debug_assert_eq!(offsets.len(), n, "custom shape used for another count");
                Shape {
                    name: "custom".into(),
                    offsets: offsets.iter().take(n).copied().collect(),
                }
            }
        }
    }
}

/// `n` slots on rings of radius k·s (k = 0, 1, …), ring k holding ⌊2πk⌋ (one at the centre).
fn rings(n: usize, s: f64) -> Shape {
    let mut offsets = Vec::with_capacity(n);
    let mut k = 0usize;
    while offsets.len() < n {
        let capacity = if k == 0 {
            1
        } else {
            (TAU * k as f64).floor() as usize
        };
        let take = capacity.min(n - offsets.len());
        offsets.extend((0..take).map(|j| {
            let a = TAU * j as f64 / take as f64;
            DVec2::new(a.cos(), a.sin()) * (k as f64 * s)
        }));
        k += 1;
    }
    Shape {
        name: format!("{} rings", k.saturating_sub(1)),
        offsets: mean_centred(offsets),
    }
}

/// The `n` points of the triangular lattice of side `s` nearest the origin (ties by angle, so
/// the patch is the same whatever the order the lattice is scanned in).
fn filled(n: usize, s: f64) -> Shape {
    // Enough lattice rows to hold n: a hexagon of radius R holds about 3.6 (R/s)² points.
    let reach = ((n as f64 / 3.0).sqrt().ceil() as i64) + 2;
    let (ex, ey) = (
        DVec2::new(s, 0.0),
        DVec2::new(s / 2.0, s * 3f64.sqrt() / 2.0),
    );
    let mut points: Vec<DVec2> = (-reach..=reach)
        .flat_map(|a| (-reach..=reach).map(move |b| ex * a as f64 + ey * b as f64))
        .collect();
    let key = |p: &DVec2| (p.length(), p.y.atan2(p.x));
    points.sort_by(|a, b| {
        let (ka, kb) = (key(a), key(b));
        ka.0.total_cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    });
    points.truncate(n);
    Shape {
        name: "filled hexagon".into(),
        offsets: mean_centred(points),
    }
}

/// Shifted so that the slots average to the leader: a swarm spawned on its slots is in shape.
fn mean_centred(mut offsets: Vec<DVec2>) -> Vec<DVec2> {
    let mean = offsets.iter().sum::<DVec2>() / offsets.len().max(1) as f64;
    for o in &mut offsets {
        *o -= mean;
    }
    offsets
}

/// Regular n-gon of side `s` centred on the origin, vertex 0 on +x; pair and point below 3.
fn polygon(n: usize, s: f64) -> Shape {
    match n {
        0 => Shape {
            name: "empty".into(),
            offsets: vec![],
        },
        1 => Shape {
            name: "point".into(),
            offsets: vec![DVec2::ZERO],
        },
        2 => Shape {
            name: "pair".into(),
            offsets: vec![DVec2::new(0.0, s / 2.0), DVec2::new(0.0, -s / 2.0)],
        },
        n => {
            let circumradius = s / (2.0 * (std::f64::consts::PI / n as f64).sin());
            let name = match n {
                3 => "triangle".to_string(),
                4 => "square".to_string(),
                n => format!("{n}-gon"),
            };
            Shape {
                name,
                offsets: (0..n)
                    .map(|k| {
                        let a = TAU * k as f64 / n as f64;
                        DVec2::new(a.cos(), a.sin()) * circumradius
                    })
                    .collect(),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: f64 = 1.5;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    /// Sides of a closed ring of points.
    fn ring_sides(points: &[DVec2]) -> Vec<f64> {
        (0..points.len())
            .map(|k| (points[k] - points[(k + 1) % points.len()]).length())
            .collect()
    }

    #[test]
    fn polygons_have_equal_sides_and_centre_on_the_leader() {
        for n in 3..=12 {
            for kind in [ShapeKind::Polygon, ShapeKind::Auto] {
                if kind == ShapeKind::Auto && n % 2 == 1 && n >= 5 {
                    continue;
                }
                let shape = kind.slots(n, S);
                assert_eq!(shape.offsets.len(), n);
                assert!(
                    ring_sides(&shape.offsets).iter().all(|d| close(*d, S)),
                    "{n}"
                );
                let centroid = shape.offsets.iter().sum::<DVec2>() / n as f64;
                assert!(centroid.length() < 1e-12);
                assert!(
                    close(shape.offsets[0].y, 0.0) && shape.offsets[0].x > 0.0,
                    "top points ahead"
                );
            }
        }
        assert_eq!(ShapeKind::Auto.slots(3, S).name, "triangle");
        assert_eq!(ShapeKind::Auto.slots(4, S).name, "square");
        let centred = ShapeKind::AutoCentred.slots(4, S);
        assert_eq!(centred.name, "centred triangle");
        assert_eq!(centred.offsets[0], DVec2::ZERO);
        for (k, o) in centred.offsets[1..].iter().enumerate() {
            assert!(
                (o.length() - S).abs() < 1e-12,
                "outer member {k} at the spacing"
            );
            let next = centred.offsets[1 + (k + 1) % 3];
            assert!(((*o - next).length() - S * 3f64.sqrt()).abs() < 1e-12);
        }
        for n in [3, 5, 6, 7] {
            assert_eq!(
                ShapeKind::AutoCentred.slots(n, S),
                ShapeKind::Auto.slots(n, S)
            );
        }
    }

    #[test]
    fn odd_auto_puts_the_leader_on_a_vertex_of_an_n_plus_one_gon() {
        for n in [5, 7, 9, 11] {
            let shape = ShapeKind::Auto.slots(n, S);
            assert_eq!(shape.offsets.len(), n);
            // The leader (origin) closes the ring: origin, slot 0, ..., slot n-1.
            let mut ring = vec![DVec2::ZERO];
            ring.extend(&shape.offsets);
            assert!(
                ring_sides(&ring).iter().all(|d| close(*d, S)),
                "{n}: {:?}",
                ring_sides(&ring)
            );
            // The leader is the top: every member is behind it.
            assert!(shape.offsets.iter().all(|p| p.x < 0.0));
        }
    }

    #[test]
    fn pair_and_point() {
        let pair = ShapeKind::Auto.slots(2, S).offsets;
        assert!(close((pair[0] - pair[1]).length(), S));
        assert!(
            close((pair[0] + pair[1]).length(), 0.0),
            "leader at the midpoint"
        );
        assert_eq!(ShapeKind::Auto.slots(1, S).offsets, vec![DVec2::ZERO]);
    }

    #[test]
    fn line_wedge_grid_have_spacing_between_neighbours() {
        for n in 1..=10 {
            let line = ShapeKind::Line.slots(n, S).offsets;
            for k in 1..n {
                assert!(close((line[k] - line[k - 1]).length(), S));
            }
            let wedge = ShapeKind::Wedge.slots(n, S).offsets;
            for k in 0..n {
                // Each member is `spacing` from the previous one on its arm (the apex for rank 1).
                let prev = if k >= 2 { wedge[k - 2] } else { DVec2::ZERO };
                assert!(close((wedge[k] - prev).length(), S), "wedge {n} slot {k}");
            }
            let grid = ShapeKind::Grid.slots(n, S).offsets;
            for (k, p) in grid.iter().enumerate() {
                let nearest = grid
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != k)
                    .map(|(_, q)| (*p - *q).length())
                    .fold(f64::INFINITY, f64::min);
                assert!(n == 1 || close(nearest, S), "grid {n}");
            }
        }
    }

    #[test]
    fn rings_and_filled_hexagons_keep_spacing_and_centre_on_the_leader() {
        for n in [1, 2, 7, 19, 50, 500, 3000] {
            for kind in [ShapeKind::Rings, ShapeKind::Filled] {
                let p = kind.slots(n, S).offsets;
                assert_eq!(p.len(), n, "{kind:?} {n}");
                let mean = p.iter().sum::<DVec2>() / n as f64;
                assert!(mean.length() < 1e-9, "{kind:?} {n}: mean {mean}");
                // Brute force: no two slots closer than the spacing allows (a ring's chord is
                // at least 2k·s·sin(1/(2k)) ≥ 0.958 s).
                let mut nearest = f64::INFINITY;
                for a in 0..n {
                    for b in a + 1..n {
                        nearest = nearest.min((p[a] - p[b]).length());
                    }
                }
                let floor = if kind == ShapeKind::Rings {
                    0.95
                } else {
                    1.0 - 1e-9
                };
                assert!(n == 1 || nearest >= floor * S, "{kind:?} {n}: {nearest}");
                // Compact: within the radius of a disc of n cells of the lattice, and a bit.
                let radius = p.iter().map(|q| q.length()).fold(0.0, f64::max);
                assert!(
                    radius <= S * ((n as f64 / 2.7).sqrt() + 1.5),
                    "{kind:?} {n}: {radius}"
                );
            }
        }
    }

    #[test]
    fn custom_falls_back_to_auto_for_another_count() {
        let custom = ShapeKind::Custom(vec![
            DVec2::new(1.0, 0.0),
            DVec2::new(-1.0, 0.0),
            DVec2::new(0.0, 2.0),
        ]);
        assert_eq!(custom.slots(3, S).offsets[2], DVec2::new(0.0, 2.0));
        assert_eq!(custom.for_count(2), ShapeKind::Auto);
    }
}
