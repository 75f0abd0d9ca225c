//! Navigate: with a map (`[navigation] map = "known"` or `"sensed"`),
//! each leader keeps a route to its target on it, planned again every
//! `replan_s`, when the target has moved off the route's end, or (on a
//! sensed map) when a scan has shown something in the way; its controller
//! steers along the route (the gap rule stays the local step). A target
//! no route reaches is said once, as `unreachable`.

use std::cell::RefCell;
use std::sync::Arc;

use crate::config::{MapKind, SimConfig};
use crate::geometry::{Aabb, Vec2};
use crate::navigation::route::clear_of;
use crate::navigation::{Blocked, ClearanceMap, Planner, Route, RouteParams, SensedMap};
use crate::robot::Pose;
use crate::sensing::Beam;
use crate::world::{SurfacePoint, World};

use super::state::Squad;

/// The map the leaders plan on, and what a route needs.
#[derive(Clone)]
pub(super) struct Navigator {
    /// The world's map, shared by every leader; `None` where each leader
    /// draws its own ([`RouteState::sensed`]).
    known: Option<ClearanceMap>,
    /// A robot's centre needs this much clearance (its radius and the
    /// crossing margin), m.
    pub(super) min_clearance_m: f64,
    /// The most clearance a map keeps, m.
    cap: f64,
}

impl Navigator {
    /// The map a squad's leader plans on (`rs` its route state): the
    /// world's, or the one it draws from its scans, once made.
    pub(super) fn map_of<'a>(&'a self, rs: &'a RouteState) -> Option<&'a ClearanceMap> {
        (self.known.as_ref()).or(rs.sensed.as_deref().map(SensedMap::map))
    }
}

/// On a sensed map, a route is planned again this soon after the last
/// when a scan has shown something new where the travel formation would
/// pass, s (the planning budget: a few milliseconds each).
pub(super) const SENSED_REPLAN_S: f64 = 0.25;

/// How far round its start and its target's path a leader's sensed map
/// reaches, m: beyond, the ground is taken as open and unmapped.
pub(super) const SENSED_REACH_M: f64 = 15.0;

thread_local! {
    /// The thread's route search buffers (one map's worth of cells).
    static PLANNER: RefCell<Planner> = RefCell::new(Planner::default());
}

/// Where the route of a squad stands.
#[derive(Clone, Default)]
pub(super) struct RouteState {
    pub(super) route: Option<Route>,
    /// When it was planned, s, and to where.
    planned_t: f64,
    planned_to: Vec2,
    /// Whether the target was found unreachable (said once).
    pub(super) unreachable: bool,
    /// The map the leader draws from its scans (`map = "sensed"`), made
    /// at its first plan.
    sensed: Option<Box<SensedMap>>,
    /// Whether a scan since the last plan has narrowed the ground below
    /// what the travel formation wants.
    narrowed: bool,
    /// Where the route must not go: the gaps the leader refused on the
    /// spot. A new one has the route planned again at once.
    blocked: Vec<Blocked>,
    /// A route's buffers kept while there is no route.
    spare: Route,
}

impl RouteState {
    /// Whether the squad draws its own map (`map = "sensed"`, once made).
    pub(super) fn draws(&self) -> bool {
        self.sensed.is_some()
    }

    /// A follower's proximity reading (`near`, from `at`, within `range`
    /// m) drawn on the squad's sensed map, if it draws one.
    pub(super) fn note_near(&mut self, at: Vec2, range: f64, near: &[SurfacePoint]) {
        if let Some(m) = self.sensed.as_deref_mut() {
            m.note_near(at, range, near);
        }
    }

    /// A lost robot at `at`, which a robot's centre must keep `radius` m
    /// from, kept off the route from now on (planned again at once if it
    /// is new).
    pub(super) fn keep_off(&mut self, at: Vec2, radius: f64) {
        if self.blocked.iter().any(|b| b.center.distance(at) < 0.05) {
            return;
        }
        self.blocked.push(Blocked { center: at, radius });
        self.planned_t = f64::NEG_INFINITY;
    }

    /// A gap `width` m wide at `mid`, refused by the crossing rule, kept
    /// off the route from now on, and the route planned again (at the
    /// next step: planning is due at once).
    pub(super) fn block(&mut self, mid: Vec2, width: f64) {
        let b = Blocked {
            center: mid,
            radius: 0.5 * width + 0.1,
        };
        if !self.blocked.contains(&b) {
            self.blocked.push(b);
            self.planned_t = f64::NEG_INFINITY;
        }
    }
}

impl Navigator {
    /// The navigator of `cfg` over `world`, if it has a map.
    pub(super) fn new(cfg: &SimConfig, world: &Arc<World>, margin_m: f64) -> Option<Navigator> {
        if cfg.navigation.map == MapKind::None || world.obstacles().is_empty() {
            return None;
        }
        let min_clearance_m = cfg.robot.radius + margin_m;
        let cap = (min_clearance_m + 2.0).max(3.0);
        // The obstacles, with room round them to go round; beyond, open.
        let corners = world
            .obstacles()
            .iter()
            .flat_map(|o| [o.aabb().min, o.aabb().max]);
        let region = Aabb::around(corners).grown(cap + 2.0);
        let known = (cfg.navigation.map == MapKind::Known)
            .then(|| ClearanceMap::lazy(world.clone(), region, cap));
        Some(Navigator {
            known,
            min_clearance_m,
            cap,
        })
    }

    /// Squad `sq`'s sensed map, made if it has none yet: round its leader
    /// at `from` and its target's path over the run (`duration` s).
    fn sensed_map<'a>(&self, sq: &'a mut Squad, from: Vec2, duration: f64) -> &'a mut SensedMap {
        let (target, rs) = (&sq.target, &mut sq.route);
        rs.sensed.get_or_insert_with(|| {
            let mut t = target.clone();
            let mut path = vec![from, t.state().pose.pos];
            let steps = (duration / 0.5).ceil().clamp(0.0, 20_000.0) as usize;
            for _ in 0..steps {
                t.advance(0.5);
                path.push(t.state().pose.pos);
            }
            let region = Aabb::around(path).grown(SENSED_REACH_M + self.cap);
            Box::new(SensedMap::new(region, self.cap))
        })
    }

    /// `p` pulled onto `m`, a cell inside its edge.
    fn onto(m: &ClearanceMap, p: Vec2) -> Vec2 {
        let lo = m.origin + Vec2::new(m.cell, m.cell);
        let hi = m.origin + Vec2::new((m.nx - 1) as f64, (m.ny - 1) as f64) * m.cell;
        Vec2::new(p.x.clamp(lo.x, hi.x), p.y.clamp(lo.y, hi.y))
    }

    /// Squad `sq`'s route from its leader at `pose` to its target, kept:
    /// its `scan` drawn on its map if it draws one, and the route planned
    /// again if due, at time `t`, for a travel formation that wants `want`
    /// m of clearance. Whether the target was just found unreachable.
    pub(super) fn keep(
        &self,
        cfg: &SimConfig,
        sq: &mut Squad,
        pose: Pose,
        scan: &[Beam],
        t: f64,
        want: f64,
    ) -> bool {
        let from = pose.pos;
        if self.known.is_none() {
            let map = self.sensed_map(sq, from, cfg.duration);
            if map.note_scan(pose, scan).is_some_and(|c| c < want) {
                sq.route.narrowed = true;
            }
        }
        let nav = &cfg.navigation;
        let to = sq.target_now.pose.pos;
        let rs = &mut sq.route;
        let due = rs.route.is_none() && !rs.unreachable
            || t - rs.planned_t >= nav.replan_s - 1e-9
            || to.distance(rs.planned_to) > nav.replan_distance_m
            || rs.narrowed && t - rs.planned_t >= SENSED_REPLAN_S - 1e-9;
        if !due {
            return false;
        }
        // The world's map, or the one this leader has drawn (made above).
        let Some(map) = (self.known.as_ref()).or(rs.sensed.as_deref().map(SensedMap::map)) else {
            return false;
        };
        rs.planned_t = t;
        rs.planned_to = to;
        rs.narrowed = false;
        // The last route's buffers, filled again: a warm plan allocates
        // nothing.
        let mut r = (rs.route.take()).unwrap_or_else(|| std::mem::take(&mut rs.spare));
        let found = self.plan(map, &rs.blocked, from, to, want, &mut r);
        let newly = !found && !rs.unreachable;
        rs.unreachable = !found;
        if found {
            // The route begins where the leader is, and ends at the target
            // (both pulled onto the map to plan).
            if r.points[0] != from {
                r.points.insert(0, from);
            }
            if r.points.last() != Some(&to) {
                r.points.push(to);
            }
            rs.route = Some(r);
        } else {
            rs.spare = r;
        }
        newly
    }

    /// A route for one robot of squad `sq` from `from` to `to` into `r`,
    /// on the squad's map, kept out of `blocked`: whether one was found
    /// (a follower's own way back to its slot, `rejoin.rs`).
    pub(super) fn route_between(
        &self,
        sq: &Squad,
        blocked: &[Blocked],
        from: Vec2,
        to: Vec2,
        r: &mut Route,
    ) -> bool {
        let rs = &sq.route;
        let Some(map) = (self.known.as_ref()).or(rs.sensed.as_deref().map(SensedMap::map)) else {
            return false;
        };
        let found = self.plan(map, blocked, from, to, self.min_clearance_m, r);
        if found {
            if r.points.first() != Some(&from) {
                r.points.insert(0, from);
            }
            if r.points.last() != Some(&to) {
                r.points.push(to);
            }
        }
        found
    }

    /// A route on `map` from `from` to `to` into `r`, kept out of
    /// `blocked`, for a travel formation that wants `want` m of
    /// clearance: whether one was found.
    fn plan(
        &self,
        map: &ClearanceMap,
        blocked: &[Blocked],
        from: Vec2,
        to: Vec2,
        want: f64,
        r: &mut Route,
    ) -> bool {
        // A cell's clearance is its centre's: the middle of a passage a
        // robot just fits may lie up to half a cell's diagonal from the
        // nearest centre. The map lets such a cell pass; the gap rule
        // and the safety layer judge the passage itself.
        let fits = self.min_clearance_m - std::f64::consts::FRAC_1_SQRT_2 * map.cell;
        let p = RouteParams::new(fits, want);
        // The straight way, looked at as far as a search would reach.
        let reach = Planner::reach_m(map);
        let d = from.distance(to);
        let ahead = if d > reach {
            from + (to - from) * (reach / d)
        } else {
            to
        };
        let least = map.least_along(from, ahead);
        if least >= want.min(map.cap) && clear_of(blocked, from, to) {
            // Nothing in the way: straight there.
            r.points.clear();
            r.points.extend([from, to]);
            r.clearance.clear();
            r.clearance.extend([map.clearance(from), least]);
            r.cost = d;
            return true;
        }
        let (a, b) = (Self::onto(map, from), Self::onto(map, to));
        PLANNER.with_borrow_mut(|pl| pl.plan_into(map, a, b, &p, blocked, r))
    }
}
