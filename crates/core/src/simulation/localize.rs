//! Localize: each robot's estimate of its own pose (`[localization]`,
//! issue #18), moved on by what its wheel encoders read of the step just
//! made and, with the filter, updated by what it measures now: the
//! beacons within its sensor's range, its squad's leader within its
//! neighbour range (against the leader's estimate as the step began),
//! and an absolute fix every `fix_interval`. Robots in parallel, each
//! its own random stream, so the estimates are the same whatever the
//! thread count.

use rayon::prelude::*;

use crate::geometry::Vec2;
use crate::localization::{Estimate, LocalizationKind, LocalizationParams, Localizer, Measurement};
use crate::metrics::LocalizationSummary;
use crate::rng::Rng;
use crate::robot::Pose;

use super::state::Role;
use super::Simulation;

/// A squad's leader as its followers measure it: its estimate as the
/// step began, and where it truly is.
#[derive(Clone, Copy)]
pub(super) struct Anchor {
    estimate: Estimate,
    truth: Vec2,
}

impl Simulation {
    pub(super) fn localize(&mut self) {
        let p = &self.cfg.localization;
        if p.kind == LocalizationKind::Truth {
            return;
        }
        let (seed, step) = (self.cfg.seed, self.steps);
        while self.localizers.len() < self.robots.len() {
            let i = self.localizers.len();
            let mut g = Rng::stream(seed ^ 0x10CA_1157, i as u64);
            let truth = self.robots[i].state.pose;
            self.localizers.push(Localizer::new(p, truth, &mut g));
        }
        let anchors = &mut self.anchors;
        anchors.clear();
        anchors.extend(self.squads.iter().map(|sq| {
            let l = sq.leader?.index();
            (self.robots[l].role == Role::Leader).then(|| Anchor {
                estimate: self.localizers[l].estimate,
                truth: self.robots[l].state.pose.pos,
            })
        }));
        let ekf = p.kind == LocalizationKind::Ekf;
        let fix_every = (p.fix_interval_s / self.cfg.dt).round().max(1.0) as u64;
        let fix_now = ekf && p.fix_interval_s > 0.0 && step % fix_every == 0;
        let scan_every = (1.0 / (p.measure_rate_hz * self.cfg.dt)).round().max(1.0) as u64;
        let scan_now = step % scan_every == 0;
        let (sensor_range, neighbour_range) = (
            self.cfg.robot.sensor.max_range,
            self.cfg.robot.neighbour_range_m,
        );
        let anchors = &self.anchors;
        let step_m = self.cfg.robot.limits.v_max * self.cfg.dt;
        let model = p.filter_encoders(step_m, p.horizon_steps(self.cfg.dt));
        self.localizers
            .par_iter_mut()
            .zip(self.robots.par_iter())
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, (loc, r))| {
                if r.role == Role::Lost {
                    return;
                }
                let truth = r.state.pose;
                let mut g = Rng::stream(seed ^ 0x10CA, (i as u64) << 32 | step);
                loc.predict(p, &model, (truth, r.state.cmd.v), &mut g);
                if !ekf {
                    return;
                }
                let anchor = anchors.get(r.squad.0 as usize).copied().flatten();
                let anchor = anchor.filter(|_| r.role == Role::Follower);
                let ranges = (sensor_range, neighbour_range);
                measure(p, loc, truth, anchor, ranges, (scan_now, fix_now), &mut g);
            });
        let tally = &mut self.loc_tally;
        for (loc, r) in self.localizers.iter().zip(&self.robots) {
            if r.role != Role::Lost {
                tally.add(&loc.estimate, r.state.pose);
            }
        }
    }
}

/// What robot at `truth` measures this step, fused into `loc`: if its
/// scanner reads now, the beacons within `sensor` m and its leader
/// (`anchor`) within `neighbour` m; a fix if one is due.
fn measure(
    p: &LocalizationParams,
    loc: &mut Localizer,
    truth: Pose,
    anchor: Option<Anchor>,
    (sensor, neighbour): (f64, f64),
    (scan_now, fix_now): (bool, bool),
    g: &mut Rng,
) {
    let beacons = if scan_now { &p.beacons[..] } else { &[] };
    for &b in beacons {
        if b.distance(truth.pos) <= sensor {
            let (range, bearing) = Localizer::measure(p, truth, b, g);
            let m = Measurement::RangeBearing {
                at: b,
                cov: [[0.0; 2]; 2],
                range,
                bearing,
                correlated: false,
            };
            loc.update(p, m);
        }
    }
    if let Some(a) = anchor.filter(|_| scan_now) {
        if a.truth.distance(truth.pos) <= neighbour {
            let (range, bearing) = Localizer::measure(p, truth, a.truth, g);
            let m = Measurement::RangeBearing {
                at: a.estimate.pose.pos,
                cov: a.estimate.pos_cov(),
                range,
                bearing,
                correlated: true,
            };
            loc.update(p, m);
        }
    }
    if fix_now {
        let (nx, ny) = g.normal_pair();
        let z = truth.pos + Vec2::new(nx, ny) * p.fix_sigma_m;
        loc.update(p, Measurement::Fix(z));
    }
}

/// The estimates' errors summed over the run.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Tally {
    err2: f64,
    /// The largest squared position error, m².
    max_err: f64,
    nees: f64,
    within: u64,
    samples: u64,
}

impl Tally {
    fn add(&mut self, e: &Estimate, truth: crate::robot::Pose) {
        let d = e.pose.pos - truth.pos;
        let d2 = d.dot(d);
        self.err2 += d2;
        self.max_err = self.max_err.max(d2);
        self.nees += e.nees(truth).min(1e12);
        // |dx| <= 3 sd, squared.
        let within = d.x * d.x <= 9.0 * e.cov[0][0] && d.y * d.y <= 9.0 * e.cov[1][1];
        self.within += u64::from(within);
        self.samples += 1;
    }

    pub(super) fn summary(&self) -> Option<LocalizationSummary> {
        let n = self.samples as f64;
        (self.samples > 0).then(|| LocalizationSummary {
            rms_position_error_m: (self.err2 / n).sqrt(),
            max_position_error_m: self.max_err.sqrt(),
            mean_nees: self.nees / n,
            within_3_sigma: self.within as f64 / n,
            samples: self.samples,
        })
    }
}
