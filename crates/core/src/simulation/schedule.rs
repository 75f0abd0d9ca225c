//! The schedule: a squad's keyframes change its scale, rotation and cruise
//! formation at their times (§3, the formation scaling and rotating while
//! it moves).

use crate::events::EventKind;

use super::Simulation;

impl Simulation {
    /// The schedule phase: every keyframe due by now takes effect, each
    /// squad's in time order.
    pub(super) fn apply_schedule(&mut self) {
        for s in 0..self.squads.len() {
            loop {
                let sq = &mut self.squads[s];
                let Some(kf) = sq.schedule.get(sq.next_keyframe).copied() else {
                    break;
                };
                if kf.t > self.t + 1e-9 {
                    break;
                }
                sq.next_keyframe += 1;
                sq.scale = kf.scale.unwrap_or(sq.scale);
                sq.rotation = kf.rotation.unwrap_or(sq.rotation);
                sq.cruise = kf.formation.unwrap_or(sq.cruise);
                sq.last_change_t = self.t;
                let detail = format!(
                    "scale {:.3}, rotation {:.1} deg, cruise {}",
                    sq.scale,
                    sq.rotation.to_degrees(),
                    sq.formations[sq.cruise].name
                );
                let id = sq.id;
                self.event(id, None, EventKind::ScheduleApplied, detail);
            }
        }
    }
}
