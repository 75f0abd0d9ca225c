//! Faults: robots fail at their times or at random, and one whose state
//! turned non-finite is quarantined; a failed robot is `lost` (an obstacle
//! to the others) and its squad reacts (a new leader after the timeout,
//! see `elect`, or its slots reassigned).

use crate::config::{Fault, FaultKind, FaultWho, LossPolicy};
use crate::events::EventKind;
use crate::rng::Rng;
use crate::robot::{Command, RobotId};

use super::state::Role;
use super::Simulation;

impl Simulation {
    /// The faults phase: every fault due this step strikes, in the order
    /// the scenario lists them (a random one robot by robot, each robot
    /// its own random stream).
    pub(super) fn apply_faults(&mut self) {
        let dt = self.cfg.dt;
        for k in 0..self.cfg.faults.len() {
            match self.cfg.faults[k] {
                Fault::At { t, who, kind } if t <= self.t + 1e-9 && t > self.t - dt + 1e-9 => {
                    let victim = match who {
                        FaultWho::Robot(r) => Some(r),
                        FaultWho::Leader(s) => self.squads.get(s.index()).and_then(|q| q.leader),
                    };
                    if let Some(r) = victim {
                        self.bare_rows();
                        self.lose(r, kind);
                    }
                }
                Fault::Rate { per_s, start, kind } if self.t >= start => {
                    self.random_faults(per_s * dt, kind);
                }
                _ => {}
            }
        }
    }

    /// Each living robot fails with probability `p` this step.
    fn random_faults(&mut self, p: f64, kind: FaultKind) {
        for i in 0..self.robots.len() {
            if self.robots[i].role == Role::Lost {
                continue;
            }
            let mut rng = Rng::stream(self.cfg.seed ^ 0xFA17, (i as u64) << 32 | self.steps);
            if rng.unit() < p {
                self.bare_rows();
                self.lose(RobotId(i as u32), kind);
            }
        }
    }

    /// Robot `r` fails: it becomes `lost` (an obstacle to the others), and
    /// its squad reacts.
    pub(super) fn lose(&mut self, r: RobotId, kind: FaultKind) {
        let Some(robot) = self.robots.get_mut(r.index()) else {
            return;
        };
        if robot.role == Role::Lost {
            return;
        }
        let was = robot.role;
        robot.role = Role::Lost;
        // A lost robot takes no command, nor the one it was given.
        self.manual[r.index()] = None;
        self.drift[r.index()] = match kind {
            FaultKind::Drift { v, omega } => Some(Command::new(v, omega)),
            _ => None,
        };
        let s = robot.squad.index();
        let sid = robot.squad;
        let what = match kind {
            FaultKind::Stop => "stopped".to_string(),
            FaultKind::Die => "died".to_string(),
            FaultKind::Drift { v, omega } => format!("drifting at {v} m/s, {omega} rad/s"),
        };
        let detail = format!("{} {what}", was.name());
        self.event(sid, Some(r), EventKind::RobotLost, detail);
        if was == Role::Leader {
            let sq = &mut self.squads[s];
            sq.leader = None;
            sq.broadcast = None;
            sq.leader_lost_at = Some(self.t);
            let detail = format!("a new leader within {} s", self.cfg.leader_timeout_s);
            self.event(sid, Some(r), EventKind::LeaderLost, detail);
        } else if self.cfg.on_loss == LossPolicy::Shrink {
            self.reassign(s, "");
        }
    }

    /// A robot whose state turned non-finite is stopped where it last was
    /// sane and taken out of action (`lost`), and the trace says so: it
    /// must not poison its neighbours' readings. Integrate has put each
    /// back where it was.
    pub(super) fn quarantine(&mut self) {
        if self.motion.all_sane {
            return;
        }
        let bad: Vec<usize> = (self.motion.moved.iter().enumerate())
            .filter_map(|(i, &(_, sane))| (!sane).then_some(i))
            .collect();
        for i in bad {
            self.drift[i] = None;
            let sq = self.robots[i].squad;
            let id = RobotId(i as u32);
            let detail = "state turned non-finite; stopped and taken out".into();
            self.event(sq, Some(id), EventKind::Quarantined, detail);
            self.lose(id, FaultKind::Stop);
        }
    }
}
