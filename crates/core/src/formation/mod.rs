//! Formations: slot lists relative to the leader (section 4.1, steps C-G).
//!
//! A formation is a vector of slots, each a (range η*, bearing θ*) pair in
//! the leader's frame (eq 10). The follower moves its own current slot
//! toward the formation's by gradient descent (eqs 11-14, [`gradient`]) and
//! turns it into a desired point by eq 15. Followers are matched to slots by
//! [`assignment`].

pub mod assignment;
pub mod fit;
pub mod gradient;
pub mod passage;
pub mod shapes;
pub mod trail;

pub use shapes::{Formation, Shape, Slot};
