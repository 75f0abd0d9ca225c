//! Commands from outside: a front end (the Python package, a test) drives
//! a robot for one step instead of its controller. The robot's limits
//! always apply, and unless turned off the safety layer too.

use crate::avoidance::safety::{self, SafetyParams, Situation};
use crate::config::SimConfig;
use crate::controller::Readings;
use crate::robot::{Command, RobotId};

use super::state::Role;
use super::Simulation;

/// A command given from outside the controller, for one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Manual {
    pub cmd: Command,
    /// Whether it still goes through the safety layer.
    pub safety: bool,
}

/// Why [`Simulation::command`] refused a command.
#[derive(Clone, Debug, PartialEq)]
pub enum CommandError {
    /// No robot has this id; the second field is the highest id.
    NoRobot(u32, usize),
    /// The robot is out of action.
    Lost(u32),
    NotFinite {
        id: u32,
        what: &'static str,
        value: f64,
    },
}

impl std::fmt::Display for CommandError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CommandError::NoRobot(id, last) => {
                write!(f, "no robot {id} (ids run from 0 to {last})")
            }
            CommandError::Lost(id) => write!(f, "robot {id} is lost and takes no commands"),
            CommandError::NotFinite { id, what, value } => {
                write!(f, "robot {id}: {what} = {value} is not a finite number")
            }
        }
    }
}

impl std::error::Error for CommandError {}

/// The command a robot carries out: its controller's `cmd`, unless one
/// was set from outside (`manual`), which then goes through the robot's
/// limits and (unless turned off) the safety layer.
pub(super) fn manual_command(
    manual: Option<Manual>,
    cmd: Command,
    r: &Readings,
    cfg: &SimConfig,
    params: &SafetyParams,
) -> Command {
    let Some(m) = manual else {
        return cmd;
    };
    let limits = cfg.robot.limits;
    let asked = limits.clamp(m.cmd, r.prev_cmd, cfg.dt);
    if !m.safety {
        return asked;
    }
    let at = Situation {
        pose: r.pose,
        radius: cfg.robot.radius,
        prev: r.prev_cmd,
        limits: &limits,
        dt: cfg.dt,
        near: r.near,
        neighbours: r.neighbours,
    };
    safety::filter(&params.believed(r.pose_sd_m), &at, asked).cmd
}

impl Simulation {
    /// Drives robot `id` with `cmd` for the next step instead of its
    /// controller (which still runs, so its memory stays current). The
    /// robot's speed and turn limits always apply; with `safety` the
    /// command also goes through the safety layer, as the controller's
    /// would. A robot that is lost by the time the step runs ignores it.
    pub fn command(&mut self, id: RobotId, cmd: Command, safety: bool) -> Result<(), CommandError> {
        self.command_all(&[(id, cmd)], safety).map_err(|(_, e)| e)
    }

    /// [`Simulation::command`] for several robots at once, all or none:
    /// every command is checked first, and the first refused (its index
    /// in `commands`, and why) leaves every robot as it was.
    pub fn command_all(
        &mut self,
        commands: &[(RobotId, Command)],
        safety: bool,
    ) -> Result<(), (usize, CommandError)> {
        for (k, &(id, cmd)) in commands.iter().enumerate() {
            self.check_command(id, cmd).map_err(|e| (k, e))?;
        }
        for &(id, cmd) in commands {
            self.manual[id.index()] = Some(Manual { cmd, safety });
            self.manual_pending = true;
        }
        Ok(())
    }

    fn check_command(&self, id: RobotId, cmd: Command) -> Result<(), CommandError> {
        let Some(r) = self.robots.get(id.index()) else {
            return Err(CommandError::NoRobot(
                id.0,
                self.robots.len().saturating_sub(1),
            ));
        };
        for (what, value) in [("v", cmd.v), ("omega", cmd.omega)] {
            if !value.is_finite() {
                return Err(CommandError::NotFinite {
                    id: id.0,
                    what,
                    value,
                });
            }
        }
        if r.role == Role::Lost {
            return Err(CommandError::Lost(id.0));
        }
        Ok(())
    }
}
