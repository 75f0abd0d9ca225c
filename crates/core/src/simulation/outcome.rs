//! The outcome: whether the run is over, and its summary.

use crate::metrics::Summary;

use super::state::Squad;
use super::Simulation;
use crate::controller::STILL_TARGET_MPS;
use crate::formation::trail::TrailMode;

/// A leader at a still target turning faster than this, rad/s, has not
/// settled: in one step of 0.05 s it swings a slot 10 m behind it by 2.5 cm.
const SETTLED_TURN_RAD_S: f64 = 0.05;

impl Simulation {
    /// Whether the run is over: out of time, or (with `stop_on_stall`) a
    /// squad stalled and every other caught, or (with `stop_on_catch`)
    /// every target caught and every formation settled, or every leader
    /// near its target for `after_catch_s` since its catch (a target that
    /// got away after the catch keeps the run going, unless the formation
    /// settles meanwhile). At a still target the formation has settled
    /// only with the leader near it (within 2 m, as `after_catch` counts):
    /// a long line pulled out of a passage past its target settled there,
    /// 20-50 m off, and the run ended as a success (fresh worlds, seeds
    /// 1-5, with the convoy exit: 683 of 700 with this rule, 685 without
    /// it, the two lost were settled 30 and 50 m from their targets; it
    /// cost 5 of 500 before the convoy). Asking it of the leader for 5 s
    /// cost 14 more (corridors). Nor while the leader turns there (to the
    /// heading its formation fits at): the slots were measured where its
    /// last heading put them, and a run ended on the step its leader began
    /// a turn of 2 rad/s, its far slots 0.36 m from their followers.
    pub fn done(&self) -> bool {
        if self.t >= self.cfg.duration - 1e-9 {
            return true;
        }
        // Stalled squads end the run once the others have caught; if none
        // stalled, the catch rule below decides (the formation settles).
        let over = |s: &Squad| s.caught_at.is_some() || s.stalled_at.is_some();
        if self.cfg.stop_on_stall
            && self.squads.iter().all(over)
            && self.squads.iter().any(|s| s.stalled_at.is_some())
        {
            return true;
        }
        if !self.cfg.stop_on_catch || self.squads.iter().any(|s| s.caught_at.is_none()) {
            return false;
        }
        // Held along the leader's trail (round a bend), its points are
        // not the formation's slots: not settled (a line of eight round
        // a corridor's bend ended at the catch, bent round the corner;
        // `scenarios/line-round-a-bend.toml`); nor just after, while the
        // followers' reports still answer the trail (a line that had
        // just come out ended 0.78 m off).
        let settled = self.squads.iter().all(|s| {
            s.active.formation == s.cruise
                && s.max_slot_error <= self.cfg.settle_tolerance_m
                && s.broadcast.is_none_or(|m| m.trail != TrailMode::Follow)
                && self.t - s.trail_since >= self.cfg.settle_s
                && (s.held_since.is_some() && !self.turning(s)
                    || s.target_now.v >= STILL_TARGET_MPS)
        });
        let waited = |s: &Squad| {
            s.held_since
                .is_some_and(|h| self.t - h >= self.cfg.after_catch_s - 1e-9)
        };
        settled || self.squads.iter().all(waited)
    }

    /// Whether squad `s`'s leader turned faster than [`SETTLED_TURN_RAD_S`]
    /// in the last step.
    fn turning(&self, s: &Squad) -> bool {
        s.leader
            .is_some_and(|l| self.robots[l.index()].state.cmd.omega.abs() > SETTLED_TURN_RAD_S)
    }

    /// The outcome so far.
    pub fn summary(&self) -> Summary {
        let m = &self.metrics;
        let times: Vec<Option<f64>> = self.squads.iter().map(|s| s.caught_at).collect();
        let caught = times.iter().all(Option::is_some);
        Summary {
            caught,
            catch_time: if caught {
                times.iter().flatten().copied().reduce(f64::max)
            } else {
                None
            },
            squad_catch_times: times,
            collisions: m.collisions,
            min_obstacle_clearance: m.min_obstacle_clearance,
            min_separation: m.min_separation,
            formation_rms: m.formation_rms(),
            formation_rms_settled: m.formation_rms_settled(),
            max_settled_rms: m.max_settled_rms,
            path_length_total: m.path_length.iter().sum(),
            path_length: m.path_length.clone(),
            control_effort: m.control_effort,
            steps: self.steps,
            sim_time: self.t,
            crossings: self.crossings,
            formation_switches: self.switches,
            stalled: self
                .squads
                .iter()
                .any(|s| s.stalled_at.is_some() && s.caught_at.is_none()),
            stall_events: self
                .squads
                .iter()
                .filter(|s| s.stalled_at.is_some())
                .count() as u64,
            unreachable: (self.squads.iter()).any(|s| s.route.unreachable && s.caught_at.is_none()),
            localization: self.loc_tally.summary(),
        }
    }
}
