//! How wide a gap is on the leader's map where its route goes through it
//! ([`PilotInput::width_on_map`]): the scan reads a gap only as wide as
//! what it sees of it, and read from aside the two surfaces' nearest
//! points may be out of its sight (the gap then narrower than read).

use super::PilotInput;
use crate::avoidance::gap::Gap;
use crate::geometry::nearest_on_segment;

/// How far from a gap's midpoint along the route its width is looked for
/// on the map, m (and no less than the gap is wide).
const MAP_WIDTH_REACH_M: f64 = 1.5;

impl PilotInput<'_> {
    /// The least width gap `g` has on the leader's map where its route
    /// goes through it: the narrowest cut square to the route within
    /// [`MAP_WIDTH_REACH_M`] of the gap
    /// ([`ClearanceMap::width_across`](crate::navigation::map::ClearanceMap::width_across)).
    /// Unbounded without a map and route.
    pub fn width_on_map(&self, g: &Gap) -> f64 {
        let (Some(map), Some(route)) = (self.map, self.route) else {
            return f64::INFINITY;
        };
        let reach = MAP_WIDTH_REACH_M.max(g.width);
        let mut least = f64::INFINITY;
        for w in route.windows(2) {
            let (a, b) = (w[0], w[1]);
            let (len, nearest) = (a.distance(b), nearest_on_segment(g.mid, a, b));
            if len < 1e-9 || nearest.distance(g.mid) > reach {
                continue;
            }
            let dir = (b - a) * (1.0 / len);
            let near = dir.dot(nearest - a);
            let (from, to) = ((near - reach).max(0.0), (near + reach).min(len));
            let mut s = from;
            while s <= to {
                least = least.min(map.width_across(a + dir * s, dir));
                s += map.cell;
            }
        }
        least
    }
}
