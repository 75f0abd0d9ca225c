//! Navigation above the paper's local rule (issue #15): a map of the
//! clearance, the world's ([`map`]) or one a leader draws from its own
//! scans ([`sensed`]), and a route to the target on it ([`route`]) that
//! knows where the travel formation fits and where only a narrower one
//! does; and a stuck leader's recovery ([`recovery`]). The gap rule (eqs
//! 16-21) stays the local step.

pub mod ahead;
pub mod map;
pub mod recovery;
pub mod route;
pub mod sensed;

pub use map::ClearanceMap;
pub use route::{Blocked, Planner, Route, RouteParams};
pub use sensed::SensedMap;
