//! The leader's crossing state machine: when to apply the gap rule of
//! eqs 16-21, when to command the line formation, and when the crossing is
//! over (section 4.2), including the cases the paper leaves open.
//!
//! - A gap is a pair of obstacles seen by the range sensor, its bottleneck
//!   the pair of hits found by the paper's d_m search, its path point the
//!   midpoint of eqs 16-21.
//! - It is *in the way* when the target is further along the gap's axis
//!   than the leader (beyond the gap, or heading into it) and the corridor
//!   the formation would sweep toward the target touches either obstacle;
//!   obstacles not in the way are ignored.
//! - It is *passable* when wider than one robot plus a margin on each side;
//!   a narrower gap is refused and the leader looks for another way, as it
//!   does around a lone obstacle: it heads for the free direction nearest
//!   to the target, wide enough for the formation ([`detour_bearing`]).
//!   A crossing starts only on a gap passable for certain at the sensor's
//!   resolution ([`Gap::least_width`]); one passable only as read is
//!   approached and read again, closer.
//! - Crossing starts after the gap has been seen in `confirm_scans`
//!   consecutive scans within `trigger_range_m`; the line formation is
//!   commanded only if the cruise formation is wider than the gap. The
//!   leader lines up with the gap's axis and drives through; the crossing
//!   ends when it and every follower are `exit_clearance_m` past the far
//!   end of the pair as the leader has seen it (the bottleneck itself for
//!   two discs, the exit for a corridor). Where the way on along the
//!   axis is blocked the passage bends, and is followed and measured along
//!   the leader's trail instead (`bend.rs`). A crossed gap is not crossed
//!   again, and no two switches come within `hold_s` of each other: the
//!   formation does not flicker.

mod back_off;
mod bend;
mod chain;
mod exit;
mod held;
mod lanes;
mod width;
pub use exit::WAIT_S as STRAGGLER_WAIT_S;

pub use super::detour::detour_bearing;
pub use super::gap::{gaps_in_scan, Gap};
use super::gap::{gaps_into, ray_spacing};
use super::recall::Recall;
use crate::formation::passage::{Commanded, PassageFit};
use crate::formation::trail::{Trail, TrailMode};
use crate::geometry::{nearest_on_segment, wrap_angle, Vec2};
use crate::navigation::map::ClearanceMap;
use crate::robot::{Pose, SquadId};
use crate::sensing::Beam;
use crate::world::ObstacleId;
pub use lanes::{Claim, LANE_SEP_M, WAIT_MAX_S};

/// Settings of the crossing rule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CrossingParams {
    /// Start crossing when the gap's path point is this near, m.
    pub trigger_range_m: f64,
    /// Clearance asked for on each side of a robot in a gap, m.
    pub margin_m: f64,
    /// Consecutive scans a gap must be seen in before crossing starts.
    pub confirm_scans: u32,
    /// How far past the bottleneck every robot must be to end crossing, m.
    pub exit_clearance_m: f64,
    /// Largest angle between the gap and the target direction, rad.
    pub max_turn_rad: f64,
    /// Distance of the steering point ahead of the leader, m.
    pub lookahead_m: f64,
    /// Least time between two formation switches, s.
    pub hold_s: f64,
    /// A gap refused nearer its mouth than this is backed off to this far
    /// before the leader turns to go round, m ([`back_off`]).
    pub back_off_m: f64,
    /// In a passage the travel formation shrinks, down to this fraction
    /// of its scale, before its shape switches (1: it never shrinks;
    /// [`PassageFit::choose`]).
    pub shrink_to: f64,
}

impl Default for CrossingParams {
    fn default() -> Self {
        CrossingParams {
            trigger_range_m: 4.0,
            margin_m: 0.1,
            confirm_scans: 3,
            exit_clearance_m: 1.0,
            max_turn_rad: 80f64.to_radians(),
            lookahead_m: 1.0,
            hold_s: 2.0,
            back_off_m: 2.0,
            shrink_to: 0.6,
        }
    }
}

/// Where the crossing stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Tracking the target (or going around what blocks it).
    Free,
    /// Heading for a gap's bottleneck.
    Approach,
    /// Past the bottleneck, waiting for the followers to be through.
    Through,
}

/// What the leader steers for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Goal {
    Target,
    /// A steering point with the heading to hold there.
    Waypoint(Pose),
}

/// Something worth an entry in the event log.
#[derive(Clone, Debug, PartialEq)]
pub enum CrossingEvent {
    /// `formation`: what the passage is crossed in, if not the travel
    /// formation as scheduled.
    /// `lane`: in the lane on its right, the gap being crossed the other
    /// way by another squad ([`lanes`]).
    Started {
        width: f64,
        mid: Vec2,
        formation: Option<Commanded>,
        lane: bool,
    },
    /// `left_behind`: followers not through when it ended, after the
    /// leader had waited for them ([`exit`]); they rejoin.
    Ended {
        left_behind: usize,
    },
    /// `back_off`: the leader backs off it first ([`back_off`]).
    Refused {
        width: f64,
        mid: Vec2,
        back_off: bool,
    },
    Detour {
        bearing: f64,
    },
    /// It waits short of the gap at `mid`, which squad `to` is crossing
    /// the other way ([`lanes`]).
    GaveWay {
        mid: Vec2,
        to: SquadId,
    },
    /// Stuck, it follows its route alone for a while
    /// ([`crate::navigation::recovery`]).
    Recovering,
}

/// What the pilot decided this step.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    pub goal: Goal,
    /// The formation the followers should hold in the passage, if not the
    /// travel formation as scheduled ([`PassageFit::choose`]).
    pub formation: Option<Commanded>,
    pub gap: Option<Gap>,
    /// What the followers do with the leader's trail.
    pub trail: TrailMode,
    pub events: Vec<CrossingEvent>,
}

/// What the leader knows when it plans.
pub struct PilotInput<'a> {
    pub t: f64,
    pub pose: Pose,
    pub radius: f64,
    pub scan: &'a [Beam],
    pub target: Vec2,
    /// Whether the target stands still (the squad waits at it).
    pub target_still: bool,
    /// Half the width of the corridor the cruise formation sweeps, m
    /// (its half-width plus a robot radius and margin):
    /// `fit.corridor_half()`, computed once.
    pub corridor_half: f64,
    /// What a passage may be crossed in.
    pub fit: PassageFit<'a>,
    /// Followers' positions as they last reported them.
    pub followers: &'a [Vec2],
    /// The robots it senses near it; a lost one (not active) in a gap
    /// narrows it ([`Crossing::plugged`]).
    pub neighbours: &'a [crate::sensing::Neighbour],
    /// The leader's route on its map, if it has one: a gap the route does
    /// not go through is not in the way (a cul-de-sac's mouth, a pair the
    /// route goes round).
    pub route: Option<&'a [Vec2]>,
    /// The map the route was planned on, if any: a gap's width on it
    /// ([`PilotInput::width_on_map`]).
    pub map: Option<&'a ClearanceMap>,
    /// The leader's squad, and the gaps other squads' leaders are crossing
    /// as it hears them ([`lanes`]).
    pub squad: SquadId,
    pub claims: &'a [Claim],
}

impl PilotInput<'_> {
    /// Whether gap `g` can be in the way: without a route, any; with one,
    /// only a gap it goes through (between the gap's two hits).
    fn on_route(&self, g: &Gap) -> bool {
        self.route.is_none_or(|r| {
            r.windows(2)
                .any(|w| crate::geometry::segments_cross(w[0], w[1], g.c, g.b))
        })
    }
}

/// The leader's crossing memory.
#[derive(Clone, Debug)]
pub struct Crossing {
    pub stage: Stage,
    gap: Option<Gap>,
    /// The formation commanded for the passage, if not the travel one,
    /// and the one the passage needs (commanded once the hold is over).
    passage: Option<Commanded>,
    want: Option<Commanded>,
    /// The least width of the passage's gaps so far, m, and whether it
    /// has more than one.
    least_width: f64,
    /// The width on the leader's map of the gap it crosses (the least of
    /// a chain's), m, read when the crossing starts or chains on.
    map_width: f64,
    chained: bool,
    confirm: u32,
    candidate: Option<(ObstacleId, ObstacleId)>,
    crossed: Vec<Vec2>,
    refused: Vec<(ObstacleId, ObstacleId)>,
    last_switch_t: f64,
    /// A line refused on approach is held until then (s): no two
    /// formation switches come within `hold_s` of each other.
    line_until: f64,
    /// The formation so held.
    lingering: Option<Commanded>,
    detouring: bool,
    /// The heading of the detour under way, kept while it stays free.
    detour_heading: Option<f64>,
    /// The way a boxed-in leader turns on the spot (+1 left, -1 right;
    /// 0 while it is not).
    spin: f64,
    /// How far past the bottleneck the pair's surfaces reach, m.
    depth: f64,
    /// The next gap of a chain, seen while crossing this one.
    ahead: Option<Gap>,
    /// This scan's gaps and what was concluded of them: buffers, kept
    /// from step to step so that planning allocates nothing once warm.
    gaps: Vec<Gap>,
    seen: Vec<Seen>,
    /// The scan without the pairs approached from afar (a buffer), and
    /// the obstacles left out of it.
    masked: Vec<Beam>,
    masked_ids: Vec<ObstacleId>,
    /// The leader's path since the crossing started.
    trail: Trail,
    /// The passage has turned off the gap's axis ([`bend`]).
    bent: bool,
    /// How far along the trail a surface was last within the travel
    /// formation's half-width, m (a bent passage's end so far).
    exit_arc: f64,
    /// The leader's heading when it came out of a bent passage.
    exit_heading: Option<f64>,
    /// A long formation leaves the passage as a convoy ([`exit`]).
    convoy: bool,
    /// Backing off a gap refused at its mouth.
    back_off: Option<back_off::BackOff>,
    /// Since when the target has been behind the gap being crossed.
    target_behind: Option<f64>,
    /// The hits of the last few scans, for the directions out of view.
    recall: Recall,
    /// When this crossing started, s; the lane taken in its gap (the
    /// offset of the lane's middle to the right of the gap's midpoint,
    /// m), and since when the leader has waited for another squad to come
    /// through ([`lanes`]).
    started_t: f64,
    lane: Option<f64>,
    waiting_since: Option<f64>,
    /// Since when the leader has waited at the axis bound for followers
    /// not yet through ([`exit`]).
    stragglers_since: Option<f64>,
    /// The gap it gives way at, while another squad holds it.
    yielding: Option<Gap>,
}

impl Default for Crossing {
    fn default() -> Self {
        Crossing {
            stage: Stage::Free,
            gap: None,
            passage: None,
            want: None,
            least_width: f64::INFINITY,
            map_width: f64::INFINITY,
            chained: false,
            confirm: 0,
            candidate: None,
            crossed: Vec::new(),
            refused: Vec::new(),
            last_switch_t: f64::NEG_INFINITY,
            line_until: f64::NEG_INFINITY,
            lingering: None,
            detouring: false,
            detour_heading: None,
            spin: 0.0,
            depth: 0.0,
            ahead: None,
            gaps: Vec::new(),
            seen: Vec::new(),
            masked: Vec::new(),
            masked_ids: Vec::new(),
            trail: Trail::default(),
            bent: false,
            convoy: false,
            exit_arc: 0.0,
            exit_heading: None,
            back_off: None,
            target_behind: None,
            recall: Recall::default(),
            started_t: f64::NEG_INFINITY,
            lane: None,
            waiting_since: None,
            stragglers_since: None,
            yielding: None,
        }
    }
}

/// A candidate gap with what the leader concluded about it.
#[derive(Clone, Copy, Debug)]
struct Seen {
    gap: Gap,
    in_way: bool,
    /// In the way but beyond trigger range (a throat deep in a funnel).
    ahead_far: bool,
    /// Passable for certain at the sensor's resolution from here
    /// ([`Gap::least_width`]); a gap passable only as read is approached
    /// to be read again, closer, before a crossing starts or it is refused.
    sure: bool,
}

/// Hit points of the scan in world coordinates.
fn hit_points(pose: Pose, scan: &[Beam]) -> impl Iterator<Item = (Vec2, ObstacleId)> + '_ {
    scan.iter().filter_map(move |b| {
        b.obstacle.map(|id| {
            (
                pose.pos + Vec2::from_polar(pose.theta + b.bearing, b.distance),
                id,
            )
        })
    })
}

/// Whether the corridor of half-width `half` from `from` to `to` holds any
/// hit point of obstacle `a` or `b`.
fn corridor_touches(
    input: &PilotInput,
    to: Vec2,
    half: f64,
    ids: (ObstacleId, ObstacleId),
) -> bool {
    hit_points(input.pose, input.scan)
        .filter(|(_, id)| *id == ids.0 || *id == ids.1)
        .any(|(p, _)| p.distance(nearest_on_segment(p, input.pose.pos, to)) < half)
}

impl Crossing {
    /// Boxed in within the field of view: turn on the spot and look
    /// again, toward the target's side, and on the same way until a free
    /// direction shows (with the target dead ahead the side would flip
    /// from step to step, and the leader would never turn).
    fn turn_on_the_spot(&mut self, input: &PilotInput) -> Goal {
        let pose = input.pose;
        if self.spin == 0.0 {
            let want = wrap_angle((input.target - pose.pos).angle() - pose.theta);
            self.spin = if want < 0.0 { -1.0 } else { 1.0 };
        }
        Goal::Waypoint(Pose {
            pos: pose.pos,
            theta: wrap_angle(pose.theta + self.spin * std::f64::consts::FRAC_PI_2),
        })
    }

    /// The gap being crossed, if any.
    pub fn gap(&self) -> Option<Gap> {
        self.gap
    }

    /// One planning step.
    pub fn plan(&mut self, input: &PilotInput, params: &CrossingParams) -> Plan {
        let mut events = Vec::new();
        self.recall.note(input.t, input.pose, input.scan);
        // Giving way to a squad crossing the other way.
        if let Some(goal) = (self.stage == Stage::Free)
            .then(|| self.waiting_goal(input))
            .flatten()
        {
            return Plan {
                goal,
                formation: self.lingering.filter(|_| input.t < self.line_until),
                gap: None,
                trail: TrailMode::Off,
                events,
            };
        }
        // Nothing in sight, nor just out of view: nothing to cross,
        // nothing to go round.
        if self.stage == Stage::Free
            && input.scan.iter().all(|b| b.obstacle.is_none())
            && (self.recall)
                .unseen(input.pose, input.scan, Self::reach(input), |_| false)
                .is_empty()
        {
            self.confirm = 0;
            self.candidate = None;
            self.detouring = false;
            return Plan {
                goal: Goal::Target,
                formation: None,
                gap: None,
                trail: TrailMode::Off,
                events,
            };
        }
        if self.stage == Stage::Free {
            self.look_for_gap(input, params, &mut events);
        }
        let goal = match self.stage {
            Stage::Free => self.free_goal(input, params, &mut events),
            _ => self.crossing_goal(input, params, &mut events),
        };
        Plan {
            goal,
            formation: (self.passage)
                .filter(|_| self.stage != Stage::Free)
                .or(self.lingering.filter(|_| input.t < self.line_until)),
            gap: self.gap.filter(|_| self.stage != Stage::Free),
            trail: match (self.stage, self.bent) {
                (Stage::Free, _) => TrailMode::Off,
                (_, false) => TrailMode::Record,
                (_, true) => TrailMode::Follow,
            },
            events,
        }
    }

    /// This scan's gaps, but those crossed already, into `self.seen` with
    /// whether each is in the way.
    fn classify(&mut self, input: &PilotInput, params: &CrossingParams) {
        let to_target = input.target - input.pose.pos;
        let passable = 2.0 * (input.radius + params.margin_m);
        let spacing = ray_spacing(input.scan);
        gaps_into(input.pose, input.scan, &mut self.gaps);
        let crossed = &self.crossed;
        self.seen.clear();
        self.seen.extend(
            self.gaps
                .iter()
                .filter(|g| !crossed.iter().any(|m| m.distance(g.mid) < 1.0))
                .map(|&gap| {
                    // The target is further along the gap's axis than the
                    // leader: beyond the gap, or heading into it.
                    let ahead = gap.normal.dot(input.target - input.pose.pos) > 0.0
                        && gap.normal.dot(input.pose.pos - gap.mid) < 0.0;
                    let turn =
                        wrap_angle((gap.mid - input.pose.pos).angle() - to_target.angle()).abs();
                    let near = gap.mid.distance(input.pose.pos) <= params.trigger_range_m;
                    let way = ahead
                        && input.on_route(&gap)
                        && turn <= params.max_turn_rad
                        && corridor_touches(
                            input,
                            input.target,
                            input.corridor_half,
                            gap.obstacles,
                        );
                    Seen {
                        gap,
                        in_way: way && near,
                        ahead_far: way && !near,
                        sure: gap.least_width(input.pose.pos, spacing) >= passable,
                    }
                }),
        );
    }

    fn look_for_gap(
        &mut self,
        input: &PilotInput,
        params: &CrossingParams,
        events: &mut Vec<CrossingEvent>,
    ) {
        let passable = 2.0 * (input.radius + params.margin_m);
        self.classify(input, params);
        let seen = std::mem::take(&mut self.seen);
        self.decide_gap(&seen, input, params, passable, events);
        self.seen = seen;
    }

    /// Refuses the narrow gaps in the way, and takes the best passable one
    /// once seen for `confirm_scans` scans.
    fn decide_gap(
        &mut self,
        seen: &[Seen],
        input: &PilotInput,
        params: &CrossingParams,
        passable: f64,
        events: &mut Vec<CrossingEvent>,
    ) {
        for s in seen.iter().filter(|s| s.in_way && s.gap.width < passable) {
            if !self.refused.contains(&s.gap.obstacles) {
                self.refused.push(s.gap.obstacles);
                let back_off = self.back_off_from(&s.gap, input, params);
                events.push(CrossingEvent::Refused {
                    width: s.gap.width,
                    mid: s.gap.mid,
                    back_off,
                });
            }
        }
        let to_target = (input.target - input.pose.pos).angle();
        let best = seen
            .iter()
            .filter(|s| s.in_way && s.sure && !self.refused.contains(&s.gap.obstacles))
            .min_by(|a, b| {
                let ta = wrap_angle((a.gap.mid - input.pose.pos).angle() - to_target).abs();
                let tb = wrap_angle((b.gap.mid - input.pose.pos).angle() - to_target).abs();
                ta.total_cmp(&tb)
            });
        let Some(best) = best else {
            self.confirm = 0;
            self.candidate = None;
            return;
        };
        if self.candidate == Some(best.gap.obstacles) {
            self.confirm += 1;
        } else {
            self.candidate = Some(best.gap.obstacles);
            self.confirm = 1;
        }
        if self.confirm >= params.confirm_scans && input.t - self.last_switch_t >= params.hold_s {
            // Chosen for the width the gap has for certain from here (in
            // the lane on the right, where a squad crosses it the other way).
            (self.lane, self.map_width) = (None, input.width_on_map(&best.gap));
            if let Some(other) = Self::opposing(&best.gap, input) {
                if !self.take_lane(&best.gap, other, passable, input) && !self.waited_out(input.t) {
                    // One lane, and the other squad is crossing it.
                    self.give_way(best.gap, other.squad, input.t, params, events);
                    return;
                }
            }
            self.started_t = input.t;
            self.waiting_since = None;
            self.stragglers_since = None;
            let certain = self.usable_width(&best.gap, input);
            let choice = input.fit.choose(certain);
            let line = choice != input.fit.travel;
            self.stage = Stage::Approach;
            self.gap = Some(best.gap);
            self.depth = 0.0;
            self.ahead = None;
            self.trail.clear();
            (self.bent, self.convoy) = (false, false);
            self.exit_heading = None;
            self.passage = line.then_some(choice);
            self.want = self.passage;
            self.least_width = certain;
            self.chained = false;
            if line {
                self.last_switch_t = input.t;
            }
            self.detouring = false;
            self.back_off = None;
            events.push(CrossingEvent::Started {
                width: best.gap.width,
                mid: best.gap.mid,
                formation: self.passage,
                lane: self.lane.is_some(),
            });
        }
    }

    fn free_goal(
        &mut self,
        input: &PilotInput,
        params: &CrossingParams,
        events: &mut Vec<CrossingEvent>,
    ) -> Goal {
        if let Some(goal) = self.back_off_goal(input, params) {
            return goal;
        }
        let pose = input.pose;
        let reach = Self::reach(input);
        // On its target (within its own radius, as when it waits at a
        // still one) nothing lies between: no detour. A corridor that short
        // is blocked by a hit just beside the leader for one heading and
        // not for the next, and a leader turning to its rest heading took
        // a detour every other step, for ever.
        if reach < input.radius {
            self.detouring = false;
            return Goal::Target;
        }
        let want = wrap_angle((input.target - pose.pos).angle() - pose.theta);
        // A passable gap in the way beyond trigger range is not gone
        // round: its pair is left out of the detour until it is in range
        // (a funnel's walls converge on its throat long before).
        let masked = self.mask_far_pairs(input, params);
        let scan = if masked { &self.masked[..] } else { input.scan };
        let masked_ids = &self.masked_ids;
        let left_out = |id: ObstacleId| masked && masked_ids.contains(&id);
        let recalled = self.recall.unseen(pose, input.scan, reach, left_out);
        let keep = (self.detour_heading)
            .filter(|_| self.detouring)
            .map(|h| wrap_angle(h - pose.theta));
        let bearing = detour_bearing(
            pose,
            scan,
            recalled,
            input.target,
            input.corridor_half,
            reach,
            keep,
        );
        if bearing.is_some() {
            self.spin = 0.0;
        }
        match bearing {
            Some(b) if wrap_angle(b - want).abs() < 1e-9 => {
                self.detouring = false;
                Goal::Target
            }
            Some(b) => {
                if !self.detouring {
                    events.push(CrossingEvent::Detour { bearing: b });
                }
                self.detouring = true;
                self.detour_heading = Some(wrap_angle(pose.theta + b));
                let heading = pose.theta + b;
                Goal::Waypoint(Pose {
                    pos: pose.pos + Vec2::from_angle(heading) * (2.0 * params.lookahead_m),
                    theta: wrap_angle(heading),
                })
            }
            None => {
                self.detouring = true;
                self.turn_on_the_spot(input)
            }
        }
    }

    /// How far ahead a detour looks: to the target, or as far as the
    /// sensor reaches.
    fn reach(input: &PilotInput) -> f64 {
        (input.target.distance(input.pose.pos))
            .min(input.scan.iter().map(|b| b.distance).fold(0.0, f64::max))
    }

    fn refresh_gap(&mut self, input: &PilotInput) {
        let Some(old) = self.gap else { return };
        gaps_into(input.pose, input.scan, &mut self.gaps);
        if let Some(&g) = self.gaps.iter().find(|g| g.obstacles == old.obstacles) {
            // Keep the normal's sense: from the start side to the far side.
            let normal = if g.normal.dot(old.normal) < 0.0 {
                -g.normal
            } else {
                g.normal
            };
            self.gap = Some(Gap { normal, ..g });
        }
    }

    /// Whether a lost robot the leader senses stands in gap `g` and leaves
    /// neither side of it `passable` m wide: a gap plugged by a robot is a
    /// gap too narrow.
    fn plugged(g: &Gap, input: &PilotInput, passable: f64) -> bool {
        let r = input.radius;
        (input.neighbours.iter().filter(|nb| !nb.active)).any(|nb| {
            let on = nearest_on_segment(nb.pos, g.c, g.b);
            on.distance(nb.pos) < r + 0.5 * passable
                && (nb.pos.distance(g.c) - r).max(nb.pos.distance(g.b) - r) < passable
        })
    }

    /// The gap approached turns out too narrow: refused, and back to
    /// tracking; a line commanded stays until the hold is over, so that
    /// the switch back comes no sooner than `hold_s` after the switch to it.
    fn refuse_on_approach(
        &mut self,
        gap: Gap,
        input: &PilotInput,
        params: &CrossingParams,
        events: &mut Vec<CrossingEvent>,
    ) {
        self.stage = Stage::Free;
        self.refused.push(gap.obstacles);
        self.drop_passage(input.t, params);
        let back_off = self.back_off_from(&gap, input, params);
        events.push(CrossingEvent::Refused {
            width: gap.width,
            mid: gap.mid,
            back_off,
        });
    }

    fn crossing_goal(
        &mut self,
        input: &PilotInput,
        params: &CrossingParams,
        events: &mut Vec<CrossingEvent>,
    ) -> Goal {
        self.trail.push(input.pose.pos);
        self.apply_want(input.t, params);
        if self.bent {
            return self.bent_goal(input, params, events);
        }
        if self.stage == Stage::Approach {
            self.refresh_gap(input);
            self.widen_on_approach(input);
        }
        let gap = self.gap.expect("crossing without a gap");
        // Rays sample the surfaces, so a far gap looks wider than it is;
        // nearer, the estimate tightens and may turn out too narrow.
        let passable = 2.0 * (input.radius + params.margin_m);
        if self.stage == Stage::Approach
            && (gap.width < passable || Self::plugged(&gap, input, passable))
        {
            self.refuse_on_approach(gap, input, params, events);
            return self.free_goal(input, params, events);
        }
        let past = |p: Vec2| gap.normal.dot(p - gap.mid);
        let s = past(input.pose.pos);
        if self.share(&gap, passable, input, params, events) {
            return self.free_goal(input, params, events);
        }
        if self.stage == Stage::Approach && s > -input.radius {
            self.stage = Stage::Through;
        }
        // The pair may be deep (a corridor): the crossing ends past the far
        // end of what the leader has seen of it, not past the bottleneck.
        for (h, id) in hit_points(input.pose, input.scan) {
            if id == gap.obstacles.0 || id == gap.obstacles.1 {
                self.depth = self.depth.max(past(h));
            }
        }
        let clear = self.depth.max(0.0) + params.exit_clearance_m + input.radius;
        if self.stage == Stage::Through {
            if let Some(next) = self.next_in_chain(input, params, gap) {
                self.ahead = Some(next);
            }
        }
        let behind = past(input.target) < -clear;
        if let Some(goal) = self.leave_if_target_behind(&gap, behind, input, params, events) {
            return goal;
        }
        let bound = self.axis_bound(clear, input);
        let left = input
            .followers
            .iter()
            .filter(|&&f| past(f) <= clear)
            .count();
        if self.stage == Stage::Through
            && s > clear
            && (left == 0 || self.waited_for_stragglers(s, bound, left, input.at_target(), input.t))
            && (self.passage.is_none() || input.t - self.last_switch_t >= params.hold_s)
        {
            return self.end_through(gap, left, input, params, events);
        }
        if self.stage == Stage::Through && s > clear && left > 0 && self.long(input) {
            self.leave_as_convoy();
            return self.bent_goal(input, params, events);
        }
        if self.stage == Stage::Through
            && s > input.radius
            && Self::blocked_ahead(input, params, &gap)
        {
            self.bend(input, params);
            return self.bent_goal(input, params, events);
        }
        self.carrot(&gap, s, passable, input, params, bound)
    }
}

#[cfg(test)]
mod tests;
