//! What a run is judged by: catch, collisions, clearance, formation error,
//! path length and control effort, gathered as the run goes.

use std::collections::HashSet;

/// Running totals.
#[derive(Clone, Debug)]
pub struct Metrics {
    /// Smallest gap between a robot's disc and an obstacle, m.
    pub min_obstacle_clearance: f64,
    /// Smallest distance between two robots' centres, m.
    pub min_separation: f64,
    /// Contacts begun (robot-robot and robot-obstacle).
    pub collisions: u64,
    pub(crate) touching: HashSet<(u32, u32)>,
    /// Which robots touch an obstacle now: a flag a robot, so that the
    /// step asks no hash set about the robots that touch nothing.
    pub(crate) on_obstacle: Vec<bool>,
    pub(crate) formation_sq: f64,
    pub(crate) formation_n: u64,
    pub(crate) settled_sq: f64,
    pub(crate) settled_n: u64,
    /// Largest RMS slot error at any step after settling, m.
    pub max_settled_rms: f64,
    /// Per robot, m.
    pub path_length: Vec<f64>,
    /// Σ over robots of ∫ (v² + ω²) dt.
    pub control_effort: f64,
}

impl Metrics {
    pub fn new(robots: usize) -> Metrics {
        Metrics {
            min_obstacle_clearance: f64::INFINITY,
            min_separation: f64::INFINITY,
            collisions: 0,
            touching: HashSet::new(),
            on_obstacle: vec![false; robots],
            formation_sq: 0.0,
            formation_n: 0,
            settled_sq: 0.0,
            settled_n: 0,
            max_settled_rms: 0.0,
            path_length: vec![0.0; robots],
            control_effort: 0.0,
        }
    }

    /// Records one squad's RMS slot error at one step.
    pub(crate) fn formation_sample(&mut self, rms: f64, settled: bool) {
        self.formation_sq += rms * rms;
        self.formation_n += 1;
        if settled {
            self.settled_sq += rms * rms;
            self.settled_n += 1;
            self.max_settled_rms = self.max_settled_rms.max(rms);
        }
    }

    /// Forgets robot-robot contacts that have ended (pairs not seen
    /// touching this step are checked against `positions`).
    pub(crate) fn release_contacts(&mut self, positions: &[crate::geometry::Vec2], radius: f64) {
        self.touching
            .retain(|&(i, k)| positions[i as usize].distance(positions[k as usize]) < 2.0 * radius);
    }

    /// Records whether pair `key` touches now; true when a contact begins.
    /// Whether robot `i` touching an obstacle now (or not) is a new
    /// collision, counted.
    pub(crate) fn obstacle_contact(&mut self, i: usize, touching: bool) -> bool {
        if i >= self.on_obstacle.len() {
            self.on_obstacle.resize(i + 1, false);
        }
        let was = std::mem::replace(&mut self.on_obstacle[i], touching);
        let new = touching && !was;
        if new {
            self.collisions += 1;
        }
        new
    }

    pub(crate) fn contact(&mut self, key: (u32, u32), touching: bool) -> bool {
        if touching {
            let new = self.touching.insert(key);
            if new {
                self.collisions += 1;
            }
            new
        } else {
            self.touching.remove(&key);
            false
        }
    }

    /// RMS over the run of the squads' RMS slot errors, m.
    pub fn formation_rms(&self) -> f64 {
        rms(self.formation_sq, self.formation_n)
    }

    /// The same, leaving out the settling time after the start and after
    /// each formation change, m.
    pub fn formation_rms_settled(&self) -> f64 {
        rms(self.settled_sq, self.settled_n)
    }
}

fn rms(sq: f64, n: u64) -> f64 {
    if n == 0 {
        0.0
    } else {
        (sq / n as f64).sqrt()
    }
}

/// The outcome of a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    /// Whether every squad caught its target.
    pub caught: bool,
    /// When the last squad caught its target, s.
    pub catch_time: Option<f64>,
    /// Per squad, s.
    pub squad_catch_times: Vec<Option<f64>>,
    pub collisions: u64,
    pub min_obstacle_clearance: f64,
    pub min_separation: f64,
    pub formation_rms: f64,
    pub formation_rms_settled: f64,
    pub max_settled_rms: f64,
    pub path_length_total: f64,
    pub path_length: Vec<f64>,
    pub control_effort: f64,
    pub steps: u64,
    pub sim_time: f64,
    pub crossings: u64,
    pub formation_switches: u64,
    /// Whether a squad stalled (made no progress toward its target for
    /// the stall window) and never caught it.
    pub stalled: bool,
    /// Squads that stalled at some time, caught or not.
    pub stall_events: u64,
    /// Whether some squad never caught a target that no route on its map
    /// reached (`[navigation] map = "known"`: an `unreachable` event).
    pub unreachable: bool,
    /// How well the robots knew where they were (`[localization]` other
    /// than the truth).
    pub localization: Option<LocalizationSummary>,
}

/// The robots' estimates against the truth, over every step and every
/// robot in action.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LocalizationSummary {
    /// Root mean square of the position error, m.
    pub rms_position_error_m: f64,
    /// The largest position error, m.
    pub max_position_error_m: f64,
    /// Mean normalised estimation error squared (3 for a consistent
    /// filter).
    pub mean_nees: f64,
    /// Share of samples whose x and y errors are both within 3 standard
    /// deviations.
    pub within_3_sigma: f64,
    pub samples: u64,
}
