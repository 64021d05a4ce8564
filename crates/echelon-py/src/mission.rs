//! A mission stepped from Python, members taken over by the caller's own controller, and the
//! finished run's files. The GIL is released while a step or a run computes.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use echelon::Run;
use echelon::output::{
    remove_stale, write_events, write_metrics, write_run_files, write_trajectory,
};
use echelon::world::Obstacle;
use glam::DVec3;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyIndexError, PyOSError, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::scenario::{Scenario, scenario_error};

/// A mission in progress (SPEC 4): `step()` until it returns False, or `run()`.
#[pyclass(module = "echelon._echelon")]
pub struct Mission {
    inner: Option<echelon::Mission>,
    scenario: echelon::Scenario,
}

impl Mission {
    fn get(&self) -> PyResult<&echelon::Mission> {
        self.inner
            .as_ref()
            .ok_or_else(|| PyRuntimeError::new_err("the mission has finished: see its Run"))
    }

    fn get_mut(&mut self) -> PyResult<&mut echelon::Mission> {
        self.inner
            .as_mut()
            .ok_or_else(|| PyRuntimeError::new_err("the mission has finished: see its Run"))
    }
}

/// `(N, 3)` float64 positions.
fn positions<'py>(py: Python<'py>, points: &[DVec3]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = points.iter().flat_map(|p| p.to_array()).collect();
    PyArray1::from_vec(py, flat).reshape([points.len(), 3])
}

fn vec3(v: DVec3) -> (f64, f64, f64) {
    (v.x, v.y, v.z)
}

/// An obstacle as a scenario file's `[[obstacles]]` table says it.
fn obstacle<'py>(py: Python<'py>, o: &Obstacle) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match *o {
        Obstacle::Sphere { center, radius } => {
            d.set_item("kind", "sphere")?;
            d.set_item("center", center.to_array())?;
            d.set_item("radius", radius)?;
        }
        Obstacle::Cylinder {
            base,
            radius,
            height,
        } => {
            d.set_item("kind", "cylinder")?;
            d.set_item("base", base.to_array())?;
            d.set_item("radius", radius)?;
            d.set_item("height", height)?;
        }
        Obstacle::Box { min, max } => {
            d.set_item("kind", "box")?;
            d.set_item("min", min.to_array())?;
            d.set_item("max", max.to_array())?;
        }
    }
    Ok(d)
}

#[pymethods]
impl Mission {
    /// A mission of `scenario`, with its seed and algorithm unless `seed` or `algorithm`
    /// (`"vlt"`, `"lt"` or `"flocking"`) is given.
    #[new]
    #[pyo3(signature = (scenario, seed = None, algorithm = None))]
    fn new(
        py: Python<'_>,
        scenario: &Scenario,
        seed: Option<u64>,
        algorithm: Option<&str>,
    ) -> PyResult<Mission> {
        // Refused as the file would be if it named that algorithm.
        let mut s = match algorithm {
            Some(a) => scenario.with_algorithm(py, a)?.inner,
            None => scenario.inner.clone(),
        };
        if let Some(seed) = seed {
            s = s.with_seed(seed).map_err(|e| scenario_error(py, e))?;
        }
        let inner = echelon::Mission::new(s.clone()).map_err(|e| scenario_error(py, e))?;
        Ok(Mission {
            inner: Some(inner),
            scenario: s,
        })
    }

    /// One iteration; returns whether the mission goes on. `commands` takes members over for
    /// this step: `{uav: (dx, dy, dz)}` moves each by its own step (clamped to max_step + λ)
    /// instead of CBVLT's; the others fly CBVLT.
    #[pyo3(signature = (commands = None))]
    fn step(&mut self, py: Python<'_>, commands: Option<&Bound<'_, PyDict>>) -> PyResult<bool> {
        let n = self.scenario.count;
        let mut list = Vec::new();
        if let Some(commands) = commands {
            for (k, v) in commands.iter() {
                let uav: usize = k.extract()?;
                if uav >= n {
                    return Err(PyIndexError::new_err(format!(
                        "commands names UAV {uav}, but there are {n} (0-based)"
                    )));
                }
                let (x, y, z): (f64, f64, f64) = v.extract()?;
                list.push((uav, DVec3::new(x, y, z)));
            }
        }
        let m = self.get_mut()?;
        Ok(py.detach(|| m.step_with(&list)))
    }

    /// Runs to the end and returns the run; the mission is finished after it. Ctrl-C stops it
    /// between two steps (KeyboardInterrupt), the mission left where it was, unfinished.
    fn run(&mut self, py: Python<'_>) -> PyResult<RunData> {
        let m = self.get_mut()?;
        // Steps in slices of about 50 ms without the GIL, the signals checked between two.
        loop {
            let going = py.detach(|| {
                let start = Instant::now();
                while m.step() {
                    if start.elapsed() > Duration::from_millis(50) {
                        return true;
                    }
                }
                false
            });
            if !going {
                break;
            }
            py.check_signals()?;
        }
        let m = self
            .inner
            .take()
            .expect("the mission is there: it was just stepped");
        Ok(RunData {
            run: py.detach(|| m.finish()),
        })
    }

    /// Ends the mission where it is (finished or not) and returns the run.
    fn finish(&mut self) -> PyResult<RunData> {
        let m = self
            .inner
            .take()
            .ok_or_else(|| PyRuntimeError::new_err("the mission has finished: see its Run"))?;
        Ok(RunData { run: m.finish() })
    }

    /// Every member's position, a float64 array of shape (N, 3).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let row = self.get()?.latest();
        positions(py, row.positions)
    }

    /// Every member's status: "active", "comm_lost" or "crashed".
    #[getter]
    fn status(&self) -> PyResult<Vec<&'static str>> {
        Ok(self
            .get()?
            .latest()
            .status
            .iter()
            .map(|s| s.as_str())
            .collect())
    }

    /// The phase the last step ran in: "gathering" or "flight".
    #[getter]
    fn phase(&self) -> PyResult<&'static str> {
        Ok(self.get()?.phase().as_str())
    }

    /// The last iteration run (0 before the first step).
    #[getter]
    fn iteration(&self) -> PyResult<u64> {
        Ok(self.get()?.iteration())
    }

    /// E of the last row, a fraction of ε_r (SPEC 4.4).
    #[getter]
    fn formation_error(&self) -> PyResult<f64> {
        Ok(self.get()?.latest().formation_error)
    }

    /// The virtual leader `(x, y, z)`; None for LT.
    #[getter]
    fn virtual_leader(&self) -> PyResult<Option<(f64, f64, f64)>> {
        Ok(self.get()?.virtual_leader().map(vec3))
    }

    /// Where the leader flies for now `(x, y, z)`: the task's waypoint in force (a moving
    /// target where it is; the task a timed plan's order gave once it has).
    #[getter]
    fn goal(&self) -> PyResult<(f64, f64, f64)> {
        Ok(vec3(self.get()?.goal()))
    }

    /// Whether the goal in force moves on its own (a pursued target's escort point).
    #[getter]
    fn goal_moves(&self) -> PyResult<bool> {
        Ok(self.get()?.goal_moves())
    }

    /// Whether the mission goes on (False once it has ended).
    #[getter]
    fn running(&self) -> PyResult<bool> {
        Ok(self.get()?.outcome().is_none())
    }

    /// The events so far: (iteration, kind, uav or None, detail) tuples.
    #[getter]
    #[allow(clippy::type_complexity)]
    fn events(&self) -> PyResult<Vec<(u64, &'static str, Option<usize>, String)>> {
        Ok(self
            .get()?
            .events()
            .iter()
            .map(|e| (e.iteration, e.kind.as_str(), e.uav, e.detail.to_string()))
            .collect())
    }

    /// Member `uav`'s local view, as arrays: `position` (3,), `offset` (2,), `anchor` (3,),
    /// `neighbours` (K, 3) relative positions with `desired` (K,) distances, `sensed` (S, 3)
    /// relative positions of the bodies within ε_r, `obstacles` the obstacles within ε_r (as
    /// dicts); None if it is not an active formation member.
    fn view<'py>(&self, py: Python<'py>, uav: usize) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(v) = self.get()?.view(uav) else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        let rel = |ps: Vec<DVec3>| positions(py, &ps);
        d.set_item(
            "position",
            PyArray1::from_vec(py, v.position.to_array().to_vec()),
        )?;
        d.set_item(
            "offset",
            PyArray1::from_vec(py, v.offset.to_array().to_vec()),
        )?;
        d.set_item(
            "anchor",
            PyArray1::from_vec(py, v.anchor.to_array().to_vec()),
        )?;
        let x = v.position;
        d.set_item(
            "neighbours",
            rel(v.neighbours.iter().map(|n| n.position - x).collect())?,
        )?;
        let desired: Vec<f64> = v.neighbours.iter().map(|n| n.desired).collect();
        d.set_item("desired", PyArray1::from_vec(py, desired))?;
        d.set_item(
            "sensed",
            rel(v.sensed.iter().map(|s| s.position - x).collect())?,
        )?;
        let obstacles = v
            .obstacles
            .iter()
            .map(|o| obstacle(py, o))
            .collect::<PyResult<Vec<_>>>()?;
        d.set_item("obstacles", obstacles)?;
        // From the member to each obstacle's nearest surface point.
        let nearest: Vec<DVec3> = v
            .obstacles
            .iter()
            .map(|o| -o.inflated_normal(x, 0.0) * o.signed_distance(x))
            .collect();
        d.set_item("obstacle_vectors", positions(py, &nearest)?)?;
        Ok(Some(d))
    }

    /// φ_i (Eq. 22) member `uav` measured in the last step, map units.
    fn phi(&self, uav: usize) -> PyResult<f64> {
        let m = self.get()?;
        if uav >= self.scenario.count {
            return Err(PyIndexError::new_err(format!("no UAV {uav}")));
        }
        Ok(m.local_phi(uav))
    }

    /// The scenario flown (with the seed and algorithm given).
    #[getter]
    fn scenario(&self) -> Scenario {
        Scenario {
            inner: self.scenario.clone(),
        }
    }
}

/// A finished run's data; the Python part's `echelon.Run` wraps it.
#[pyclass(module = "echelon._echelon", frozen)]
pub struct RunData {
    run: Run,
}

fn text(write: impl FnOnce(&mut Vec<u8>) -> std::io::Result<()>) -> PyResult<String> {
    let mut out = Vec::new();
    write(&mut out).map_err(|e| PyOSError::new_err(e.to_string()))?;
    String::from_utf8(out).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

#[pymethods]
impl RunData {
    /// `metrics.json`, as text.
    fn metrics_json(&self) -> PyResult<String> {
        text(|w| write_metrics(&self.run, w))
    }

    /// `trajectory.csv`, as text.
    fn trajectory_csv(&self) -> PyResult<String> {
        text(|w| write_trajectory(&self.run, w))
    }

    /// `events.csv`, as text.
    fn events_csv(&self) -> PyResult<String> {
        text(|w| write_events(&self.run, w))
    }

    /// Writes the files `echelon run` writes into `dir` (created if need be), each atomically,
    /// but `vehicle.csv`; what an earlier run left there is removed, as `echelon run` does.
    fn save(&self, py: Python<'_>, dir: PathBuf) -> PyResult<()> {
        let run = &self.run;
        py.detach(|| {
            write_run_files(run, &dir, true)?;
            // Streamed by `echelon run` as it flies; a Run does not hold the vehicle states.
            remove_stale(&dir, "vehicle.csv")
        })
        .map_err(|e: std::io::Error| PyOSError::new_err(format!("{}: {e}", dir.display())))
    }

    /// Whether it arrived.
    #[getter]
    fn success(&self) -> bool {
        self.run.outcome.success
    }

    /// Why it ended.
    #[getter]
    fn reason(&self) -> String {
        self.run.outcome.reason.clone()
    }
}
