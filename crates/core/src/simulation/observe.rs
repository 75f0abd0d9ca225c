//! Observe: what each robot would sense if its decision began now, for a
//! caller outside the loop (a learning environment, a tool): its pose
//! estimate and last command, a range scan, the obstacle surfaces and
//! robots round it, the last broadcast of its leader, its squad's target,
//! and what its last decision left (slot point, posture error).
//!
//! It reads what the next step's sense phase will read, from the same
//! state, so observing between steps changes no trace (a test hashes
//! one both ways).

use crate::controller::LeaderMsg;
use crate::geometry::Vec2;
use crate::robot::{Command, Pose, RobotId, SquadId};
use crate::sensing::{Beam, Neighbour, RangeSensor};
use crate::target::TargetState;
use crate::tracking::PostureError;
use crate::world::SurfacePoint;

use super::sense;
use super::state::Role;
use super::Simulation;

/// What one robot senses now. Positions are where it believes them (its
/// frame, with `[localization]`); the scan is relative to its body.
#[derive(Clone, Debug)]
pub struct Observation {
    pub id: RobotId,
    pub squad: SquadId,
    pub role: Role,
    /// Its pose estimate (the truth when it does not localize).
    pub pose: Pose,
    /// The command it carried out last step.
    pub prev_cmd: Command,
    /// The observer's range scan from its true pose, under the scenario's
    /// sensor noise (empty without a sensor).
    pub scan: Vec<Beam>,
    /// Nearest obstacle surface points within the proximity range.
    pub near: Vec<SurfacePoint>,
    /// Robots within the neighbour range, nearest first.
    pub neighbours: Vec<Neighbour>,
    /// A follower's last broadcast heard; a leader's own broadcast.
    pub msg: Option<LeaderMsg>,
    /// Its squad's target, where it believes it.
    pub target: TargetState,
    /// Its last decision's commanded slot point (followers that have
    /// heard their leader), where it believes it.
    pub goal: Option<Vec2>,
    /// Its last decision's posture error (eqs 4-6).
    pub error: PostureError,
}

impl Default for Observation {
    fn default() -> Self {
        Observation {
            id: RobotId(0),
            squad: SquadId(0),
            role: Role::Lost,
            pose: Pose::default(),
            prev_cmd: Command::STOP,
            scan: Vec::new(),
            near: Vec::new(),
            neighbours: Vec::new(),
            msg: None,
            target: TargetState {
                pose: Pose::default(),
                v: 0.0,
                omega: 0.0,
            },
            goal: None,
            error: PostureError::default(),
        }
    }
}

impl Simulation {
    /// Every robot's [`Observation`] now, into `out` (one an id, buffers
    /// reused), scanning with `sensor` (the robots' own, or an observer's
    /// fan; `None` for no scan).
    pub fn observe(&mut self, sensor: Option<&RangeSensor>, out: &mut Vec<Observation>) {
        // The perception the next step will begin from (the same again
        // then: it is a function of the state and the step). Its grid
        // indexes the positions as they are, which nothing moves before
        // the next step's sense phase: that one need not rebuild it
        // (`set_pose` marks it stale again).
        self.sense();
        self.perception.grid_fresh = true;
        let n = self.robots.len();
        out.resize_with(n, Observation::default);
        let rows = self.samples.len() == n;
        for (i, o) in out.iter_mut().enumerate() {
            let r = &self.robots[i];
            let sq = &self.squads[r.squad.index()];
            o.id = RobotId(i as u32);
            o.squad = r.squad;
            o.role = r.role;
            let mut senses = sense::Senses::default();
            std::mem::swap(&mut senses.scan, &mut o.scan);
            std::mem::swap(&mut senses.near, &mut o.near);
            std::mem::swap(&mut senses.neighbours, &mut o.neighbours);
            let p = &self.perception;
            p.sense_round(&self.world, &self.cfg.robot, i, &mut senses);
            match sensor {
                Some(s) => {
                    let (cfg, world) = (&self.cfg, &self.world);
                    sense::scan_with(s, cfg, world, i, r.state.pose, self.steps, &mut senses.scan)
                }
                None => senses.scan.clear(),
            }
            let readings = p.readings(i, &r.state, &senses);
            o.pose = readings.pose;
            o.prev_cmd = readings.prev_cmd;
            let at = o.pose.pos;
            (senses.neighbours).sort_by(|a, b| a.pos.distance(at).total_cmp(&b.pos.distance(at)));
            o.msg = match r.role {
                Role::Leader => sq.broadcast,
                _ => self.minds[i].inbox,
            };
            o.target = TargetState {
                pose: p.believed(i, sq.target_now.pose),
                ..sq.target_now
            };
            let row = rows.then(|| &self.samples[i]);
            o.goal = row
                .and_then(|s| s.goal)
                .map(|g| p.believed(i, Pose::new(g.x, g.y, 0.0)).pos);
            o.error = row.map_or_else(PostureError::default, |s| s.error);
            o.scan = senses.scan;
            o.near = senses.near;
            o.neighbours = senses.neighbours;
        }
    }
}
