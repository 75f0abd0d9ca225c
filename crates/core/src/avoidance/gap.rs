//! Eqs 16-21: the leader's next path point between two obstacles.
//!
//! For a ray hit C_i on one obstacle (distance d_C, bearing φ_C from the
//! leader's heading) and B_j on the other (d_B, φ_B):
//!
//! ```text
//! α1    = |φ_C − φ_B|                                  angle between the rays
//! d_ij  = sqrt(d_C² + d_B² − 2 d_C d_B cos α1)          (16)
//! α2    = acos((d_C − d_B cos α1) / d_ij)               (17)  angle at C_i
//! r_1wp = sqrt(d_C² + (d_ij/2)² − d_C d_ij cos α2)      (18)  corrected
//! α3    = acos((d_C − (d_ij/2) cos α2) / r_1wp)         (19)  angle at the leader
//! θ_1   = φ_C − α3                                      (20)
//! X_1wp = X_1 + r_1wp (cos θ_1, sin θ_1)                (21)
//! ```
//!
//! Corrections to the paper: eq 18 is printed `d_C² + ½ d_ij² − 2 d_C d_j
//! cos α2`, which is not the law of cosines in the triangle leader–C–
//! midpoint; the line above is. The paper writes α1 = |φ_C| + |φ_B|, which
//! equals |φ_C − φ_B| when the two rays lie on opposite sides of the
//! heading (its Fig. 6); the difference form also holds when both lie on one
//! side. Eq 20 as printed holds for C to the left of B (φ_C > φ_B); with the
//! sides swapped the sign of α3 flips. Angles between rays are wrapped to
//! (−π, π], so the rule also holds for fields of view wider than 180°. The
//! point is the midpoint of C_i and B_j, which the tests check.

use crate::geometry::{wrap_angle, Vec2};
use crate::robot::Pose;
use crate::sensing::Beam;
use crate::world::ObstacleId;

/// A range-sensor hit in the leader's polar frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PolarHit {
    /// m
    pub distance: f64,
    /// rad from the heading, left positive
    pub bearing: f64,
}

/// The path point of eqs 16-20 in the leader's polar frame, with the
/// width of the gap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GapPoint {
    /// d_ij, the distance between the two hits (m).
    pub width: f64,
    /// r_1wp, the distance to the path point (m).
    pub range: f64,
    /// θ_1, the bearing of the path point from the heading (rad).
    pub bearing: f64,
}

fn acos_clamped(x: f64) -> f64 {
    x.clamp(-1.0, 1.0).acos()
}

/// Eq 16: the distance between hits `c` and `b`.
pub fn hit_distance(c: PolarHit, b: PolarHit) -> f64 {
    let alpha1 = wrap_angle(c.bearing - b.bearing).abs();
    let sq = c.distance * c.distance + b.distance * b.distance
        - 2.0 * c.distance * b.distance * alpha1.cos();
    sq.max(0.0).sqrt()
}

/// Eqs 16-20: the point halfway between hits `c` and `b`.
pub fn gap_point(c: PolarHit, b: PolarHit) -> GapPoint {
    let alpha1 = wrap_angle(c.bearing - b.bearing).abs();
    let d_ij = hit_distance(c, b);
    if d_ij == 0.0 {
        return GapPoint {
            width: 0.0,
            range: c.distance,
            bearing: c.bearing,
        };
    }
    let (dc, db) = (c.distance, b.distance);
    let alpha2 = acos_clamped((dc - db * alpha1.cos()) / d_ij);
    let half = d_ij / 2.0;
    let r = (dc * dc + half * half - dc * d_ij * alpha2.cos())
        .max(0.0)
        .sqrt();
    if r == 0.0 {
        return GapPoint {
            width: d_ij,
            range: 0.0,
            bearing: c.bearing,
        };
    }
    let alpha3 = acos_clamped((dc - half * alpha2.cos()) / r);
    let side = if wrap_angle(c.bearing - b.bearing) >= 0.0 {
        1.0
    } else {
        -1.0
    };
    GapPoint {
        width: d_ij,
        range: r,
        bearing: c.bearing - side * alpha3,
    }
}

/// Eq 21: the path point X_1wp = X_1 + r_1wp (cos θ_1, sin θ_1) in world
/// coordinates, for the leader at `pose` (θ_1 measured from its heading).
pub fn waypoint(pose: Pose, gp: GapPoint) -> Vec2 {
    pose.pos + Vec2::from_polar(pose.theta + gp.bearing, gp.range)
}

/// The paper's search for the bottleneck: over every pair (C_i, B_j), keep
/// the smallest d_ij/2 in d_m (starting at infinity). Returns the indices
/// of the pair and d_m, or `None` when either side is empty.
///
/// Eq 16's d_ij is the distance between the two hits, so the pairs are
/// first measured between the hits' points (a sine and a cosine a hit,
/// where eq 16 takes a cosine a pair: this search was the leader's
/// costliest step); eq 16 itself then decides among the pairs within
/// rounding of the least, in the paper's order, so the pair and d_m are
/// those of the search over every pair by eq 16 to the bit (a test keeps
/// that search to compare).
pub fn narrowest(cs: &[PolarHit], bs: &[PolarHit]) -> Option<(usize, usize, f64)> {
    if cs.is_empty() || bs.is_empty() {
        return None;
    }
    let point = |h: &PolarHit| Vec2::from_polar(h.bearing, h.distance);
    NARROWEST.with_borrow_mut(|points| {
        points.clear();
        points.extend(bs.iter().chain(cs).map(point));
        let (b_points, c_points) = points.split_at(bs.len());
        let mut least = f64::INFINITY;
        for c in c_points {
            for b in b_points {
                least = least.min((*c - *b).length_squared());
            }
        }
        // Eq 16's rounding is a few ulps of d_C² + d_B² (its cancellation
        // when the hits are near each other), the points' of their
        // squared lengths: within this of the least, a pair may be the
        // one eq 16 finds least.
        let far = cs.iter().chain(bs).map(|h| h.distance).fold(0.0, f64::max);
        let within = least + 1e-9 * (far * far).max(1e-300);
        let mut d_m = f64::INFINITY;
        let mut best = None;
        for (i, c) in c_points.iter().enumerate() {
            for (j, b) in b_points.iter().enumerate() {
                if (*c - *b).length_squared() > within {
                    continue;
                }
                let half = hit_distance(cs[i], bs[j]) / 2.0;
                if half < d_m {
                    d_m = half;
                    best = Some((i, j, d_m));
                }
            }
        }
        best
    })
}

thread_local! {
    /// The hits' points of [`narrowest`] (B's, then C's), one buffer a
    /// thread.
    static NARROWEST: std::cell::RefCell<Vec<Vec2>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// A gap between two obstacles, in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gap {
    /// The bottleneck's hit on the first obstacle (C_i) and the second (B_j).
    pub c: Vec2,
    pub b: Vec2,
    /// X_1wp of eq 21: the midpoint of C_i and B_j.
    pub mid: Vec2,
    /// d_ij, m.
    pub width: f64,
    /// Unit normal of the gap, from the leader's side to the far side.
    pub normal: Vec2,
    pub obstacles: (ObstacleId, ObstacleId),
}

impl Gap {
    /// The least the gap's true width can be, seen from `from` by rays
    /// `spacing` rad apart. The hits are points of the two surfaces, so
    /// d_ij is never narrower than the true bottleneck; it is wider by as
    /// much as the surfaces recede within a ray spacing of it, taken as
    /// that spacing's arc at each hit's range (a gap read from afar is
    /// known only loosely; close, tightly).
    pub fn least_width(&self, from: Vec2, spacing: f64) -> f64 {
        self.width - (self.c.distance(from) + self.b.distance(from)) * spacing
    }
}

/// The angle between neighbouring rays of a scan, rad (0 with fewer than
/// two).
pub fn ray_spacing(scan: &[Beam]) -> f64 {
    match scan {
        [a, b, ..] => (b.bearing - a.bearing).abs(),
        _ => 0.0,
    }
}

/// Every gap between two obstacles in the scan, with eqs 16-21.
pub fn gaps_in_scan(pose: Pose, scan: &[Beam]) -> Vec<Gap> {
    let mut out = Vec::new();
    gaps_into(pose, scan, &mut out);
    out
}

/// Buffers the gap finder reuses from scan to scan (one set a thread): a
/// plan allocates nothing once warm.
struct Scratch {
    ids: Vec<ObstacleId>,
    a: Vec<PolarHit>,
    b: Vec<PolarHit>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = const {
        std::cell::RefCell::new(Scratch {
            ids: Vec::new(),
            a: Vec::new(),
            b: Vec::new(),
        })
    };
}

/// [`gaps_in_scan`] into `out`: obstacles by id, each pair once.
pub(crate) fn gaps_into(pose: Pose, scan: &[Beam], out: &mut Vec<Gap>) {
    out.clear();
    let hits_of = |id: ObstacleId, into: &mut Vec<PolarHit>| {
        into.clear();
        into.extend(
            scan.iter()
                .filter(|b| b.obstacle == Some(id))
                .map(|b| PolarHit {
                    distance: b.distance,
                    bearing: b.bearing,
                }),
        );
    };
    SCRATCH.with_borrow_mut(|s| {
        let Scratch { ids, a, b } = s;
        ids.clear();
        ids.extend(scan.iter().filter_map(|b| b.obstacle));
        ids.sort();
        ids.dedup();
        for (k, &ia) in ids.iter().enumerate() {
            hits_of(ia, a);
            for &ib in &ids[k + 1..] {
                hits_of(ib, b);
                if let Some(g) = gap_between(pose, a, b, (ia, ib)) {
                    if !plugged(&g, pose, scan) {
                        out.push(g);
                    }
                }
            }
        }
    });
}

/// Whether a third obstacle's hit lies inside the disc whose diameter is
/// gap `g`'s bottleneck: then the pair's bottleneck is not a way through
/// (two walls that meet a third, a disc in the mouth), and the gaps that
/// third obstacle makes with each of the pair are the ones to judge.
fn plugged(g: &Gap, pose: Pose, scan: &[Beam]) -> bool {
    let r = 0.5 * g.width;
    // Only rays within the disc's angular extent can hit inside it.
    let rel = g.mid - pose.pos;
    let (dm, at) = (rel.length(), wrap_angle(rel.angle() - pose.theta));
    let spread = if dm > r {
        (r / dm).asin()
    } else {
        std::f64::consts::PI
    };
    scan.iter().any(|b| {
        b.obstacle
            .is_some_and(|id| id != g.obstacles.0 && id != g.obstacles.1)
            && wrap_angle(b.bearing - at).abs() <= spread
            && (pose.pos + Vec2::from_polar(pose.theta + b.bearing, b.distance)).distance(g.mid) < r
    })
}

/// The gap between obstacles `ids` whose hits, seen from `pose`, are `cs`
/// and `bs`: the bottleneck by the d_m search, the path point by eqs
/// 16-21, in world coordinates.
fn gap_between(
    pose: Pose,
    cs: &[PolarHit],
    bs: &[PolarHit],
    ids: (ObstacleId, ObstacleId),
) -> Option<Gap> {
    let (i, j, _) = narrowest(cs, bs)?;
    let (c, b) = (cs[i], bs[j]);
    let gp = gap_point(c, b);
    let to_world = |h: PolarHit| pose.pos + Vec2::from_polar(pose.theta + h.bearing, h.distance);
    let mid = waypoint(pose, gp);
    let (cw, bw) = (to_world(c), to_world(b));
    let along = (bw - cw).normalized_or_zero();
    let mut normal = Vec2::new(-along.y, along.x);
    if normal.dot(mid - pose.pos) < 0.0 {
        normal = -normal;
    }
    Some(Gap {
        c: cw,
        b: bw,
        mid,
        width: gp.width,
        normal,
        obstacles: ids,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec2;
    use crate::rng::Rng;
    use std::f64::consts::PI;

    fn cart(h: PolarHit) -> Vec2 {
        Vec2::from_polar(h.bearing, h.distance)
    }

    fn random_hit(rng: &mut Rng, lo: f64, hi: f64) -> PolarHit {
        PolarHit {
            distance: rng.uniform(0.2, 6.0),
            bearing: rng.uniform(lo, hi),
        }
    }

    #[test]
    fn gap_point_is_the_midpoint_for_random_hits() {
        let mut rng = Rng::new(42);
        for case in 0..20_000 {
            // Opposite sides as in Fig. 6, either way round, and one side.
            let (c, b) = match case % 3 {
                0 => (
                    random_hit(&mut rng, 0.0, PI / 2.0),
                    random_hit(&mut rng, -PI / 2.0, 0.0),
                ),
                1 => (
                    random_hit(&mut rng, -PI / 2.0, 0.0),
                    random_hit(&mut rng, 0.0, PI / 2.0),
                ),
                // A fan wider than 180°, as a 270° lidar gives.
                _ => (
                    random_hit(&mut rng, -2.4, 2.4),
                    random_hit(&mut rng, -2.4, 2.4),
                ),
            };
            let g = gap_point(c, b);
            let want = (cart(c) + cart(b)) * 0.5;
            let got = Vec2::from_polar(g.bearing, g.range);
            assert!(
                got.distance(want) < 1e-6 * (1.0 + want.length()),
                "case {case}: {c:?} {b:?} -> {got:?}, want {want:?}"
            );
            assert!((g.width - cart(c).distance(cart(b))).abs() < 1e-9);
        }
    }

    #[test]
    fn eq_21_puts_the_point_midway_between_the_hits_in_the_world() {
        let mut rng = Rng::new(7);
        for case in 0..2_000 {
            let pose = Pose::new(
                rng.uniform(-50.0, 50.0),
                rng.uniform(-50.0, 50.0),
                rng.uniform(-PI, PI),
            );
            let (c, b) = (
                random_hit(&mut rng, 0.0, 1.5),
                random_hit(&mut rng, -1.5, 0.0),
            );
            let world =
                |h: PolarHit| pose.pos + Vec2::from_polar(pose.theta + h.bearing, h.distance);
            let want = (world(c) + world(b)) * 0.5;
            let got = waypoint(pose, gap_point(c, b));
            assert!(
                got.distance(want) < 1e-9 * (1.0 + want.length()),
                "case {case}: {got:?} vs {want:?}"
            );
        }
        // Measured from the heading, not from the x axis: a leader facing
        // +y sees a point dead ahead at +y.
        let ahead = GapPoint {
            bearing: 0.0,
            range: 2.0,
            width: 1.0,
        };
        let got = waypoint(Pose::new(1.0, 1.0, PI / 2.0), ahead);
        assert!(got.distance(Vec2::new(1.0, 3.0)) < 1e-12, "{got:?}");
    }

    #[test]
    fn printed_eq_18_would_miss_the_midpoint() {
        // Guards the correction: the paper's eq 18 gives another distance.
        let c = PolarHit {
            distance: 3.0,
            bearing: 0.4,
        };
        let b = PolarHit {
            distance: 2.5,
            bearing: -0.5,
        };
        let g = gap_point(c, b);
        let d = g.width;
        let alpha1 = 0.9f64;
        let alpha2 = ((3.0 - 2.5 * alpha1.cos()) / d).acos();
        let printed = (9.0 + 0.5 * d * d - 2.0 * 3.0 * d * alpha2.cos()).sqrt();
        let want = ((cart(c) + cart(b)) * 0.5).length();
        assert!((g.range - want).abs() < 1e-9);
        assert!((printed - want).abs() > 0.05);
    }

    #[test]
    fn narrowest_is_the_search_over_every_pair_by_eq_16_to_the_bit() {
        // The paper's search as written: eq 16 for every pair.
        fn every_pair(cs: &[PolarHit], bs: &[PolarHit]) -> Option<(usize, usize, f64)> {
            let mut d_m = f64::INFINITY;
            let mut best = None;
            for (i, c) in cs.iter().enumerate() {
                for (j, b) in bs.iter().enumerate() {
                    let half = hit_distance(*c, *b) / 2.0;
                    if half < d_m {
                        d_m = half;
                        best = Some((i, j, d_m));
                    }
                }
            }
            best
        }
        let mut rng = Rng::new(21);
        let mut ties = 0;
        for case in 0..20_000 {
            let n = 1 + (rng.unit() * 60.0) as usize;
            let m = 1 + (rng.unit() * 60.0) as usize;
            let (far, near) = (rng.uniform(0.1, 8.0), rng.unit());
            let hit = |rng: &mut Rng, lo: f64, hi: f64| PolarHit {
                distance: rng.uniform(near * far, far),
                bearing: rng.uniform(lo, hi),
            };
            let cs: Vec<PolarHit> = (0..n).map(|_| hit(&mut rng, 0.0, 1.6)).collect();
            let mut bs: Vec<PolarHit> = (0..m).map(|_| hit(&mut rng, -1.6, 0.2)).collect();
            if case % 3 == 0 {
                // Mirror images of C across the heading: exact ties of eq 16.
                bs = cs
                    .iter()
                    .map(|c| PolarHit {
                        distance: c.distance,
                        bearing: -c.bearing,
                    })
                    .collect();
                ties += 1;
            }
            let (a, b) = (narrowest(&cs, &bs), every_pair(&cs, &bs));
            assert_eq!(
                a.map(|(i, j, d)| (i, j, d.to_bits())),
                b.map(|(i, j, d)| (i, j, d.to_bits())),
                "case {case}"
            );
        }
        assert!(ties > 6000);
    }

    #[test]
    fn narrowest_pair_is_chosen() {
        let mut rng = Rng::new(9);
        for _ in 0..500 {
            let cs: Vec<PolarHit> = (0..8).map(|_| random_hit(&mut rng, 0.1, 1.5)).collect();
            let bs: Vec<PolarHit> = (0..8).map(|_| random_hit(&mut rng, -1.5, -0.1)).collect();
            let (i, j, d_m) = narrowest(&cs, &bs).unwrap();
            let brute = cs
                .iter()
                .flat_map(|c| bs.iter().map(move |b| cart(*c).distance(cart(*b))))
                .fold(f64::INFINITY, f64::min);
            assert!((2.0 * d_m - brute).abs() < 1e-9);
            assert!((cart(cs[i]).distance(cart(bs[j])) - brute).abs() < 1e-9);
        }
        assert!(narrowest(
            &[],
            &[PolarHit {
                distance: 1.0,
                bearing: 0.0
            }]
        )
        .is_none());
    }

    fn circle(x: f64, y: f64, r: f64) -> crate::world::Obstacle {
        crate::world::Obstacle::Circle {
            center: Vec2::new(x, y),
            radius: r,
        }
    }

    fn gaps_seen(obstacles: Vec<crate::world::Obstacle>) -> Vec<Gap> {
        let world = crate::world::World::new(obstacles);
        let pose = Pose::new(0.0, 0.0, 0.0);
        let mut scan = Vec::new();
        crate::sensing::RangeSensor::default().scan(&world, pose, &mut scan);
        gaps_in_scan(pose, &scan)
    }

    #[test]
    fn a_gap_with_a_third_obstacle_in_its_mouth_is_not_a_way_through() {
        // Two discs 2.4 m apart across the way: one gap.
        let pair = || vec![circle(3.0, 1.7, 0.5), circle(3.0, -1.7, 0.5)];
        let open = gaps_seen(pair());
        assert_eq!(open.len(), 1, "{open:?}");
        assert!((open[0].width - 2.4).abs() < 0.1, "{}", open[0].width);
        // A disc in its middle: the pair's bottleneck is no way through,
        // the two gaps beside the third disc are.
        let mut plugged = pair();
        plugged.push(circle(3.0, 0.0, 0.4));
        let gaps = gaps_seen(plugged);
        assert_eq!(gaps.len(), 2, "{gaps:?}");
        assert!(gaps.iter().all(|g| g.width < 1.0), "{gaps:?}");
        // Two walls that meet a third across the way (a box's corners):
        // the far pair makes no gap; each joint reads as a gap of nothing.
        let wall = |x0: f64, y0: f64, x1: f64, y1: f64| crate::world::Obstacle::Polygon {
            points: vec![
                Vec2::new(x0, y0),
                Vec2::new(x1, y0),
                Vec2::new(x1, y1),
                Vec2::new(x0, y1),
            ],
        };
        let boxed = vec![
            wall(3.0, 1.6, 6.0, 2.0),
            wall(3.0, -2.0, 6.0, -1.6),
            wall(3.0, -1.6, 3.4, 1.6),
        ];
        let gaps = gaps_seen(boxed);
        assert!(gaps.iter().all(|g| g.width < 0.2), "{gaps:?}");
    }
}
