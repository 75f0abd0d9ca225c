//! Decide: each leader senses (range scan, nearby surfaces, neighbours),
//! plans on its readings, the target and its followers' reports (the gap
//! rule, eqs 16-21, and the formation to command) and chooses its own
//! command; squads in parallel, the effects that are not the squad's own
//! (events, tallies) applied in squad order.

use rayon::prelude::*;

use crate::avoidance::crossing::{Claim, CrossingEvent};
use crate::avoidance::meeting::Meeting;
use crate::avoidance::roundabout::{self, Intent};
use crate::avoidance::safety::{AmongRobots, SafetyParams};
use crate::config::SimConfig;
use crate::controller::{
    Body, FormationPlan, LeaderDecision, LeaderMsg, LeaderView, Method, Readings, RouteAhead,
};
use crate::events::EventKind;
use crate::geometry::Vec2;
use crate::robot::{Pose, RobotId};
use crate::sensing::RobotGrid;
use crate::target::TargetState;
use crate::world::World;

use super::manual::{manual_command, Manual};
use super::navigate::Navigator;
use super::record::RobotSample;
use super::sense::{self, Perception};
use super::state::{Robot, Squad};
use super::Simulation;

/// What a leader leaves for the log: its crossing events, the formation
/// it switched from, if any, and whether its target was just found
/// unreachable.
#[derive(Clone, Default)]
struct LeadEffects {
    events: Vec<CrossingEvent>,
    left: Option<usize>,
    unreachable: bool,
    /// The leader asked its followers to take the slots afresh.
    reassign: bool,
}

/// The decide phase's buffers, kept from step to step.
#[derive(Clone, Default)]
pub(super) struct DecideScratch {
    /// What each squad's leader left for the log.
    effects: Vec<Option<LeadEffects>>,
    /// The gaps the leaders are crossing, as the step began.
    claims: Vec<Claim>,
    /// Where each squad is bound ([`crate::avoidance::roundabout`]).
    intents: Intents,
}

/// Where each squad is bound, by squad, its leader's positions and their
/// grid.
#[derive(Clone, Default)]
struct Intents {
    list: Vec<Intent>,
    from: Vec<Vec2>,
    grid: RobotGrid,
}

/// What every leader's decision reads, the same for all.
struct Context<'a> {
    t: f64,
    step: u64,
    body: Body,
    cfg: &'a SimConfig,
    safety: &'a SafetyParams,
    world: &'a World,
    method: &'a dyn Method,
    perception: &'a Perception,
    robots: &'a [Robot],
    /// The commands from outside, if there are any.
    manual: Option<&'a [Option<Manual>]>,
    navigator: Option<&'a Navigator>,
    /// The gaps the leaders are crossing, as every leader hears them.
    claims: &'a [Claim],
    /// Where every squad is bound, and the grid of where its leader is.
    intents: &'a [Intent],
    intent_grid: &'a RobotGrid,
}

impl Simulation {
    /// The decide phase. What is the leader's own (its command, its row)
    /// waits in its squad for the control phase, which goes through the
    /// robots in order.
    pub(super) fn decide(&mut self) {
        let mut effects = std::mem::take(&mut self.decide_scratch.effects);
        let mut claims = std::mem::take(&mut self.decide_scratch.claims);
        claims.clear();
        claims.extend(self.squads.iter().filter_map(|sq| sq.claim));
        let mut intents = std::mem::take(&mut self.decide_scratch.intents);
        self.gather_intents(&mut intents);
        let cx = Context {
            t: self.t,
            step: self.steps,
            body: self.ctl_body(),
            cfg: &self.cfg,
            safety: &self.safety,
            world: &self.world,
            method: &*self.method,
            perception: &self.perception,
            robots: &self.robots,
            manual: self.manual_pending.then_some(&self.manual[..]),
            navigator: self.navigator.as_ref(),
            claims: &claims,
            intents: &intents.list,
            intent_grid: &intents.grid,
        };
        self.squads
            .par_iter_mut()
            .with_min_len(4)
            .map(|sq| {
                sq.lead = None;
                let leader = sq.leader?;
                lead(&cx, sq, leader)
            })
            .collect_into_vec(&mut effects);
        for (s, e) in effects.drain(..).enumerate() {
            if let (Some(e), Some(leader)) = (e, self.squads[s].leader) {
                self.log_lead(s, leader, &e);
            }
        }
        self.decide_scratch.effects = effects;
        self.decide_scratch.claims = claims;
        self.decide_scratch.intents = intents;
    }

    /// Where every squad is bound as the step begins, into `intents` (by
    /// squad: a squad without a leader has radius 0, and is heard by no
    /// one), and the grid of its leaders' positions, when there are two
    /// squads or more (two may meet head on, three make a roundabout).
    fn gather_intents(
        &self,
        Intents {
            list: intents,
            from,
            grid,
        }: &mut Intents,
    ) {
        intents.clear();
        if self.squads.len() < 2 {
            return;
        }
        let body = self.cfg.robot.radius;
        intents.extend(self.squads.iter().map(|sq| {
            let to = sq.target_now.pose.pos;
            let Some(l) = sq.leader else {
                return Intent {
                    squad: sq.id,
                    from: to,
                    to,
                    radius: 0.0,
                };
            };
            let f = &sq.formations[sq.active.formation];
            let reach = f.reach();
            Intent {
                squad: sq.id,
                from: self.robots[l.index()].state.pose.pos,
                to,
                radius: reach * sq.active.scale + body,
            }
        }));
        from.clear();
        from.extend(intents.iter().map(|i| i.from));
        grid.rebuild(from, roundabout::HEARING_M);
    }

    /// A leader's events in the log, and the tallies: its crossing events,
    /// and its formation switch (from `left`), if any.
    fn log_lead(&mut self, s: usize, leader: RobotId, effects: &LeadEffects) {
        let sid = self.squads[s].id;
        if effects.unreachable {
            let detail = "no route on the map reaches the target".to_string();
            self.event(sid, Some(leader), EventKind::Unreachable, detail);
        }
        for e in &effects.events {
            if matches!(e, CrossingEvent::Started { .. }) {
                self.crossings += 1;
            }
            let (kind, detail) = crossing_event(e, &self.squads[s]);
            self.event(sid, Some(leader), kind, detail);
        }
        if effects.reassign {
            self.reassign(s, ", at the heading that fits");
        }
        if let Some(left) = effects.left {
            let sq = &self.squads[s];
            let detail = format!(
                "{} -> {}",
                sq.formations[left].name, sq.formations[sq.active.formation].name
            );
            self.switches += 1;
            self.event(sid, Some(leader), EventKind::FormationSwitched, detail);
        }
    }
}

/// What the leader of squad `s` at `at` hears of the other leaders,
/// within the radio's range (`[noise] comm_range`, if set): where the
/// squads near it are bound, into `intents`, and the gaps they are
/// crossing, into `claims`.
fn hear_leaders(
    cx: &Context,
    s: usize,
    at: Vec2,
    (intents, claims): (&mut Vec<Intent>, &mut Vec<Claim>),
) {
    let range = cx.cfg.noise.comm_range_m.unwrap_or(f64::INFINITY);
    claims.clear();
    claims.extend(cx.claims.iter().filter(|c| c.gap.mid.distance(at) <= range));
    intents.clear();
    let Some(own) = cx.intents.get(s) else {
        return;
    };
    let hearing = roundabout::HEARING_M.min(range);
    (cx.intent_grid).gather_near(own.from, hearing, s, intents, *own, |k, _| cx.intents[k]);
    intents.retain(|o| o.radius > 0.0);
}

/// Squad `sq`'s `leader` senses as it plans, into the thread's buffers
/// (its scan, 2 KB, and its lists never leave the cache), decides, and
/// its decision takes effect in the squad.
fn lead(cx: &Context, sq: &mut Squad, leader: RobotId) -> Option<LeadEffects> {
    let i = leader.index();
    let state = &cx.robots[i].state;
    sense::with_senses(|senses| {
        sense::scan(cx.cfg, cx.world, i, state.pose, cx.step, &mut senses.scan);
        cx.perception
            .sense_round(cx.world, &cx.cfg.robot, i, senses);
        sq.lead_ids.clear();
        (sq.lead_ids).extend(senses.neighbours.iter().map(|nb| nb.id.0));
        let meeting = match cx.cfg.safety.robots {
            AmongRobots::Reciprocal(r) if cx.cfg.safety.enabled => {
                cx.perception.heard(sq.id.index(), &r, &mut senses.heard);
                let own = cx.perception.discs[sq.id.index()];
                Some(Meeting {
                    own,
                    others: &senses.heard,
                })
            }
            _ => None,
        };
        let heard = (&mut senses.intents, &mut senses.claims);
        hear_leaders(cx, sq.id.index(), state.pose.pos, heard);
        let readings = cx.perception.readings(i, state, senses);
        let unreachable = cx
            .navigator
            .is_some_and(|nav| navigate(cx, nav, sq, &readings));
        let view = LeaderView {
            t: cx.t,
            body: Body {
                id: leader,
                squad: cx.robots[i].squad,
                ..cx.body
            },
            readings,
            target: TargetState {
                pose: cx.perception.believed(i, sq.target_now.pose),
                ..sq.target_now
            },
            route: sq.route.route.as_ref().map(|r| RouteAhead {
                points: &r.points,
                lookahead_m: cx.cfg.navigation.lookahead_m,
            }),
            map: cx.navigator.and_then(|n| n.map_of(&sq.route)),
            reports: &sq.reports,
            meeting,
            claims: &senses.claims,
            intents: &senses.intents,
            plan: FormationPlan {
                table: &sq.formations,
                cruise: sq.cruise,
                crossing: sq.crossing,
                passage: &sq.passage,
                scale: sq.scale,
                rotation: sq.rotation,
            },
        };
        let mut d = cx.method.lead(&mut sq.memory, &view);
        let manual = cx.manual.and_then(|m| m[i]);
        d.cmd = manual_command(manual, d.cmd, &view.readings, cx.cfg, cx.safety);
        if cx.navigator.is_some() {
            // A gap refused on the spot is kept off the route.
            for e in &d.events {
                if let CrossingEvent::Refused { mid, width, .. } = e {
                    sq.route.block(*mid, *width);
                }
            }
        }
        // The leader tells its followers where it believes itself.
        let told = cx.perception.believed(i, state.pose);
        let effects = take_effect(sq, leader, &mut d, (state.pose, told), cx.t);
        match (effects, unreachable) {
            (e, false) => e,
            (e, true) => Some(LeadEffects {
                unreachable: true,
                ..e.unwrap_or_default()
            }),
        }
    })
}

/// Squad `sq`'s route kept by its leader reading `readings` (`nav`):
/// the lost robots it senses kept off it; whether the target was just
/// found unreachable.
fn navigate(cx: &Context, nav: &Navigator, sq: &mut Squad, readings: &Readings) -> bool {
    // A lost robot it senses is kept off its route from now on.
    for nb in readings.neighbours.iter().filter(|nb| !nb.active) {
        sq.route
            .keep_off(nb.pos, nav.min_clearance_m + cx.cfg.robot.radius);
    }
    let f = &sq.formations[sq.cruise];
    let want = f.half_width() * sq.scale + nav.min_clearance_m;
    nav.keep(cx.cfg, sq, readings.pose, readings.scan, cx.t, want)
}

/// A leader's decision `d` takes effect in its squad `sq`, at time `t`:
/// the formation it commands, the gap, the broadcast, and the command and
/// trace row the control phase gives the leader (`pose`: where it is,
/// and where it believes itself).
fn take_effect(
    sq: &mut Squad,
    leader: RobotId,
    d: &mut LeaderDecision,
    (pose, told): (Pose, Pose),
    t: f64,
) -> Option<LeadEffects> {
    let left = (d.formation.formation != sq.active.formation).then_some(sq.active.formation);
    if left.is_some() {
        sq.last_change_t = t;
    }
    if sq.broadcast.is_none_or(|m| m.trail != d.trail) {
        sq.trail_since = t;
    }
    sq.active = d.formation;
    sq.gap = d.gap;
    sq.claim = d.claim;
    sq.broadcast = Some(LeaderMsg {
        from: leader,
        leader: told,
        // Its covariance goes in as it goes out (`communicate`).
        leader_cov: [[0.0; 2]; 2],
        leader_cmd: d.cmd,
        formation: sq.active.formation,
        scale: sq.active.scale,
        rotation: sq.active.rotation,
        t,
        trail: d.trail,
    });
    let row = RobotSample::leader(t, leader, sq, pose, d);
    sq.lead = Some((d.cmd, row));
    (left.is_some() || !d.events.is_empty() || d.reassign).then(|| LeadEffects {
        events: std::mem::take(&mut d.events),
        left,
        unreachable: false,
        reassign: d.reassign,
    })
}

/// A crossing event of squad `sq` as the log says it: a crossing in the
/// travel formation as scheduled says `line false`, in the crossing
/// formation at its own spacing `line true`, in anything else (a
/// formation of the passage list, the travel formation shrunk) its name
/// and scale.
fn crossing_event(e: &CrossingEvent, sq: &Squad) -> (EventKind, String) {
    match e {
        CrossingEvent::Started {
            width,
            mid,
            formation,
            lane,
        } => {
            let held = match formation {
                None => "line false".to_string(),
                Some(c) if c.formation == sq.crossing && c.scale == 1.0 => "line true".to_string(),
                Some(c) => format!(
                    "in {} at scale {:.2}",
                    sq.formations[c.formation].name, c.scale
                ),
            };
            (
                EventKind::CrossingStarted,
                format!(
                    "gap {width:.3} m at ({:.3}, {:.3}), {held}{}",
                    mid.x,
                    mid.y,
                    if *lane {
                        ", in the lane on the right"
                    } else {
                        ""
                    }
                ),
            )
        }
        CrossingEvent::Ended { left_behind: 0 } => (EventKind::CrossingEnded, String::new()),
        CrossingEvent::Ended { left_behind: n } => (
            EventKind::CrossingEnded,
            format!(
                "{n} follower{} not through after {:.0} s",
                if *n == 1 { "" } else { "s" },
                crate::avoidance::crossing::STRAGGLER_WAIT_S
            ),
        ),
        CrossingEvent::Refused {
            width,
            mid,
            back_off,
        } => (
            EventKind::GapRefused,
            format!(
                "gap {width:.3} m at ({:.3}, {:.3}) too narrow{}",
                mid.x,
                mid.y,
                if *back_off { ", backing off" } else { "" }
            ),
        ),
        CrossingEvent::Detour { bearing } => (
            EventKind::Detour,
            format!("bearing {:.1} deg", bearing.to_degrees()),
        ),
        CrossingEvent::Recovering => (
            EventKind::Recovering,
            format!(
                "no headway for {:.0} s ({:.0} s waiting for its followers): following its route alone for {:.0} s",
                crate::navigation::recovery::STUCK_S,
                crate::navigation::recovery::WAIT_S,
                crate::navigation::recovery::FOLLOW_S
            ),
        ),
        CrossingEvent::GaveWay { mid, to } => (
            EventKind::GaveWay,
            format!(
                "gap at ({:.3}, {:.3}) of one lane, squad {} crossing it the other way",
                mid.x, mid.y, to.0
            ),
        ),
    }
}
