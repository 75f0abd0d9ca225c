//! Obstacle avoidance: the leader's gap-crossing rule (section 4.2.1,
//! [`gap`]), the crossing state machine around it that also covers the
//! cases the paper leaves open ([`crossing`], going round with
//! [`detour`]), and the safety layer every
//! robot wears ([`safety`]); [`orca`], reciprocal velocity obstacles for
//! crowds, through a point ahead of the axle, and [`reciprocal`], ORCA on
//! the robot's own disc with a passing side, for crowds that must finish;
//! [`recall`], the hits a leader saw and its field of view has turned from;
//! [`roundabout`], squads meeting from many sides kept to one ring.

pub mod crossing;
pub mod detour;
pub mod gap;
pub mod meeting;
pub mod orca;
pub mod recall;
pub mod reciprocal;
pub mod roundabout;
pub mod safety;
