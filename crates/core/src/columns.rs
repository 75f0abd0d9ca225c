//! The follower update over columns: the gradient step of the slots (eqs
//! 12, 14), the desired point (eq 15), the posture error (eq 4), Kanayama's
//! tracking law, the speed and turn-rate limits and the exact arc (eqs 1-3),
//! for a whole squad at once, with no sensing and no safety layer.
//!
//! The state is kept as struct-of-arrays ([`FollowerColumns`]), and the step
//! runs several robots at a time in lanes ([`step`]) that the compiler turns
//! into SIMD instructions: with AVX-512 or AVX2 where the processor has them
//! (chosen once, at run time), SSE2 otherwise. The lanes compute exactly
//! the operations of the per-robot functions the simulation uses
//! ([`step_one`] calls them), in the same order and with no fused
//! multiply-add, so every path gives the same bits; a chunk whose values
//! leave the fast paths (an angle beyond the range where the wrap or the
//! sine reduce exactly) is redone robot by robot ([`crate::geometry::wrap_angle`],
//! [`crate::geometry::sinc`] and [`sin_cos`] take their slow paths there). `formica bench kernel`
//! times it.

use crate::formation::gradient;
use crate::formation::Slot;
use crate::geometry::{sin_cos, Vec2};
use crate::robot::integrate_in;
use crate::robot::Pose;
use crate::tracking::{kanayama, posture_error_in, Gains};
use std::f64::consts::PI;

/// One squad's followers, a column per quantity.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FollowerColumns {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub theta: Vec<f64>,
    /// The current slot (η, θ) that the gradient step moves, eqs 12 and 14.
    pub range: Vec<f64>,
    pub bearing: Vec<f64>,
    /// The commanded slot the gradient step moves toward.
    pub goal_range: Vec<f64>,
    pub goal_bearing: Vec<f64>,
}

impl FollowerColumns {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Adds a follower at `pose`, its slot now `slot`, heading for `goal`.
    pub fn push(&mut self, pose: Pose, slot: Slot, goal: Slot) {
        self.x.push(pose.pos.x);
        self.y.push(pose.pos.y);
        self.theta.push(pose.theta);
        self.range.push(slot.range);
        self.bearing.push(slot.bearing);
        self.goal_range.push(goal.range);
        self.goal_bearing.push(goal.bearing);
    }

    pub fn pose(&self, i: usize) -> Pose {
        Pose {
            pos: Vec2::new(self.x[i], self.y[i]),
            theta: self.theta[i],
        }
    }

    pub fn slot(&self, i: usize) -> Slot {
        Slot {
            range: self.range[i],
            bearing: self.bearing[i],
        }
    }

    /// Bytes of state a robot takes.
    pub const BYTES_PER_ROBOT: usize = 7 * std::mem::size_of::<f64>();
}

/// What the step shares across the squad.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KernelParams {
    /// The gradient step size α of eqs 12 and 14.
    pub alpha: f64,
    /// The reference's speed v_r (m/s) and turn rate ω_r (rad/s).
    pub v_r: f64,
    pub omega_r: f64,
    pub gains: Gains,
    /// Limits on |v| (m/s) and |ω| (rad/s).
    pub v_max: f64,
    pub omega_max: f64,
    /// The time step, s.
    pub dt: f64,
}

/// One robot's step through the per-robot functions: the reference the
/// lanes are tested against. `lead` is the leader heading's (sin, cos).
pub fn step_one(
    cols: &mut FollowerColumns,
    i: usize,
    leader: Pose,
    lead: (f64, f64),
    p: &KernelParams,
) {
    let goal = Slot {
        range: cols.goal_range[i],
        bearing: cols.goal_bearing[i],
    };
    let s = gradient::step(cols.slot(i), goal, p.alpha);
    cols.range[i] = s.range;
    cols.bearing[i] = s.bearing;
    let d = gradient::desired_point_in(leader.pos, lead, s);
    let c = cols.pose(i);
    // The robot's own heading serves eq 4 and the arc.
    let own = sin_cos(c.theta);
    let e = posture_error_in(
        c,
        own,
        Pose {
            pos: d,
            theta: leader.theta,
        },
    );
    let cmd = kanayama(e, p.v_r, p.omega_r, p.gains).saturated(p.v_max, p.omega_max);
    let next = integrate_in(c, own, cmd, p.dt);
    cols.x[i] = next.pos.x;
    cols.y[i] = next.pos.y;
    cols.theta[i] = next.theta;
}

/// Every robot through [`step_one`], one at a time.
pub fn step_scalar(cols: &mut FollowerColumns, leader: Pose, p: &KernelParams) {
    let lead = sin_cos(leader.theta);
    for i in 0..cols.len() {
        step_one(cols, i, leader, lead, p);
    }
}

/// One step of every follower of a squad led from `leader`: the same bits
/// as [`step_scalar`], several robots at a time. Returns how many robots
/// went through the lanes (the rest went one by one).
pub fn step(cols: &mut FollowerColumns, leader: Pose, p: &KernelParams) -> usize {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the processor has AVX-512F, checked just above.
            return unsafe { step_avx512(cols, leader, p) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2, checked just above.
            return unsafe { step_avx2(cols, leader, p) };
        }
    }
    step_lanes::<4>(cols, leader, p)
}

/// The instructions [`step`] runs on this processor, for reports.
pub fn instructions() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return "avx512f, 8 lanes";
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            return "avx2, 8 lanes";
        }
    }
    "baseline, 4 lanes"
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn step_avx512(cols: &mut FollowerColumns, leader: Pose, p: &KernelParams) -> usize {
    step_lanes::<8>(cols, leader, p)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn step_avx2(cols: &mut FollowerColumns, leader: Pose, p: &KernelParams) -> usize {
    step_lanes::<8>(cols, leader, p)
}

/// The step `L` robots at a time with whatever instructions the caller's
/// target has; public so that tests can run every width.
#[inline(always)]
pub fn step_lanes<const L: usize>(
    cols: &mut FollowerColumns,
    leader: Pose,
    p: &KernelParams,
) -> usize {
    let lead = sin_cos(leader.theta);
    let n = cols.len();
    let whole = n - n % L;
    let (mut i, mut in_lanes) = (0, 0);
    while i < whole {
        if chunk::<L>(cols, i, leader, lead, p) {
            in_lanes += L;
        } else {
            for j in i..i + L {
                step_one(cols, j, leader, lead, p);
            }
        }
        i += L;
    }
    for j in whole..n {
        step_one(cols, j, leader, lead, p);
    }
    in_lanes
}

const TAU: f64 = 2.0 * PI;

/// [`wrap_angle`] for |a + π| < 4π, where `rem_euclid`'s remainder is one
/// exact subtraction; `ok` is cleared for any other value.
#[inline(always)]
fn wrap_lane(a: f64, ok: &mut bool) -> f64 {
    let t = a + PI;
    *ok &= t.abs() < 2.0 * TAU;
    // fmod(t, 2π) for |t| < 4π: t itself, or t ∓ 2π, exact (Sterbenz).
    let m = if t >= TAU {
        t - TAU
    } else if t <= -TAU {
        t + TAU
    } else {
        t
    };
    let r = if m < 0.0 { m + TAU } else { m };
    let w = r - PI;
    let slow = if w <= -PI { w + TAU } else { w };
    if a > -PI && a <= PI {
        a
    } else {
        slow
    }
}

/// [`sin_cos`] without the guard for |x| > 10⁵ (`ok` is cleared there):
/// the quadrant is read from the bits of the rounded quotient.
#[inline(always)]
fn sin_cos_lane(x: f64, ok: &mut bool) -> (f64, f64) {
    *ok &= x.abs() <= 1e5;
    crate::geometry::sin_cos_reduced(x)
}

/// [`sinc`] for |x| ≤ π/4 (`ok` cleared otherwise).
#[inline(always)]
fn sinc_lane(x: f64, ok: &mut bool) -> f64 {
    *ok &= x.abs() <= std::f64::consts::FRAC_PI_4;
    crate::geometry::sinc_small(x)
}

#[inline(always)]
fn clamp_lane(v: f64, lo: f64, hi: f64) -> f64 {
    // `f64::clamp` for the finite values the lanes see.
    let v = if v < lo { lo } else { v };
    if v > hi {
        hi
    } else {
        v
    }
}

/// Robots `i..i + L` in lanes; writes them and returns true, or writes
/// nothing and returns false when a lane left the fast paths.
#[inline(always)]
fn chunk<const L: usize>(
    cols: &mut FollowerColumns,
    i: usize,
    leader: Pose,
    (ls, lc): (f64, f64),
    p: &KernelParams,
) -> bool {
    let r: [f64; L] = cols.range[i..i + L].try_into().unwrap();
    let b: [f64; L] = cols.bearing[i..i + L].try_into().unwrap();
    let gr: [f64; L] = cols.goal_range[i..i + L].try_into().unwrap();
    let gb: [f64; L] = cols.goal_bearing[i..i + L].try_into().unwrap();
    let x: [f64; L] = cols.x[i..i + L].try_into().unwrap();
    let y: [f64; L] = cols.y[i..i + L].try_into().unwrap();
    let th: [f64; L] = cols.theta[i..i + L].try_into().unwrap();
    let mut ok = [true; L];
    let (mut r2, mut b2) = ([0.0; L], [0.0; L]);
    let (mut nx, mut ny, mut nth) = ([0.0; L], [0.0; L], [0.0; L]);
    let g = p.gains;
    for l in 0..L {
        let ok = &mut ok[l];
        // Eqs 12 and 14 (gradient::step).
        let range_err = gr[l] - r[l];
        let bearing_err = wrap_lane(gb[l] - b[l], ok);
        r2[l] = r[l] + p.alpha * range_err;
        b2[l] = wrap_lane(b[l] + p.alpha * bearing_err, ok);
        // Eq 15 (desired_point_in): the slot's offset turned by the leader.
        let (sb, cb) = sin_cos_lane(b2[l], ok);
        let (ox, oy) = (cb * r2[l], sb * r2[l]);
        let dx = leader.pos.x + (lc * ox - ls * oy);
        let dy = leader.pos.y + (ls * ox + lc * oy);
        // Eq 4 (posture_error_in).
        let (st, ct) = sin_cos_lane(th[l], ok);
        let (ddx, ddy) = (dx - x[l], dy - y[l]);
        let ex = ct * ddx + st * ddy;
        let ey = -st * ddx + ct * ddy;
        let eth = wrap_lane(leader.theta - th[l], ok);
        // Kanayama's law and the limits.
        let (se, ce) = sin_cos_lane(eth, ok);
        let v = p.v_r * ce + g.kx * ex;
        let w = p.omega_r + p.v_r * (g.ky * ey + g.ktheta * se);
        let v = clamp_lane(v, -p.v_max, p.v_max);
        let w = clamp_lane(w, -p.omega_max, p.omega_max);
        // Eqs 1-3 (integrate_in): the exact arc.
        let h = w * p.dt / 2.0;
        let (sh, ch) = sin_cos_lane(h, ok);
        let k = v * p.dt * sinc_lane(h, ok);
        nx[l] = x[l] + (ch * ct - sh * st) * k;
        ny[l] = y[l] + (sh * ct + ch * st) * k;
        nth[l] = wrap_lane(th[l] + w * p.dt, ok);
    }
    if ok.iter().any(|&o| !o) {
        return false;
    }
    cols.range[i..i + L].copy_from_slice(&r2);
    cols.bearing[i..i + L].copy_from_slice(&b2);
    cols.x[i..i + L].copy_from_slice(&nx);
    cols.y[i..i + L].copy_from_slice(&ny);
    cols.theta[i..i + L].copy_from_slice(&nth);
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::wrap_angle;
    use crate::rng::Rng;

    fn population(n: usize, seed: u64) -> FollowerColumns {
        let mut rng = Rng::new(seed);
        let mut c = FollowerColumns::default();
        for i in 0..n {
            // Bearings near ±π (the wrap's slow path), headings of every
            // quadrant, and now and then an angle far outside (-π, π] that
            // sends its chunk down the per-robot path.
            let far = if i % 37 == 5 { 40.0 } else { 0.0 };
            c.push(
                Pose {
                    pos: Vec2::new(rng.uniform(-20.0, 20.0), rng.uniform(-20.0, 20.0)),
                    theta: rng.uniform(-PI, PI) + far,
                },
                Slot {
                    range: rng.uniform(0.0, 3.0),
                    bearing: rng.uniform(-PI, PI),
                },
                Slot {
                    range: rng.uniform(0.5, 3.0),
                    bearing: if i % 3 == 0 { PI } else { rng.uniform(-PI, PI) },
                },
            );
        }
        c
    }

    fn params() -> KernelParams {
        KernelParams {
            alpha: 0.05,
            v_r: 0.5,
            omega_r: 0.1,
            gains: Gains::default(),
            v_max: 1.0,
            omega_max: 2.0,
            dt: 0.05,
        }
    }

    fn bits(c: &FollowerColumns) -> Vec<[u64; 5]> {
        (0..c.len())
            .map(|i| [c.x[i], c.y[i], c.theta[i], c.range[i], c.bearing[i]].map(f64::to_bits))
            .collect()
    }

    #[test]
    fn every_lane_width_gives_the_scalar_bits() {
        let leader = Pose::new(1.0, -2.0, 2.9);
        let p = params();
        let start = population(1003, 7);
        let mut want = start.clone();
        for _ in 0..50 {
            step_scalar(&mut want, leader, &p);
        }
        type Step = fn(&mut FollowerColumns, Pose, &KernelParams) -> usize;
        let runs: [(&str, Step); 4] = [
            ("dispatched", step),
            ("2 lanes", step_lanes::<2>),
            ("4 lanes", step_lanes::<4>),
            ("8 lanes", step_lanes::<8>),
        ];
        for (name, f) in runs {
            let mut got = start.clone();
            let mut in_lanes = 0;
            for _ in 0..50 {
                in_lanes += f(&mut got, leader, &p);
            }
            assert_eq!(bits(&got), bits(&want), "{name}");
            // Most chunks ran in the lanes (some have a far heading).
            assert!(in_lanes > 50 * got.len() / 2, "{name}: {in_lanes} in lanes");
        }
    }

    #[test]
    fn the_wrap_lane_is_wrap_angle() {
        let mut rng = Rng::new(3);
        for k in 0..200_000 {
            let a = match k % 4 {
                0 => rng.uniform(-12.0, 9.0),
                1 => rng.uniform(-PI - 1e-9, -PI + 1e-9),
                2 => rng.uniform(PI - 1e-9, PI + 1e-9),
                _ => [PI, -PI, 3.0 * PI, -3.0 * PI, 0.0, -0.0, TAU, -TAU][k / 4 % 8],
            };
            let mut ok = true;
            let w = wrap_lane(a, &mut ok);
            if ok {
                assert_eq!(w.to_bits(), wrap_angle(a).to_bits(), "{a}");
            }
            if a.abs() < 9.0 {
                assert!(ok, "{a} should stay in the lanes");
            }
        }
    }

    #[test]
    fn the_squad_closes_on_its_slots() {
        // Not only the same bits as the per-robot path: the right answer.
        // With the leader at rest (v_r = 0 would stop the tracking law, so
        // the leader drives slowly), followers end near their desired points.
        let mut c = FollowerColumns::default();
        for k in 0..8 {
            let goal = Slot::new(1.0 + k as f64 * 0.2, PI - 0.3 * k as f64);
            c.push(Pose::new(k as f64 * 0.3 - 1.0, -1.5, 0.0), goal, goal);
        }
        let p = KernelParams {
            omega_r: 0.0,
            ..params()
        };
        let mut leader = Pose::new(0.0, 0.0, 0.0);
        for _ in 0..4000 {
            step(&mut c, leader, &p);
            leader.pos.x += p.v_r * p.dt;
        }
        for i in 0..c.len() {
            let want = gradient::desired_point(leader, c.slot(i));
            assert!(
                (c.pose(i).pos - want).length() < 0.05,
                "follower {i}: {:?} vs {want:?}",
                c.pose(i)
            );
        }
    }
}
