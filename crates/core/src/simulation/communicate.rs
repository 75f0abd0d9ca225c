//! Communicate: each leader's broadcast ([`LeaderMsg`]: its pose and
//! command, the formation, scale and rotation) goes out, to arrive
//! `comm_delay` steps late; each follower takes it in as its control
//! begins, unless it is out of range or the packet is lost.

use rayon::prelude::*;

use crate::config::Noise;
use crate::controller::LeaderMsg;
use crate::rng::Rng;

use super::state::{Mind, Robot, Squad};
use super::Simulation;

impl Simulation {
    /// The communicate phase: every squad's broadcast goes out (squads in
    /// parallel).
    pub(super) fn communicate(&mut self) {
        let delay = self.cfg.noise.comm_delay_steps as usize;
        // A leader that estimates its pose tells its followers how well
        // it knows it: the covariance of the estimate its broadcast gives.
        if !self.localizers.is_empty() {
            for m in self
                .squads
                .iter_mut()
                .filter_map(|sq| sq.broadcast.as_mut())
            {
                if let Some(l) = self.localizers.get(m.from.index()) {
                    m.leader_cov = l.estimate.pos_cov();
                }
            }
        }
        if self.squads.len() < 256 {
            // Too little work to wake a thread for.
            self.squads.iter_mut().for_each(|sq| send(sq, delay));
        } else {
            (self.squads.par_iter_mut())
                .with_min_len(256)
                .for_each(|sq| send(sq, delay));
        }
    }
}

/// Squad `sq`'s broadcast goes out, to arrive `delay` steps late.
fn send(sq: &mut Squad, delay: usize) {
    sq.outbox.push_back(sq.broadcast);
    while sq.outbox.len() > delay + 1 {
        sq.outbox.pop_front();
    }
}

/// Follower `i` (`r`, `mind`) receives its squad's broadcast, `delay`
/// steps late, unless it is out of range or the packet is lost (each
/// robot has its own random stream: the same whatever the thread count);
/// one that misses it keeps the last it had.
pub(super) fn receive(
    r: &Robot,
    mind: &mut Mind,
    i: usize,
    sq: &Squad,
    noise: &Noise,
    seed: u64,
    step: u64,
) {
    let Some(Some(m)) = (if sq.outbox.len() > noise.comm_delay_steps as usize {
        sq.outbox.front().copied()
    } else {
        None
    }) else {
        return;
    };
    if heard(r, &m, i, noise, seed, step) {
        mind.inbox = Some(m);
    }
}

/// Whether follower `i` (`r`) hears broadcast `m`: within range, and the
/// packet not lost.
fn heard(r: &Robot, m: &LeaderMsg, i: usize, noise: &Noise, seed: u64, step: u64) -> bool {
    if noise
        .comm_range_m
        .is_some_and(|range| r.state.pose.pos.distance(m.leader.pos) > range)
    {
        return false;
    }
    noise.packet_loss <= 0.0
        || Rng::stream(seed ^ 0xC0AA, (i as u64) << 32 | step).unit() >= noise.packet_loss
}
