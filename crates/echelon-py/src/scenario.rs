//! Scenarios from files, built-ins, TOML text and dicts, with the CLI's validation errors raised
//! as `echelon.ScenarioError` (file, key, reason).

use std::path::Path;

use echelon::builtin::{BUILTINS, LARGE_BUILTINS, builtin};
use pyo3::prelude::*;

/// `echelon.ScenarioError(file, key, reason)`, defined in the Python part.
pub fn scenario_error(py: Python<'_>, e: echelon::ScenarioError) -> PyErr {
    match py
        .import("echelon")
        .and_then(|m| m.getattr("ScenarioError"))
        .and_then(|class| class.call1((e.file.clone(), e.key.clone(), e.reason.clone())))
    {
        Ok(err) => PyErr::from_value(err),
        Err(import) => import,
    }
}

/// A validated scenario (SPEC 5).
#[pyclass(module = "echelon._echelon", frozen)]
#[derive(Clone)]
pub struct Scenario {
    pub inner: echelon::Scenario,
}

#[pymethods]
impl Scenario {
    /// A scenario file, or else the name of a built-in (see `echelon.builtins()`).
    #[staticmethod]
    fn load(py: Python<'_>, path_or_name: &str) -> PyResult<Scenario> {
        let path = Path::new(path_or_name);
        let loaded = if path.exists() {
            echelon::Scenario::load(path)
        } else {
            match builtin(path_or_name) {
                Some(s) => s,
                None => Err(echelon::ScenarioError {
                    file: path_or_name.into(),
                    key: "(file)".into(),
                    reason: "no such file or built-in scenario (see echelon.builtins())".into(),
                }),
            }
        };
        loaded
            .map(|inner| Scenario { inner })
            .map_err(|e| scenario_error(py, e))
    }

    /// A scenario from TOML text; `name` is the file its errors name.
    #[staticmethod]
    #[pyo3(signature = (text, name = "<string>"))]
    fn from_toml(py: Python<'_>, text: &str, name: &str) -> PyResult<Scenario> {
        echelon::Scenario::from_toml_str(text, name)
            .map(|inner| Scenario { inner })
            .map_err(|e| scenario_error(py, e))
    }

    /// A scenario from JSON text of the same tables as a scenario file (the Python part's
    /// `Scenario.from_dict` passes `json.dumps(d)`); `name` is the file its errors name.
    #[staticmethod]
    #[pyo3(signature = (json, name = "<dict>"))]
    fn from_json(py: Python<'_>, json: &str, name: &str) -> PyResult<Scenario> {
        let refuse = |reason: String| {
            scenario_error(
                py,
                echelon::ScenarioError {
                    file: name.into(),
                    key: "(file)".into(),
                    reason,
                },
            )
        };
        let value: toml::Value = serde_json::from_str(json)
            .map_err(|e| refuse(format!("not a table of scenario keys: {e}")))?;
        let text = toml::to_string(&value)
            .map_err(|e| refuse(format!("not expressible as a scenario file: {e}")))?;
        Self::from_toml(py, &text, name)
    }

    /// The scenario as TOML text: `Scenario.from_toml(s.to_toml())` is the same scenario. The
    /// file's own text, unless the scenario flies another seed or algorithm than the file says
    /// (`with_seed`, or a mission's `algorithm`): then those two keys are set in it.
    fn to_toml(&self) -> String {
        let s = &self.inner;
        let as_written = echelon::Scenario::from_toml_str(&s.source, &s.origin);
        if as_written.is_ok_and(|w| w.seed == s.seed && w.algorithm == s.algorithm) {
            return s.source.clone();
        }
        let (Ok(mut table), Ok(seed)) = (s.source.parse::<toml::Table>(), i64::try_from(s.seed))
        else {
            return s.source.clone();
        };
        table.insert("seed".into(), toml::Value::Integer(seed));
        let algorithm = s.algorithm.as_str().to_string();
        table.insert("algorithm".into(), toml::Value::String(algorithm));
        toml::to_string(&table).unwrap_or_else(|_| s.source.clone())
    }

    /// The same scenario flown by `algorithm`, refused where its file naming it would be.
    pub(crate) fn with_algorithm(&self, py: Python<'_>, algorithm: &str) -> PyResult<Scenario> {
        let a = algorithm
            .parse::<echelon::Algorithm>()
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(format!("algorithm: {e}")))?;
        self.inner
            .clone()
            .with_algorithm(a)
            .map(|inner| Scenario { inner })
            .map_err(|e| scenario_error(py, e))
    }

    /// The same scenario with another seed (spawn, random faults and links are drawn from it).
    fn with_seed(&self, py: Python<'_>, seed: u64) -> PyResult<Scenario> {
        self.inner
            .clone()
            .with_seed(seed)
            .map(|inner| Scenario { inner })
            .map_err(|e| scenario_error(py, e))
    }

    /// Each key the file sets that does nothing for this scenario: (file, key, why), as the
    /// CLI's warnings say them (see `echelon::Scenario::idle_keys`).
    fn idle_keys(&self) -> Vec<(String, String, String)> {
        (self.inner.idle_keys().into_iter())
            .map(|e| (e.file, e.key, e.reason))
            .collect()
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// The seed it flies with.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    /// How many UAVs.
    #[getter]
    fn count(&self) -> usize {
        self.inner.count
    }

    /// `"vlt"`, `"lt"` or `"flocking"`.
    #[getter]
    fn algorithm(&self) -> &'static str {
        self.inner.algorithm.as_str()
    }

    /// The formation's spacing, map units.
    #[getter]
    fn spacing(&self) -> f64 {
        self.inner.spacing
    }

    /// The target `(x, y, z)`.
    #[getter]
    fn target(&self) -> (f64, f64, f64) {
        let t = self.inner.target;
        (t.x, t.y, t.z)
    }

    /// The task flown: `"goto"`, `"waypoints"` or `"patrol"`.
    #[getter]
    fn task(&self) -> &'static str {
        self.inner.task.kind.as_str()
    }

    /// The task's waypoints `(x, y, z)`, in order (the target alone for `"goto"`).
    #[getter]
    fn waypoints(&self) -> Vec<(f64, f64, f64)> {
        let w = &self.inner.task.waypoints;
        w.iter().map(|p| (p.x, p.y, p.z)).collect()
    }

    /// A parameter of `[params]` by name (as in the scenario file), as a number or a bool.
    fn param<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        let p = &self.inner.params;
        let number = |v: f64| Ok(v.into_pyobject(py)?.into_any());
        match key {
            "lambda" => number(p.lambda),
            "epsilon_r" => number(p.epsilon_r),
            "max_step" => number(p.max_step),
            "uav_radius" => number(p.uav_radius),
            "altitude" => number(p.altitude),
            "error_threshold" => number(p.error_threshold),
            "max_iterations" => Ok(p.max_iterations.into_pyobject(py)?.into_any()),
            other => Err(pyo3::exceptions::PyKeyError::new_err(other.to_string())),
        }
    }

    /// The file it was read from (or the label it was given).
    #[getter]
    fn origin(&self) -> String {
        self.inner.origin.clone()
    }

    /// The same scenario, whatever file it was read from and however its text was written:
    /// each as its `to_toml()` reads (a seed or an algorithm given after loading fills what
    /// the file's validation would have filled for them).
    fn __eq__(&self, other: &Scenario) -> bool {
        let read = |s: &Scenario| {
            let mut r = echelon::Scenario::from_toml_str(&s.to_toml(), &s.inner.origin)
                .unwrap_or_else(|_| s.inner.clone());
            r.origin.clear();
            r.source.clear();
            r
        };
        read(self) == read(other)
    }

    fn __repr__(&self) -> String {
        let s = &self.inner;
        format!(
            "Scenario(name={:?}, count={}, algorithm={:?}, seed={})",
            s.name,
            s.count,
            s.algorithm.as_str(),
            s.seed
        )
    }
}

/// The names of the built-in scenarios.
#[pyfunction]
pub fn builtins() -> Vec<&'static str> {
    BUILTINS
        .iter()
        .chain(LARGE_BUILTINS)
        .map(|(name, _, _)| *name)
        .collect()
}
