//! Navigate: with a map (`[navigation] map = "known"`), each leader keeps
//! a route to its target on it, planned again every `replan_s` or when
//! the target has moved off the route's end; its controller steers along
//! the route (the gap rule stays the local step). A target no route
//! reaches is said once, as `unreachable`.

use std::cell::RefCell;

use crate::config::{MapKind, SimConfig};
use crate::geometry::{Aabb, Vec2};
use crate::navigation::{ClearanceMap, Planner, Route, RouteParams};
use crate::world::World;

use super::state::Squad;

/// The map the leaders plan on, and what a route needs.
pub(super) struct Navigator {
    map: ClearanceMap,
    /// A robot's centre needs this much clearance (its radius and the
    /// crossing margin), m.
    pub(super) min_clearance_m: f64,
}

thread_local! {
    /// The thread's route search buffers (one map's worth of cells).
    static PLANNER: RefCell<Planner> = RefCell::new(Planner::default());
}

/// Where the route of a squad stands.
#[derive(Default)]
pub(super) struct RouteState {
    pub(super) route: Option<Route>,
    /// When it was planned, s, and to where.
    planned_t: f64,
    planned_to: Vec2,
    /// Whether the target was found unreachable (said once).
    pub(super) unreachable: bool,
}

impl Navigator {
    /// The navigator of `cfg` over `world`, if it has a map.
    pub(super) fn new(cfg: &SimConfig, world: &World, margin_m: f64) -> Option<Navigator> {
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
        Some(Navigator {
            map: ClearanceMap::of(world, region, cap),
            min_clearance_m,
        })
    }

    /// `p` pulled onto the map, a cell inside its edge.
    fn onto(&self, p: Vec2) -> Vec2 {
        let m = &self.map;
        let lo = m.origin + Vec2::new(m.cell, m.cell);
        let hi = m.origin + Vec2::new((m.nx - 1) as f64, (m.ny - 1) as f64) * m.cell;
        Vec2::new(p.x.clamp(lo.x, hi.x), p.y.clamp(lo.y, hi.y))
    }

    /// Squad `sq`'s route from its leader at `from` to its target, kept:
    /// planned again if due, at time `t`, for a travel formation that
    /// wants `want` m of clearance. Whether the target was just found
    /// unreachable.
    pub(super) fn keep(
        &self,
        cfg: &SimConfig,
        sq: &mut Squad,
        from: Vec2,
        t: f64,
        want: f64,
    ) -> bool {
        let nav = &cfg.navigation;
        let to = sq.target_now.pose.pos;
        let rs = &mut sq.route;
        let due = rs.route.is_none() && !rs.unreachable
            || t - rs.planned_t >= nav.replan_s - 1e-9
            || to.distance(rs.planned_to) > nav.replan_distance_m;
        if !due {
            return false;
        }
        rs.planned_t = t;
        rs.planned_to = to;
        let p = RouteParams::new(self.min_clearance_m, want);
        let route = if self.map.least_along(from, to) >= want.min(self.map.cap) {
            // Nothing in the way: straight there.
            Some(Route {
                points: vec![from, to],
                clearance: vec![self.map.clearance(from), self.map.least_along(from, to)],
                cost: from.distance(to),
            })
        } else {
            let (a, b) = (self.onto(from), self.onto(to));
            PLANNER.with_borrow_mut(|pl| pl.plan(&self.map, a, b, &p))
        };
        let newly = route.is_none() && !rs.unreachable;
        rs.unreachable = route.is_none();
        rs.route = route.map(|mut r| {
            // The route begins where the leader is, and ends at the target
            // (both pulled onto the map to plan).
            if r.points[0] != from {
                r.points.insert(0, from);
            }
            if r.points.last() != Some(&to) {
                r.points.push(to);
            }
            r
        });
        newly
    }
}
