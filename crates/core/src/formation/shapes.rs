//! The shapes of the paper's Fig. 1 as slot lists: triangle (eq 10), line,
//! wedge, column pairs, ring, grid, and custom slots.
//!
//! Ranges are in units of the spacing `d` (m) times the scale; bearings are
//! radians from the leader's heading, counter-clockwise positive, so a slot
//! at 180° is straight behind the leader.

use std::f64::consts::PI;

use crate::geometry::{wrap_angle, Vec2};

/// One slot: range η* (m) and bearing θ* (rad) in the leader's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slot {
    pub range: f64,
    pub bearing: f64,
}

impl Slot {
    pub fn new(range: f64, bearing: f64) -> Slot {
        Slot {
            range,
            bearing: wrap_angle(bearing),
        }
    }

    /// The slot as a point in the leader's frame (x ahead, y to the left).
    pub fn offset(&self) -> Vec2 {
        Vec2::from_polar(self.bearing, self.range)
    }

    fn from_offset(p: Vec2) -> Slot {
        Slot::new(p.length(), p.angle())
    }
}

/// The shape families formica can generate for any number of followers.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Rows 1-2-3-… of an equilateral lattice behind the leader at the apex
    /// (eq 10 for five followers).
    Triangle,
    /// Single file behind the leader: follower k at (k·d, 180°).
    Line,
    /// A V of two arms at ±(180° − `half_angle`) bearing.
    Wedge { half_angle: f64 },
    /// Two columns behind the leader, `d` apart.
    Columns,
    /// Followers evenly on a ring around the leader.
    Ring,
    /// Rows of `columns` robots behind the leader, `d` apart.
    Grid { columns: usize },
    /// Slots written out in the scenario, in units of `d`.
    Custom(Vec<Slot>),
}

/// A named formation: its slots at scale 1, in the order followers are
/// numbered (the i-th follower of one formation takes the i-th slot of the
/// next when the leader switches).
#[derive(Clone, Debug, PartialEq)]
pub struct Formation {
    pub name: String,
    pub slots: Vec<Slot>,
}

impl Formation {
    /// Builds `shape` for `followers` robots at spacing `d` m.
    pub fn build(name: &str, shape: &Shape, followers: usize, d: f64) -> Formation {
        let offsets: Vec<Vec2> = match shape {
            Shape::Triangle => triangle(followers),
            Shape::Line => (1..=followers)
                .map(|k| Vec2::new(-(k as f64), 0.0))
                .collect(),
            Shape::Wedge { half_angle } => wedge(followers, *half_angle),
            Shape::Columns => columns(followers),
            Shape::Ring => ring(followers),
            Shape::Grid { columns } => grid(followers, *columns),
            Shape::Custom(slots) => slots.iter().map(Slot::offset).collect(),
        };
        Formation {
            name: name.to_string(),
            slots: offsets
                .into_iter()
                .map(|p| Slot::from_offset(p * d))
                .collect(),
        }
    }

    /// How far the farthest slot lies from the leader, m, at scale 1.
    pub fn reach(&self) -> f64 {
        self.slots.iter().map(|s| s.range).fold(0.0, f64::max)
    }

    /// Half the formation's width across the leader's heading, m, at scale 1.
    pub fn half_width(&self) -> f64 {
        self.slots
            .iter()
            .map(|s| s.offset().y.abs())
            .fold(0.0, f64::max)
    }
}

/// Row k (k = 1, 2, …) holds k + 1 robots at lateral offsets k/2, k/2 − 1,
/// …, −k/2 and distance k·cos 30° behind. Within a row the outer pair
/// comes first (left, right), then the next pair inward, then the centre:
/// for five followers this is exactly eq 10.
fn triangle(n: usize) -> Vec<Vec2> {
    let mut out = Vec::with_capacity(n);
    let back = (PI / 6.0).cos();
    let mut k: usize = 1;
    while out.len() < n {
        let half = k as f64 / 2.0;
        let mut lateral = Vec::new();
        for j in 0..k.div_ceil(2) {
            lateral.push(half - j as f64);
            lateral.push(-(half - j as f64));
        }
        if k.is_multiple_of(2) {
            lateral.push(0.0);
        }
        for y in lateral.into_iter().take(n - out.len()) {
            out.push(Vec2::new(-(k as f64) * back, y));
        }
        k += 1;
    }
    out
}

fn wedge(n: usize, half_angle: f64) -> Vec<Vec2> {
    (0..n)
        .map(|i| {
            let k = (i / 2 + 1) as f64;
            let side = if i % 2 == 0 { 1.0 } else { -1.0 };
            Vec2::from_polar(side * (PI - half_angle), k)
        })
        .collect()
}

fn columns(n: usize) -> Vec<Vec2> {
    (0..n)
        .map(|i| {
            let k = (i / 2 + 1) as f64;
            let side = if i % 2 == 0 { 0.5 } else { -0.5 };
            Vec2::new(-k, side)
        })
        .collect()
}

fn ring(n: usize) -> Vec<Vec2> {
    // Keep neighbours on the ring at least one spacing apart.
    let r = (n as f64 / (2.0 * PI)).max(1.0);
    (0..n)
        .map(|i| Vec2::from_polar(PI + 2.0 * PI * i as f64 / n as f64, r))
        .collect()
}

fn grid(n: usize, columns: usize) -> Vec<Vec2> {
    let c = columns.max(1);
    (0..n)
        .map(|i| {
            let row = (i / c + 1) as f64;
            let col = (i % c) as f64 - (c as f64 - 1.0) / 2.0;
            Vec2::new(-row, col)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn triangle_of_five_is_eq_10() {
        let f = Formation::build("triangle", &Shape::Triangle, 5, 1.0);
        let want = [
            (1.0, 150.0f64),
            (1.0, -150.0),
            (2.0, 150.0),
            (2.0, -150.0),
            (2.0 * 30f64.to_radians().cos(), 180.0),
        ];
        for (s, (r, b)) in f.slots.iter().zip(want) {
            assert!(close(s.range, r), "{s:?}");
            assert!(close(wrap_angle(s.bearing - b.to_radians()), 0.0), "{s:?}");
        }
    }

    #[test]
    fn line_puts_follower_k_at_k_behind() {
        let f = Formation::build("line", &Shape::Line, 4, 1.5);
        for (k, s) in f.slots.iter().enumerate() {
            assert!(close(s.range, 1.5 * (k + 1) as f64));
            assert!(close(s.bearing, PI));
        }
        assert!(f.half_width() < 1e-12);
    }

    #[test]
    fn every_shape_has_distinct_slots_one_spacing_apart() {
        let shapes = [
            Shape::Triangle,
            Shape::Line,
            Shape::Wedge { half_angle: 0.5 },
            Shape::Columns,
            Shape::Ring,
            Shape::Grid { columns: 3 },
        ];
        for shape in shapes {
            for n in [1, 2, 5, 9, 30] {
                let f = Formation::build("f", &shape, n, 1.0);
                assert_eq!(f.slots.len(), n);
                let mut pts: Vec<Vec2> = f.slots.iter().map(Slot::offset).collect();
                pts.push(Vec2::ZERO);
                for i in 0..pts.len() {
                    for j in 0..i {
                        let d = pts[i].distance(pts[j]);
                        assert!(d > 0.45, "{shape:?} n={n}: slots {i},{j} {d} apart");
                    }
                }
            }
        }
    }
}
