//! `_Worlds`: the native batch of worlds behind `formica.env` (one world
//! for the PettingZoo and Gymnasium environments, many for `VecEnv`).
//! Arrays cross as numpy arrays (rust-numpy) without a copy.

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rayon::prelude::*;

use formica_core::config::SimConfig;
use formica_core::sensing::RangeSensor;
use formica_core::simulation::Role;
use formica_scenario::output;
use formica_scenario::{Reseedable, Scenario};

use crate::env::{self, Episode, Layout, Rules, Weights};
use crate::python::{scenario_error, ScenarioError};

/// Many worlds of one scenario, stepped together.
#[pyclass(name = "_Worlds", module = "formica._formica")]
pub(crate) struct Worlds {
    /// The scenario's text (its hash names it in summaries).
    text: String,
    worlds: Vec<Episode>,
    rules: Rules,
    autoreset: bool,
    pool: rayon::ThreadPool,
    robots: usize,
    /// The scenario as read, set up again at each reset (its random
    /// spawns drawn from the world's seed) without reading the text.
    reseed: Reseedable,
    /// The scenario as the constructor read it (names and claims).
    base: Scenario,
    /// The configuration itself, when the seed places nothing (no random
    /// spawn, no swarm): a reset then copies it.
    template: Option<SimConfig>,
}

impl Worlds {
    /// The configuration a world with `seed` runs.
    fn config(&self, seed: u64) -> PyResult<SimConfig> {
        match &self.template {
            Some(t) => Ok(SimConfig { seed, ..t.clone() }),
            None => self.reseed.config(seed).map_err(scenario_error),
        }
    }

    /// The scenario world `e` runs.
    fn scenario_of(&self, e: &Episode) -> Scenario {
        let mut sc = self.base.clone();
        sc.config.seed = e.seed;
        sc
    }

    fn world(&self, k: usize) -> PyResult<&Episode> {
        self.worlds.get(k).ok_or_else(|| {
            PyValueError::new_err(format!(
                "world {k}: there are {} (reset first)",
                self.worlds.len()
            ))
        })
    }

    fn shaped<'py>(
        py: Python<'py>,
        v: Vec<f32>,
        dims: &[usize],
    ) -> PyResult<Bound<'py, numpy::PyArrayDyn<f32>>> {
        PyArray1::from_vec(py, v).reshape(dims.to_vec())
    }
}

#[pymethods]
impl Worlds {
    /// Scenario `text` (`name` in messages) as environments: a scan of
    /// `rays` rays over `fov` rad reaching `range` m (0: the robots' own
    /// sensor's range), the `neighbours` nearest robots, the reward's
    /// weights; `threads` 0 for every core.
    #[new]
    #[pyo3(signature = (text, name, rays, fov, range, neighbours, safety, repeat, autoreset, progress, formation, contact, catch, threads))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        text: String,
        name: String,
        rays: usize,
        fov: f64,
        range: f64,
        neighbours: usize,
        safety: bool,
        repeat: u32,
        autoreset: bool,
        progress: f64,
        formation: f64,
        contact: f64,
        catch: f64,
        threads: usize,
    ) -> PyResult<Worlds> {
        let (reseed, sc) =
            Reseedable::parse(&text, &format!("<{name}>"), &name).map_err(scenario_error)?;
        let check = |what: &str, v: f64, ok: bool, expected: &str| {
            if ok && v.is_finite() {
                Ok(())
            } else {
                Err(PyValueError::new_err(format!(
                    "{what} = {v}: expected {expected}"
                )))
            }
        };
        check(
            "fov",
            fov,
            fov > 0.0 && fov <= std::f64::consts::TAU,
            "an angle in (0, 2π] rad",
        )?;
        check("range", range, range >= 0.0, "a range >= 0 m")?;
        for (what, v) in [
            ("progress", progress),
            ("formation", formation),
            ("contact", contact),
            ("catch", catch),
        ] {
            check(what, v, true, "a finite weight")?;
        }
        if rays > 4096 || neighbours > 1024 {
            return Err(PyValueError::new_err(format!(
                "rays = {rays}, neighbours = {neighbours}: expected at most 4096 rays and 1024 neighbours"
            )));
        }
        if !(1..=10_000).contains(&repeat) {
            return Err(PyValueError::new_err(format!(
                "action_repeat = {repeat}: expected 1 to 10000 steps"
            )));
        }
        let own = sc.config.robot.sensor;
        let sensor = RangeSensor {
            rays,
            fov,
            max_range: if range > 0.0 { range } else { own.max_range },
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| PyValueError::new_err(format!("threads = {threads}: {e}")))?;
        let robots = formica_core::simulation::Simulation::new(sc.config.clone()).robot_count();
        let template = (!sc.seed_places).then(|| sc.config.clone());
        Ok(Worlds {
            text,
            worlds: Vec::new(),
            rules: Rules {
                layout: Layout { sensor, neighbours },
                weights: Weights {
                    progress,
                    formation,
                    contact,
                    catch,
                },
                safety,
                repeat,
            },
            autoreset,
            pool,
            robots,
            reseed,
            base: sc,
            template,
        })
    }

    /// Every world afresh, world `k` from `seeds[k]`; the observations
    /// `(worlds, robots, dim)`.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<u64>,
    ) -> PyResult<Bound<'py, numpy::PyArrayDyn<f32>>> {
        if let Some(bad) = seeds.iter().find(|&&s| s > i64::MAX as u64) {
            return Err(ScenarioError::new_err(format!(
                "seed = {bad}: expected an integer from 0 to {}",
                i64::MAX
            )));
        }
        // A configuration a seed (parsed in parallel, unless copied).
        let configs: Vec<PyResult<SimConfig>> = self
            .pool
            .install(|| seeds.par_iter().map(|&s| self.config(s)).collect());
        let mut worlds = Vec::with_capacity(seeds.len());
        for c in configs {
            worlds.push(c?);
        }
        let (layout, n) = (self.rules.layout, self.robots);
        let d = layout.dim();
        let mut obs = vec![0f32; seeds.len() * n * d];
        let episodes: Vec<Episode> = py.detach(|| {
            self.pool.install(|| {
                worlds
                    .into_par_iter()
                    .zip(obs.par_chunks_mut((n * d).max(1)))
                    .map(|(cfg, o)| {
                        let mut e = Episode::new(cfg);
                        e.observe(&layout, o);
                        e
                    })
                    .collect()
            })
        });
        self.worlds = episodes;
        Worlds::shaped(py, obs, &[seeds.len(), n, d])
    }

    /// One step of every world with `actions` `(worlds, robots, 2)`:
    /// observations, rewards `(worlds, robots)`, terminated, truncated and
    /// reset `(worlds,)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<(
        Bound<'py, numpy::PyArrayDyn<f32>>,
        Bound<'py, numpy::PyArrayDyn<f64>>,
        Vec<bool>,
        Vec<bool>,
        Vec<bool>,
    )> {
        let (m, n, d) = (self.worlds.len(), self.robots, self.rules.layout.dim());
        if m == 0 {
            return Err(PyValueError::new_err(
                "step before reset: call reset() first",
            ));
        }
        if actions.shape() != [m, n, 2] {
            return Err(PyValueError::new_err(format!(
                "actions of shape {:?}: expected ({m}, {n}, 2), (v, omega) for every robot of every world",
                actions.shape()
            )));
        }
        let a: Vec<f64> = actions.as_array().iter().copied().collect();
        if !self.autoreset {
            if let Some(k) = self.worlds.iter().position(|e| e.over) {
                return Err(PyValueError::new_err(format!(
                    "world {k} has ended: call reset() before stepping it again"
                )));
            }
        }
        let mut rewards = vec![0f64; m * n];
        let mut obs = vec![0f32; m * n * d];
        let mut worlds = std::mem::take(&mut self.worlds);
        let this = &*self;
        let fresh = |seed: u64| -> Result<Episode, String> {
            let cfg = this.config(seed).map_err(|e| format!("seed {seed}: {e}"))?;
            Ok(Episode::new(cfg))
        };
        let (rules, pool) = (&self.rules, &self.pool);
        let outcomes = py.detach(|| {
            pool.install(|| env::step_all(&mut worlds, &a, rules, &mut rewards, &mut obs, &fresh))
        });
        self.worlds = worlds;
        if let Some((k, why)) =
            (outcomes.iter().enumerate()).find_map(|(k, o)| o.error.as_ref().map(|e| (k, e)))
        {
            return Err(ScenarioError::new_err(format!(
                "world {k} cannot reset: {why} (it stays ended; reset() with other seeds)"
            )));
        }
        let obs = Worlds::shaped(py, obs, &[m, n, d])?;
        let rewards = PyArray1::from_vec(py, rewards).reshape(vec![m, n])?;
        Ok((
            obs,
            rewards,
            outcomes.iter().map(|o| o.terminated).collect(),
            outcomes.iter().map(|o| o.truncated).collect(),
            outcomes.iter().map(|o| o.reset).collect(),
        ))
    }

    /// `(name, start, length)` of each field of an observation.
    fn layout(&self) -> Vec<(String, usize, usize)> {
        self.rules.layout.fields()
    }

    #[getter]
    fn dim(&self) -> usize {
        self.rules.layout.dim()
    }

    #[getter]
    fn robots(&self) -> usize {
        self.robots
    }

    #[getter]
    fn num_worlds(&self) -> usize {
        self.worlds.len()
    }

    /// v_max, omega_max, dt, duration of the scenario.
    fn limits(&self) -> PyResult<(f64, f64, f64, f64)> {
        let c = &self.base.config;
        Ok((
            c.robot.limits.v_max,
            c.robot.limits.omega_max,
            c.dt,
            c.duration,
        ))
    }

    /// World `k`'s seed, time, steps, and whether it has ended.
    fn status(&self, k: usize) -> PyResult<(u64, f64, u64, bool)> {
        let e = self.world(k)?;
        Ok((e.seed, e.sim.time(), e.sim.steps(), e.over))
    }

    /// World `k`'s robots: `(x, y, theta)` each, true poses.
    fn poses(&self, k: usize) -> PyResult<Vec<[f64; 3]>> {
        Ok(self
            .world(k)?
            .sim
            .poses()
            .into_iter()
            .map(env::triple)
            .collect())
    }

    /// World `k`'s robots' roles: 0 leader, 1 follower, 2 lost.
    fn roles(&self, k: usize) -> PyResult<Vec<u8>> {
        Ok((self.world(k)?.sim.roles().into_iter())
            .map(|r| match r {
                Role::Leader => 0,
                Role::Follower => 1,
                Role::Lost => 2,
            })
            .collect())
    }

    /// World `k`'s robots' squads.
    fn squads_of(&self, k: usize) -> PyResult<Vec<u32>> {
        let sim = &self.world(k)?.sim;
        let mut out = vec![0; sim.robot_count()];
        for sq in sim.squads() {
            for m in &sq.members {
                out[m.index()] = sq.id.0;
            }
        }
        Ok(out)
    }

    /// World `k`'s targets' paths over the run from now: `n` points each,
    /// squad by squad (what a picture's frame takes in).
    fn target_paths(&self, k: usize, n: usize) -> PyResult<Vec<Vec<[f64; 2]>>> {
        let sim = &self.world(k)?.sim;
        let n = n.clamp(2, 10_000);
        let left = (sim.config().duration - sim.time()).max(0.0);
        let dt = left / (n - 1) as f64;
        Ok((sim.squads().iter())
            .map(|sq| {
                let mut t = sq.target.clone();
                (0..n)
                    .map(|j| {
                        if j > 0 {
                            t.advance(dt);
                        }
                        let p = t.state().pose.pos;
                        [p.x, p.y]
                    })
                    .collect()
            })
            .collect())
    }

    /// World `k`'s targets: `(x, y, theta)` each.
    fn targets(&self, k: usize) -> PyResult<Vec<[f64; 3]>> {
        let states = self.world(k)?.sim.target_states();
        Ok(states.into_iter().map(|t| env::triple(t.pose)).collect())
    }

    /// World `k`'s world as `world.json` has it (JSON text).
    fn world_json(&self, k: usize) -> PyResult<String> {
        let e = self.world(k)?;
        Ok(output::world_json(&e.sim, &self.scenario_of(e)).to_string())
    }

    /// World `k`'s outcome so far, as `summary.json` has it (JSON text).
    fn summary_json(&self, k: usize) -> PyResult<String> {
        let e = self.world(k)?;
        let hash = output::scenario_hash(&self.text);
        let sc = self.scenario_of(e);
        Ok(output::summary_json(&e.sim.summary(), &sc, &hash, 0.0).to_string())
    }
}

/// The seed a world resets to after `seed` (exposed so that Python can
/// say which seed a world runs).
#[pyfunction]
pub(crate) fn next_seed(seed: u64) -> u64 {
    env::next_seed(seed)
}
