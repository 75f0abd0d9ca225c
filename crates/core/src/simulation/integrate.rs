//! Integrate: every robot moves along the exact arc of its command (eqs
//! 1-3), within its physical limits whatever was asked; the targets move
//! on along their paths.

use rayon::prelude::*;

use crate::robot::{integrate, Command, Pose, State};

use super::Simulation;

/// What the integrate phase leaves for the measure phase, kept from step
/// to step.
#[derive(Clone, Default)]
pub(super) struct Motion {
    /// Each robot's (effort, state finite) this step.
    pub(super) moved: Vec<(f64, bool)>,
    /// Whether every robot's state was finite after the last integrate.
    pub(super) all_sane: bool,
}

impl Simulation {
    /// The integrate phase: robots in parallel (each its own path length
    /// and new position, for the measure phase), the effort summed in
    /// order. A robot whose state turned non-finite is put back where it
    /// was (at the origin if that was not finite either), stopped, and
    /// noted for the quarantine.
    pub(super) fn integrate(&mut self) {
        let dt = self.cfg.dt;
        let limits = self.cfg.robot.limits;
        let mut moved = std::mem::take(&mut self.motion.moved);
        let positions = &mut self.perception.positions;
        positions.resize(self.robots.len(), crate::geometry::Vec2::ZERO);
        self.robots
            .par_iter_mut()
            .zip(self.drift.par_iter())
            .zip(self.metrics.path_length.par_iter_mut())
            .zip(positions.par_iter_mut())
            .with_min_len(256)
            .map(|(((r, drift), path), at)| {
                if r.role == super::state::Role::Lost {
                    r.state.cmd = drift.unwrap_or(Command::STOP);
                    if drift.is_none() {
                        let sane = r.is_sane();
                        if !sane {
                            r.state.pose = Pose::default();
                        }
                        *at = r.state.pose.pos;
                        return (0.0, sane);
                    }
                }
                let cmd = limits.saturate(r.state.cmd);
                let before = r.state.pose;
                r.state.pose = integrate(r.state.pose, cmd, dt);
                r.state.cmd = cmd;
                *path += r.state.pose.pos.distance(before.pos);
                let sane = r.is_sane();
                if !sane {
                    // Stopped where it last was sane, for the quarantine.
                    r.state = State {
                        pose: Some(before).filter(Pose::is_finite).unwrap_or_default(),
                        cmd: Command::STOP,
                    };
                }
                *at = r.state.pose.pos;
                ((cmd.v * cmd.v + cmd.omega * cmd.omega) * dt, sane)
            })
            .collect_into_vec(&mut moved);
        self.motion.all_sane = true;
        for &(e, ok) in &moved {
            self.metrics.control_effort += e;
            self.motion.all_sane &= ok;
        }
        self.motion.moved = moved;
    }

    /// Each squad's target moves on (squads in parallel); `targets` keeps
    /// where they were as the step began.
    pub(super) fn advance_targets(&mut self) {
        let dt = self.cfg.dt;
        self.squads
            .par_iter_mut()
            .with_min_len(64)
            .map(|sq| {
                let was = sq.target_now;
                sq.target.advance(dt);
                sq.target_now = sq.target.state();
                was
            })
            .collect_into_vec(&mut self.targets);
    }
}
