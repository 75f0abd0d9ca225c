//! Obstacle avoidance: the leader's gap-crossing rule (section 4.2.1,
//! [`gap`]), the crossing state machine around it that also covers the
//! cases the paper leaves open ([`crossing`]), and the safety layer every
//! robot wears ([`safety`]).

pub mod crossing;
pub mod gap;
pub mod safety;
