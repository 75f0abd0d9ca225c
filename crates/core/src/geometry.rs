//! Plane geometry: vectors, angles, and the ray and distance queries the
//! sensors and the safety layer are built on.
//!
//! Written here rather than taken from a crate: the whole simulation needs a
//! handful of primitives (ray against circle and segment, nearest point on a
//! segment, point in polygon), and owning them keeps the core free of
//! dependencies whose APIs churn.

use std::f64::consts::PI;
use std::ops::{Add, AddAssign, Mul, Neg, Sub};

/// A point or vector in the plane, metres.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vec2 {
    pub x: f64,
    pub y: f64,
}

impl Vec2 {
    pub const ZERO: Vec2 = Vec2 { x: 0.0, y: 0.0 };

    pub const fn new(x: f64, y: f64) -> Self {
        Vec2 { x, y }
    }

    /// Unit vector at angle `theta` (rad) from the x axis.
    #[inline]
    pub fn from_angle(theta: f64) -> Self {
        let (s, c) = sin_cos(theta);
        Vec2::new(c, s)
    }

    /// Cartesian point of a polar pair, MATLAB's `pol2cart(theta, r)`.
    pub fn from_polar(theta: f64, r: f64) -> Self {
        Vec2::from_angle(theta) * r
    }

    pub fn dot(self, o: Vec2) -> f64 {
        self.x * o.x + self.y * o.y
    }

    /// z component of the 3-D cross product.
    pub fn cross(self, o: Vec2) -> f64 {
        self.x * o.y - self.y * o.x
    }

    /// The Euclidean norm. `sqrt(x² + y²)`, not `hypot`: five times
    /// faster, and exact enough for every coordinate the scenario checks
    /// allow (|x|, |y| ≤ 10⁶ m, far from overflow).
    pub fn length(self) -> f64 {
        (self.x * self.x + self.y * self.y).sqrt()
    }

    pub fn length_squared(self) -> f64 {
        self.dot(self)
    }

    pub fn distance(self, o: Vec2) -> f64 {
        (self - o).length()
    }

    pub fn angle(self) -> f64 {
        self.y.atan2(self.x)
    }

    /// Rotated counter-clockwise by `theta` (rad).
    pub fn rotated(self, theta: f64) -> Vec2 {
        self.rotated_by(sin_cos(theta))
    }

    /// Rotated by the angle whose `(sin, cos)` is given: for a rotation
    /// used many times, its sine and cosine computed once.
    pub fn rotated_by(self, (s, c): (f64, f64)) -> Vec2 {
        Vec2::new(c * self.x - s * self.y, s * self.x + c * self.y)
    }

    /// This vector divided by its length; zero stays zero.
    pub fn normalized_or_zero(self) -> Vec2 {
        let l = self.length();
        if l > 0.0 {
            self * (1.0 / l)
        } else {
            Vec2::ZERO
        }
    }

    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }

    pub fn lerp(self, o: Vec2, t: f64) -> Vec2 {
        self + (o - self) * t
    }
}

impl Add for Vec2 {
    type Output = Vec2;
    fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }
}

impl AddAssign for Vec2 {
    fn add_assign(&mut self, o: Vec2) {
        self.x += o.x;
        self.y += o.y;
    }
}

impl Sub for Vec2 {
    type Output = Vec2;
    fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }
}

impl Mul<f64> for Vec2 {
    type Output = Vec2;
    fn mul(self, k: f64) -> Vec2 {
        Vec2::new(self.x * k, self.y * k)
    }
}

impl Neg for Vec2 {
    type Output = Vec2;
    fn neg(self) -> Vec2 {
        Vec2::new(-self.x, -self.y)
    }
}

/// fdlibm's `__kernel_sin` polynomial: sin r = r + r·z·P(z), z = r², for
/// |r| ≤ π/4.
#[inline(always)]
#[allow(clippy::excessive_precision)]
fn sin_poly(z: f64) -> f64 {
    -1.666_666_666_666_663_243_48e-1
        + z * (8.333_333_333_322_489_461_24e-3
            + z * (-1.984_126_982_985_794_931_34e-4
                + z * (2.755_731_370_707_006_767_89e-6
                    + z * (-2.505_076_025_340_686_341_95e-8
                        + z * 1.589_690_995_211_550_102_21e-10))))
}

/// sin(x)/x (1 at 0): for |x| ≤ π/4 the sine's polynomial divided
/// through, so no division and no loss of digits near 0.
#[inline]
pub fn sinc(x: f64) -> f64 {
    if x.abs() <= std::f64::consts::FRAC_PI_4 {
        sinc_small(x)
    } else {
        x.sin() / x
    }
}

/// [`sinc`] for |x| ≤ π/4, with no branch (the column kernel's lanes).
#[inline(always)]
pub(crate) fn sinc_small(x: f64) -> f64 {
    1.0 + x * x * sin_poly(x * x)
}

/// `(sin x, cos x)` together, within 2 ulp of the library's: one
/// reduction by π/2 (Cody and Waite, three parts) and the minimax
/// polynomials of fdlibm's `__kernel_sin` and `__kernel_cos`. About three
/// times faster than `f64::sin_cos`, which calls libm twice on this
/// target; every heading, ray and arc goes through it. Beyond |x| = 10⁵
/// (never a heading) it defers to the library.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() > 1e5 {
        return x.sin_cos();
    }
    sin_cos_reduced(x)
}

/// [`sin_cos`] for |x| ≤ 10⁵, with no branch (the column kernel's lanes).
#[inline(always)]
// The constants as fdlibm prints them, digits beyond f64's included.
#[allow(clippy::excessive_precision)]
pub(crate) fn sin_cos_reduced(x: f64) -> (f64, f64) {
    const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0;
    const PIO2_2: f64 = 6.077_100_506_303_965_976_6e-11;
    const PIO2_3: f64 = 2.022_266_248_711_166_455_8e-21;
    // Round to the nearest integer without a library call: 1.5·2⁵².
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let t = x * std::f64::consts::FRAC_2_PI + MAGIC;
    let n = t - MAGIC;
    let r = ((x - n * PIO2_1) - n * PIO2_2) - n * PIO2_3;
    let z = r * r;
    let sin = r + r * z * sin_poly(z);
    let cos = 1.0 - 0.5 * z
        + z * z
            * (4.166_666_666_666_660_190_37e-2
                + z * (-1.388_888_888_887_410_957_49e-3
                    + z * (2.480_158_728_947_672_941_78e-5
                        + z * (-2.755_731_435_139_066_330_35e-7
                            + z * (2.087_572_321_298_174_827_9e-9
                                + z * -1.135_964_755_778_819_482_65e-11)))));
    // By quadrant q: (sin, cos), (cos, −sin), (−sin, −cos), (−cos, sin);
    // without branches, which a random quadrant would mispredict.
    // The quadrant q is n's low bits, which are t's: its mantissa holds
    // n + 2⁵¹ with one unit in the last place.
    let q = t.to_bits();
    let swap = (sin.to_bits() ^ cos.to_bits()) & 0u64.wrapping_sub(q & 1);
    let (a, b) = (sin.to_bits() ^ swap, cos.to_bits() ^ swap);
    let sign_a = (q & 2) << 62;
    let sign_b = (q.wrapping_add(1) & 2) << 62;
    (f64::from_bits(a ^ sign_a), f64::from_bits(b ^ sign_b))
}

/// Wraps an angle to (−π, π], so that differences take the short way round.
pub fn wrap_angle(a: f64) -> f64 {
    if a > -PI && a <= PI {
        return a;
    }
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

/// A ray from `origin` along the unit vector `dir`.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub origin: Vec2,
    pub dir: Vec2,
}

/// Distance along the ray to the first crossing of the circle's boundary,
/// or `None`. A ray starting inside the circle hits it at distance 0.
pub fn ray_circle(ray: &Ray, center: Vec2, radius: f64) -> Option<f64> {
    let m = ray.origin - center;
    let c = m.length_squared() - radius * radius;
    if c <= 0.0 {
        return Some(0.0);
    }
    let b = m.dot(ray.dir);
    if b > 0.0 {
        return None;
    }
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    Some(-b - disc.sqrt())
}

/// Distance along the ray to the segment `a`–`b`, or `None`.
pub fn ray_segment(ray: &Ray, a: Vec2, b: Vec2) -> Option<f64> {
    let e = b - a;
    let denom = ray.dir.cross(e);
    if denom.abs() < 1e-15 {
        return None;
    }
    let w = a - ray.origin;
    let t = w.cross(e) / denom;
    let u = w.cross(ray.dir) / denom;
    if t >= 0.0 && (0.0..=1.0).contains(&u) {
        Some(t)
    } else {
        None
    }
}

/// Whether segments `a`–`b` and `c`–`d` cross (touching counts).
pub fn segments_cross(a: Vec2, b: Vec2, c: Vec2, d: Vec2) -> bool {
    let side = |p: Vec2, q: Vec2, r: Vec2| (q - p).cross(r - p);
    let (d1, d2) = (side(c, d, a), side(c, d, b));
    let (d3, d4) = (side(a, b, c), side(a, b, d));
    let apart = |x: f64, y: f64| (x > 0.0 && y > 0.0) || (x < 0.0 && y < 0.0);
    !apart(d1, d2) && !apart(d3, d4) && {
        // Collinear: the boxes must overlap.
        let (lo, hi) = (|x: f64, y: f64| x.min(y), |x: f64, y: f64| x.max(y));
        lo(a.x, b.x) <= hi(c.x, d.x)
            && lo(c.x, d.x) <= hi(a.x, b.x)
            && lo(a.y, b.y) <= hi(c.y, d.y)
            && lo(c.y, d.y) <= hi(a.y, b.y)
    }
}

/// The point of segment `a`–`b` nearest to `p`.
pub fn nearest_on_segment(p: Vec2, a: Vec2, b: Vec2) -> Vec2 {
    let e = b - a;
    let l2 = e.length_squared();
    if l2 == 0.0 {
        return a;
    }
    let t = ((p - a).dot(e) / l2).clamp(0.0, 1.0);
    a + e * t
}

/// Whether `p` lies inside the closed polygon `pts` (either vertex order,
/// convex or not), by the even-odd crossing rule.
pub fn point_in_polygon(p: Vec2, pts: &[Vec2]) -> bool {
    let mut inside = false;
    let n = pts.len();
    for i in 0..n {
        let a = pts[i];
        let b = pts[(i + 1) % n];
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
            if p.x < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// Twice the signed area of a polygon: positive when counter-clockwise.
pub fn signed_area2(pts: &[Vec2]) -> f64 {
    let n = pts.len();
    (0..n).map(|i| pts[i].cross(pts[(i + 1) % n])).sum()
}

/// Axis-aligned bounding box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec2,
    pub max: Vec2,
}

impl Aabb {
    pub fn around(points: impl IntoIterator<Item = Vec2>) -> Aabb {
        let mut bb = Aabb {
            min: Vec2::new(f64::INFINITY, f64::INFINITY),
            max: Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        };
        for p in points {
            bb.min = Vec2::new(bb.min.x.min(p.x), bb.min.y.min(p.y));
            bb.max = Vec2::new(bb.max.x.max(p.x), bb.max.y.max(p.y));
        }
        bb
    }

    pub fn grown(self, m: f64) -> Aabb {
        Aabb {
            min: self.min - Vec2::new(m, m),
            max: self.max + Vec2::new(m, m),
        }
    }

    /// Distance from `p` to the box (0 inside).
    pub fn distance(&self, p: Vec2) -> f64 {
        let dx = (self.min.x - p.x).max(0.0).max(p.x - self.max.x);
        let dy = (self.min.y - p.y).max(0.0).max(p.y - self.max.y);
        (dx * dx + dy * dy).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_sin_cos_is_within_two_ulp_of_the_library() {
        let mut g = crate::rng::Rng::new(5);
        // In units of the larger of the value's ulp and a 2⁻²⁰ floor:
        // near a zero of sin or cos both are within 1e-22 absolute.
        let ulp = |v: f64| v.abs().max(1.0 / 1048576.0) * f64::EPSILON;
        let specials = [
            0.0,
            -0.0,
            1e-300,
            1e-8,
            PI,
            -PI,
            PI / 2.0,
            PI / 4.0,
            3.0 * PI / 4.0,
            1e4,
            -99_999.9,
        ];
        let xs = specials
            .into_iter()
            .chain((0..300_000).map(|i| match i % 3 {
                0 => g.uniform(-4.0, 4.0),
                1 => g.uniform(-100.0, 100.0),
                _ => g.uniform(-1e5, 1e5),
            }));
        let mut worst: f64 = 0.0;
        for x in xs {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            let e = ((s - s0).abs() / ulp(s0)).max((c - c0).abs() / ulp(c0));
            assert!(e <= 2.0, "{x}: ({s}, {c}) against ({s0}, {c0})");
            worst = worst.max(e);
        }
        assert!(
            worst > 0.0,
            "the fast path is its own code, not the library's"
        );
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        for x in [0.0, 1e-12, 1e-5, -0.3, 0.7, PI / 4.0, 1.0, -2.5, 40.0] {
            let want = if x == 0.0 { 1.0 } else { x.sin() / x };
            assert!((sinc(x) - want).abs() <= 2.0 * f64::EPSILON, "sinc {x}");
        }
        assert!(sin_cos(f64::NAN).0.is_nan() && sin_cos(f64::INFINITY).1.is_nan());
        assert_eq!(sin_cos(1e7), 1e7f64.sin_cos());
    }

    #[test]
    fn wrap_takes_the_short_way() {
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-12);
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert!((wrap_angle(7.0) - (7.0 - 2.0 * PI)).abs() < 1e-12);
    }

    #[test]
    fn ray_hits_circle_front_surface() {
        let r = Ray {
            origin: Vec2::new(0.0, 0.0),
            dir: Vec2::new(1.0, 0.0),
        };
        assert!((ray_circle(&r, Vec2::new(5.0, 0.0), 1.0).unwrap() - 4.0).abs() < 1e-12);
        assert!(ray_circle(&r, Vec2::new(-5.0, 0.0), 1.0).is_none());
        assert!(ray_circle(&r, Vec2::new(5.0, 1.5), 1.0).is_none());
    }

    #[test]
    fn ray_hits_segment_within_its_ends() {
        let r = Ray {
            origin: Vec2::new(0.0, 0.0),
            dir: Vec2::new(0.0, 1.0),
        };
        let t = ray_segment(&r, Vec2::new(-1.0, 2.0), Vec2::new(1.0, 2.0)).unwrap();
        assert!((t - 2.0).abs() < 1e-12);
        assert!(ray_segment(&r, Vec2::new(0.5, 2.0), Vec2::new(1.0, 2.0)).is_none());
        assert!(ray_segment(&r, Vec2::new(-1.0, -2.0), Vec2::new(1.0, -2.0)).is_none());
    }

    #[test]
    fn point_in_nonconvex_polygon_either_order() {
        // A U shape.
        let mut u = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(3.0, 0.0),
            Vec2::new(3.0, 3.0),
            Vec2::new(2.0, 3.0),
            Vec2::new(2.0, 1.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 3.0),
            Vec2::new(0.0, 3.0),
        ];
        for _ in 0..2 {
            assert!(point_in_polygon(Vec2::new(0.5, 2.0), &u));
            assert!(!point_in_polygon(Vec2::new(1.5, 2.0), &u));
            assert!(point_in_polygon(Vec2::new(1.5, 0.5), &u));
            u.reverse();
        }
    }

    #[test]
    fn nearest_point_clamps_to_segment_ends() {
        let a = Vec2::new(0.0, 0.0);
        let b = Vec2::new(2.0, 0.0);
        assert_eq!(
            nearest_on_segment(Vec2::new(1.0, 3.0), a, b),
            Vec2::new(1.0, 0.0)
        );
        assert_eq!(nearest_on_segment(Vec2::new(-1.0, 3.0), a, b), a);
        assert_eq!(nearest_on_segment(Vec2::new(5.0, -3.0), a, b), b);
    }

    #[test]
    fn segments_cross_when_they_share_a_point_and_not_otherwise() {
        let v = Vec2::new;
        let (a, b) = (v(0.0, 0.0), v(2.0, 2.0));
        assert!(segments_cross(a, b, v(0.0, 2.0), v(2.0, 0.0)), "an X");
        assert!(segments_cross(a, b, v(1.0, 1.0), v(3.0, 0.0)), "touching");
        assert!(!segments_cross(a, b, v(2.0, 0.0), v(3.0, 1.0)), "apart");
        assert!(!segments_cross(a, b, v(0.0, 1.0), v(1.0, 2.0)), "parallel");
        assert!(
            segments_cross(a, b, v(1.0, 1.0), v(3.0, 3.0)),
            "overlapping"
        );
        assert!(
            !segments_cross(a, b, v(3.0, 3.0), v(4.0, 4.0)),
            "on one line, apart"
        );
    }
}
