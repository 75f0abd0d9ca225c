//! The learning environments' native half: many worlds stepped at once
//! (rayon, the GIL released), each robot's observation flattened from
//! what it senses ([`Simulation::observe`]), the default reward, and
//! resets. `formica.env` (Python) gives it the PettingZoo, Gymnasium and
//! vector APIs; one path serves all three.

use formica_core::config::SimConfig;
use formica_core::geometry::Vec2;
use formica_core::robot::{Command, Pose, RobotId};
use formica_core::sensing::RangeSensor;
use formica_core::simulation::{Observation, Role, Simulation};
use rayon::prelude::*;

/// The reward's weights (see `formica.env`'s documentation).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Weights {
    /// Per metre the squad's centre comes nearer its target.
    pub progress: f64,
    /// Per metre of slot error, per second.
    pub formation: f64,
    /// Per contact begun.
    pub contact: f64,
    /// Once, when the squad catches its target.
    pub catch: f64,
}

/// How observations are laid out: `rays` scan distances and `neighbours`
/// nearest robots.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Layout {
    pub sensor: RangeSensor,
    pub neighbours: usize,
}

/// What every world of a batch shares: the observation's layout, the
/// reward's weights, whether actions go through the safety layer, and
/// how many steps an action is held for.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Rules {
    pub layout: Layout,
    pub weights: Weights,
    pub safety: bool,
    pub repeat: u32,
}

/// One robot's observation: named fields in this order, each this long.
/// Positions and velocities are in the robot's own frame (x ahead, y to
/// its left) from where it believes itself, except `pose`.
const FIELDS: [(&str, usize); 7] = [
    // leader, follower, lost
    ("role", 3),
    // x, y, cos θ, sin θ of its estimate (the world's frame)
    ("pose", 4),
    // the command it carried out last step, v (m/s), ω (rad/s)
    ("velocity", 2),
    // its squad's target: x, y ahead/left (m), v (m/s), heading relative (rad)
    ("target", 4),
    // whether it has a slot point, and the point ahead/left (m)
    ("slot", 3),
    // its last decision's posture error (eqs 4-6): x_e, y_e, θ_e
    ("posture_error", 3),
    // heard, leader x, y ahead/left, heading relative, v, ω, scale, rotation
    ("leader", 8),
];

/// Each neighbour: present, same squad, x, y ahead/left, vx, vy.
const PER_NEIGHBOUR: usize = 6;

impl Layout {
    /// `(name, start, length)` of every field.
    pub fn fields(&self) -> Vec<(String, usize, usize)> {
        let mut out = Vec::new();
        let mut at = 0;
        let tail = [
            ("scan", self.sensor.rays),
            ("neighbours", PER_NEIGHBOUR * self.neighbours),
        ];
        for (name, len) in FIELDS.iter().copied().chain(tail) {
            out.push((name.to_string(), at, len));
            at += len;
        }
        out
    }

    pub fn dim(&self) -> usize {
        FIELDS.iter().map(|f| f.1).sum::<usize>()
            + self.sensor.rays
            + PER_NEIGHBOUR * self.neighbours
    }

    /// `o` flattened into `out` (`dim()` long).
    fn write(&self, o: &Observation, out: &mut [f32]) {
        let me = o.pose;
        let rel = |p: Vec2| -> [f64; 2] {
            let d = p - me.pos;
            let (s, c) = me.theta.sin_cos();
            [c * d.x + s * d.y, -s * d.x + c * d.y]
        };
        let turn = |v: Vec2| -> [f64; 2] {
            let (s, c) = me.theta.sin_cos();
            [c * v.x + s * v.y, -s * v.x + c * v.y]
        };
        let mut v = Cursor { out, at: 0 };
        let role = match o.role {
            Role::Leader => [1.0, 0.0, 0.0],
            Role::Follower => [0.0, 1.0, 0.0],
            Role::Lost => [0.0, 0.0, 1.0],
        };
        v.put(&role);
        v.put(&[me.pos.x, me.pos.y, me.theta.cos(), me.theta.sin()]);
        v.put(&[o.prev_cmd.v, o.prev_cmd.omega]);
        let t = rel(o.target.pose.pos);
        let heading = formica_core::geometry::wrap_angle(o.target.pose.theta - me.theta);
        v.put(&[t[0], t[1], o.target.v, heading]);
        match o.goal {
            Some(g) => {
                let g = rel(g);
                v.put(&[1.0, g[0], g[1]]);
            }
            None => v.put(&[0.0; 3]),
        }
        v.put(&[o.error.x, o.error.y, o.error.theta]);
        match o.msg {
            Some(m) => {
                let l = rel(m.leader.pos);
                let dth = formica_core::geometry::wrap_angle(m.leader.theta - me.theta);
                let c = m.leader_cmd;
                v.put(&[1.0, l[0], l[1], dth, c.v, c.omega, m.scale, m.rotation]);
            }
            None => v.put(&[0.0; 8]),
        }
        for k in 0..self.sensor.rays {
            // A ray missing (no scan) reads nothing: its whole range.
            let d = o
                .scan
                .get(k)
                .map_or(1.0, |b| b.distance / self.sensor.max_range);
            v.put(&[d]);
        }
        for k in 0..self.neighbours {
            match o.neighbours.get(k) {
                Some(nb) => {
                    let p = rel(nb.pos);
                    let w = turn(nb.vel);
                    let same = f64::from(u8::from(nb.squad == o.squad));
                    v.put(&[1.0, same, p[0], p[1], w[0], w[1]]);
                }
                None => v.put(&[0.0; PER_NEIGHBOUR]),
            }
        }
        debug_assert_eq!(v.at, v.out.len());
    }
}

/// Where [`Layout::write`] has got to in a row.
struct Cursor<'a> {
    out: &'a mut [f32],
    at: usize,
}

impl Cursor<'_> {
    fn put(&mut self, xs: &[f64]) {
        for (o, &x) in self.out[self.at..].iter_mut().zip(xs) {
            *o = x as f32;
        }
        self.at += xs.len();
    }
}

/// The next seed of a world that resets on its own: a step of SplitMix64,
/// within the scenario's range (0 to 2⁶³ − 1).
pub(crate) fn next_seed(seed: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (z ^ (z >> 31)) >> 1
}

/// One world and what its reward remembers from the last step.
pub(crate) struct Episode {
    pub sim: Simulation,
    pub seed: u64,
    obs: Vec<Observation>,
    /// Each squad's centre's distance to its target, m, as the last step
    /// left it, and now.
    dist: Vec<f64>,
    dist_now: Vec<f64>,
    /// The commands of a step (a buffer).
    commands: Vec<(RobotId, Command)>,
    collisions: u64,
    caught: Vec<bool>,
    /// Whether it ended (caught, or out of time) at the last step.
    pub over: bool,
}

/// What one world's step gives back.
#[derive(Clone, Default)]
pub(crate) struct Outcome {
    pub terminated: bool,
    pub truncated: bool,
    /// Whether it was reset instead of stepped (it had ended).
    pub reset: bool,
    /// Why it could not be reset (its scenario refused the next seed).
    pub error: Option<String>,
}

/// Each squad's centre (its robots in action) and its distance to the
/// squad's target, into `out`.
fn distances(sim: &Simulation, out: &mut Vec<f64>) {
    out.clear();
    out.extend(sim.squads().iter().map(|sq| {
        let (mut sum, mut n) = (Vec2::ZERO, 0usize);
        for &m in &sq.members {
            if let Some((p, role)) = sim.robot(m) {
                if role != Role::Lost {
                    sum += p.pos;
                    n += 1;
                }
            }
        }
        match sim.target_state(sq.id) {
            Some(t) if n > 0 => (sum * (1.0 / n as f64)).distance(t.pose.pos),
            _ => 0.0,
        }
    }));
}

impl Episode {
    /// A world of configuration `cfg`, set up afresh.
    pub fn new(cfg: SimConfig) -> Episode {
        let seed = cfg.seed;
        let sim = Simulation::new(cfg);
        let n = sim.squads().len();
        let mut dist = Vec::new();
        distances(&sim, &mut dist);
        Episode {
            sim,
            seed,
            obs: Vec::new(),
            dist,
            dist_now: Vec::new(),
            commands: Vec::new(),
            collisions: 0,
            caught: vec![false; n],
            over: false,
        }
    }

    /// Every robot's observation, into `out` (robots × `dim`).
    pub fn observe(&mut self, layout: &Layout, out: &mut [f32]) {
        self.sim.observe(Some(&layout.sensor), &mut self.obs);
        let d = layout.dim();
        for (o, chunk) in self.obs.iter().zip(out.chunks_exact_mut(d)) {
            layout.write(o, chunk);
        }
    }

    /// Takes `actions` ((v, ω) a robot; NaN leaves it to its controller;
    /// a lost robot's is dropped) for `repeat` steps; writes the reward of
    /// each robot and the observations after.
    pub fn step(
        &mut self,
        actions: &[f64],
        rules: &Rules,
        reward: &mut [f64],
        obs: &mut [f32],
    ) -> Outcome {
        let (w, layout) = (&rules.weights, &rules.layout);
        let mut taken = 0.0;
        for _ in 0..rules.repeat.max(1) {
            if self.sim.done() {
                break;
            }
            // The robots in action now (one may be lost between two steps
            // of a repeated action) with finite values: none is refused.
            let sim = &self.sim;
            self.commands.clear();
            self.commands.extend(
                (actions.chunks_exact(2).enumerate())
                    .map(|(i, a)| (RobotId(i as u32), Command::new(a[0], a[1])))
                    .filter(|(id, c)| {
                        let active = sim.robot(*id).is_some_and(|(_, role)| role != Role::Lost);
                        active && c.v.is_finite() && c.omega.is_finite()
                    }),
            );
            let taken_ok = self.sim.command_all(&self.commands, rules.safety);
            debug_assert!(taken_ok.is_ok(), "{taken_ok:?}");
            self.sim.step();
            taken += self.sim.config().dt;
        }
        self.observe(layout, obs);
        distances(&self.sim, &mut self.dist_now);
        let collisions = self.sim.metrics().collisions;
        let contacts = (collisions - self.collisions) as f64;
        let squads = self.sim.squads();
        for (r, o) in reward.iter_mut().zip(&self.obs) {
            let s = o.squad.index();
            let progress = self.dist[s] - self.dist_now[s];
            let slot_error = match (o.role, o.goal) {
                (Role::Follower, Some(g)) => g.distance(o.pose.pos),
                _ => 0.0,
            };
            let caught = squads[s].caught_at.is_some() && !self.caught[s];
            *r = w.progress * progress - w.formation * slot_error * taken - w.contact * contacts
                + w.catch * f64::from(u8::from(caught));
        }
        std::mem::swap(&mut self.dist, &mut self.dist_now);
        self.collisions = collisions;
        for (c, sq) in self.caught.iter_mut().zip(squads) {
            *c = sq.caught_at.is_some();
        }
        let terminated = self.caught.iter().all(|&c| c);
        let truncated = !terminated && self.sim.done();
        self.over = terminated || truncated;
        Outcome {
            terminated,
            truncated,
            ..Outcome::default()
        }
    }
}

/// Every world's step, in parallel: world `k` reads `actions[k]` and
/// writes `rewards[k]`, `obs[k]`; one that had ended is reset instead
/// (`reset(k)` gives it a fresh episode) when `autoreset`.
pub(crate) fn step_all(
    worlds: &mut [Episode],
    actions: &[f64],
    rules: &Rules,
    rewards: &mut [f64],
    obs: &mut [f32],
    reset: &(dyn Fn(u64) -> Result<Episode, String> + Sync),
) -> Vec<Outcome> {
    let n = worlds.first().map_or(0, |e| e.sim.robot_count());
    let d = rules.layout.dim();
    let mut out = vec![Outcome::default(); worlds.len()];
    worlds
        .par_iter_mut()
        .zip(actions.par_chunks(2 * n.max(1)))
        .zip(rewards.par_chunks_mut(n.max(1)))
        .zip(obs.par_chunks_mut((n * d).max(1)))
        .zip(out.par_iter_mut())
        .for_each(|((((e, a), r), o), res)| {
            if e.over {
                match reset(next_seed(e.seed)) {
                    Ok(fresh) => *e = fresh,
                    Err(why) => res.error = Some(why),
                }
                e.observe(&rules.layout, o);
                r.fill(0.0);
                res.reset = true;
            } else {
                *res = e.step(a, rules, r, o);
            }
        });
    out
}

/// A pose as `(x, y, θ)`.
pub(crate) fn triple(p: Pose) -> [f64; 3] {
    [p.pos.x, p.pos.y, p.theta]
}

#[cfg(test)]
mod tests {
    use super::*;
    use formica_core::robot::SquadId;
    use formica_core::sensing::Neighbour;

    fn layout() -> Layout {
        Layout {
            sensor: RangeSensor {
                rays: 5,
                fov: std::f64::consts::PI,
                max_range: 4.0,
            },
            neighbours: 2,
        }
    }

    fn field(l: &Layout, v: &[f32], name: &str) -> Vec<f32> {
        let (_, at, len) = l.fields().into_iter().find(|f| f.0 == name).unwrap();
        v[at..at + len].to_vec()
    }

    #[test]
    fn the_fields_tile_the_observation() {
        let l = layout();
        let f = l.fields();
        assert_eq!(f[0].1, 0);
        for w in f.windows(2) {
            assert_eq!(w[0].1 + w[0].2, w[1].1, "{w:?}");
        }
        let last = f.last().unwrap();
        assert_eq!(last.1 + last.2, l.dim());
        assert_eq!(l.dim(), 27 + 5 + 6 * 2);
    }

    #[test]
    fn positions_are_in_the_robots_own_frame() {
        let l = layout();
        // Facing +y: a target further along +y is ahead, a neighbour at
        // -x is on its left.
        let mut o = Observation {
            role: Role::Follower,
            pose: Pose::new(1.0, 1.0, std::f64::consts::FRAC_PI_2),
            ..Observation::default()
        };
        o.target.pose = Pose::new(1.0, 4.0, 0.0);
        o.goal = Some(Vec2::new(2.0, 1.0));
        o.neighbours.push(Neighbour {
            id: RobotId(3),
            pos: Vec2::new(0.0, 1.0),
            active: true,
            vel: Vec2::new(0.0, 0.5),
            squad: SquadId(1),
        });
        let mut v = vec![f32::NAN; l.dim()];
        l.write(&o, &mut v);
        assert!(v.iter().all(|x| x.is_finite()));
        assert_eq!(field(&l, &v, "role"), [0.0, 1.0, 0.0]);
        let t = field(&l, &v, "target");
        assert!((t[0] - 3.0).abs() < 1e-6 && t[1].abs() < 1e-6, "{t:?}");
        assert!((t[3] + std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        let s = field(&l, &v, "slot");
        assert!(
            s[0] == 1.0 && s[1].abs() < 1e-6 && (s[2] + 1.0).abs() < 1e-6,
            "{s:?}"
        );
        let nb = field(&l, &v, "neighbours");
        assert_eq!(nb[..2], [1.0, 0.0]); // present, another squad
        assert!(nb[2].abs() < 1e-6 && (nb[3] - 1.0).abs() < 1e-6, "{nb:?}");
        assert!((nb[4] - 0.5).abs() < 1e-6 && nb[5].abs() < 1e-6, "{nb:?}");
        assert_eq!(nb[6..], [0.0; 6]); // no second neighbour
                                       // No scan: every ray reads nothing (1 = its whole range).
        assert_eq!(field(&l, &v, "scan"), [1.0; 5]);
        assert_eq!(field(&l, &v, "leader"), [0.0; 8]); // heard nothing
    }

    #[test]
    fn a_world_resets_to_a_seed_the_scenario_accepts() {
        let mut s = 0;
        for _ in 0..1000 {
            s = next_seed(s);
            assert!(s <= i64::MAX as u64);
        }
        assert_ne!(next_seed(1), next_seed(2));
    }
}
