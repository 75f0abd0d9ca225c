//! The formation held through a passage: chosen when the crossing starts
//! ([`PassageFit::choose`](crate::formation::passage::PassageFit::choose)),
//! widened as the gap is read more tightly on approach, changed only once
//! the hold since the last switch is over, and given up (held until the
//! hold is over) when the crossing is.

use super::{Crossing, CrossingParams, PilotInput};

impl Crossing {
    /// Nearer the gap, its width is known more tightly: a formation
    /// shrunk for the width it had for certain from afar grows to what
    /// fits the width it has for certain now (its scale alone: a new
    /// shape waits for the hold, [`Self::apply_want`]). A gap of a chain
    /// keeps the least width of the chain.
    pub(super) fn widen_on_approach(&mut self, input: &PilotInput) {
        let (Some(gap), Some(held)) = (self.gap, self.passage) else {
            return;
        };
        let certain = self.usable_width(&gap, input);
        if certain <= self.least_width || self.chained || self.want != self.passage {
            return;
        }
        self.least_width = certain;
        let now = input.fit.choose(certain);
        if now.formation == held.formation && now.scale > held.scale {
            self.passage = Some(now);
            self.want = self.passage;
        }
    }

    /// The formation the passage needs is commanded, if it is not yet and
    /// the hold since the last switch is over: no two switches come
    /// within `hold_s` of each other, whatever the passage.
    pub(super) fn apply_want(&mut self, t: f64, params: &CrossingParams) {
        if self.want.is_some()
            && self.want != self.passage
            && t - self.last_switch_t >= params.hold_s
        {
            self.passage = self.want;
            self.last_switch_t = t;
        }
    }

    /// The passage's formation is given up at time `t`: held until the
    /// hold is over, so that the switch back comes no sooner than `hold_s`
    /// after the switch to it.
    pub(super) fn drop_passage(&mut self, t: f64, params: &CrossingParams) {
        if self.passage.is_some() {
            let back = (self.last_switch_t + params.hold_s).max(t);
            self.line_until = back;
            self.last_switch_t = back;
        }
        self.lingering = self.passage.take();
        self.want = None;
    }
}
