//! Episodes of a scenario stepped from Python in batches (dqmr.gym): one call steps every
//! vehicle one control period, with the GIL released and the episodes split across threads.

use crate::errors::{core_error, ScenarioError};
use crate::scenario::PyScenario;
use dqmr::control::Output;
use dqmr::flight::{Episode, Episodes, Standing, OBSERVED};
use dqmr::scenario::Scenario;
use dqmr::vehicle::{RotorVector, Wrench};
use nalgebra::{Vector3, Vector6};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

/// What an action is: rotor speeds (n, rad/s), a body wrench `[f; τ]` (6, N and N m), a
/// collective thrust and body rates `[T, ω_d]` (4, N and rad/s), or μ (6).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Action {
    Speeds,
    Wrench,
    ThrustRates,
    Mu,
}

impl Action {
    /// The kinds, by name.
    pub(crate) const NAMES: [&'static str; 4] = ["speeds", "wrench", "thrust_rates", "mu"];

    pub(crate) fn of(name: &str) -> PyResult<Self> {
        match name {
            "speeds" => Ok(Action::Speeds),
            "wrench" => Ok(Action::Wrench),
            "thrust_rates" => Ok(Action::ThrustRates),
            "mu" => Ok(Action::Mu),
            other => Err(ScenarioError::new_err(format!("action = {other:?}: expected {}", Self::expected()))),
        }
    }

    /// The kinds as a message lists them.
    pub(crate) fn expected() -> String {
        Self::NAMES.map(|n| format!("'{n}'")).join(", ")
    }

    /// Entries of an action for a vehicle of `rotors` rotors.
    pub(crate) fn width(self, rotors: usize) -> usize {
        match self {
            Action::Speeds => rotors,
            Action::ThrustRates => 4,
            Action::Wrench | Action::Mu => 6,
        }
    }

    pub(crate) fn output(self, a: &[f64]) -> Output {
        match self {
            Action::Speeds => Output::Speeds(RotorVector::from_fn(|i, _| a.get(i).copied().unwrap_or(0.0))),
            Action::Wrench => Output::Wrench(Wrench::from_force_first(&Vector6::from_column_slice(a))),
            Action::ThrustRates => Output::ThrustRates { thrust: a[0], rates: Vector3::new(a[1], a[2], a[3]) },
            Action::Mu => Output::Mu(Vector6::from_column_slice(a)),
        }
    }
}

/// N episodes of one scenario, each with its own seed.
#[pyclass(name = "Episodes", module = "dqmr._core")]
pub struct PyEpisodes {
    scenario: Scenario,
    inner: Episodes,
    action: Action,
    width: usize,
}

impl PyEpisodes {
    fn observations<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let cols = OBSERVED + self.scenario.vehicle().n_rotors();
        let mut obs = Array2::<f64>::zeros((self.inner.episodes.len(), cols));
        let inner = &self.inner;
        let out = obs.as_slice_mut().expect("a new array is contiguous");
        py.detach(|| inner.observations(out, cols));
        obs.into_pyarray(py)
    }
}

fn episode(s: &Scenario, seed: u64) -> PyResult<Episode> {
    Episode::new(s, seed).map_err(core_error)
}

#[pymethods]
impl PyEpisodes {
    /// One episode per seed of `scenario`, actions of kind `action`, stepped on `threads`.
    #[new]
    #[pyo3(signature = (scenario, seeds, action = "wrench", threads = 1))]
    fn new(scenario: &PyScenario, seeds: Vec<u64>, action: &str, threads: usize) -> PyResult<Self> {
        let action = Action::of(action)?;
        let s = scenario.inner.clone();
        if action == Action::Mu {
            s.vehicle().require_full_actuation("action = 'mu'").map_err(core_error)?;
        }
        let episodes = seeds.iter().map(|seed| episode(&s, *seed)).collect::<PyResult<Vec<_>>>()?;
        let width = action.width(s.vehicle().n_rotors());
        Ok(PyEpisodes { scenario: s, inner: Episodes::new(episodes, threads).map_err(core_error)?, action, width })
    }

    /// Starts episode `index` again with `seed`, on `scenario` instead of this batch's if given
    /// (a variation of it: the same vehicle and rates).
    #[pyo3(signature = (index, seed, scenario = None))]
    fn reset(&mut self, index: usize, seed: u64, scenario: Option<&PyScenario>) -> PyResult<()> {
        let n = self.inner.episodes.len();
        if index >= n {
            return Err(ScenarioError::new_err(format!("index = {index}: expected below {n}")));
        }
        let e = match scenario {
            None => episode(&self.scenario, seed)?,
            Some(other) => {
                let (a, b) = (&self.scenario, &other.inner);
                if a.vehicle().n_rotors() != b.vehicle().n_rotors() || a.rates() != b.rates() {
                    return Err(ScenarioError::new_err("scenario: expected the batch's vehicle (rotor count) and rates"));
                }
                episode(b, seed)?
            }
        };
        self.inner.episodes[index] = e;
        Ok(())
    }

    /// Every episode's observation (N, 16 + n; see `dqmr::episode::Episode::observation`).
    fn observe<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.observations(py)
    }

    /// Steps every episode one control period with its row of `actions` (N, width; physical
    /// units). Returns the observations, `terminated` (crashed or diverged, now or before),
    /// `truncated` (the scenario's duration flown) and why each terminated one did.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<bool>>, Vec<Option<String>>)> {
        let a = actions.as_array();
        let n = self.inner.episodes.len();
        if a.shape() != [n, self.width] {
            return Err(ScenarioError::new_err(format!("actions: expected shape ({n}, {}), got {:?}", self.width, a.shape())));
        }
        let outputs: Vec<Output> = a.rows().into_iter().map(|r| r.as_slice().map_or_else(|| self.action.output(&r.to_vec()), |row| self.action.output(row))).collect();
        let inner = &mut self.inner;
        let standing = py.detach(|| inner.step(&outputs));
        let terminated: Vec<bool> = standing.iter().map(|s| matches!(s, Standing::Ended(_))).collect();
        let truncated: Vec<bool> = standing.iter().map(|s| *s == Standing::Truncated).collect();
        let reasons = standing.iter().map(|s| if let Standing::Ended(why) = s { Some(why.to_string()) } else { None }).collect();
        Ok((self.observations(py), PyArray1::from_vec(py, terminated), PyArray1::from_vec(py, truncated), reasons))
    }

    /// Number of episodes.
    fn __len__(&self) -> usize {
        self.inner.episodes.len()
    }

    /// Entries of an action.
    #[getter]
    fn action_size(&self) -> usize {
        self.width
    }

    /// Control steps of each whole episode.
    #[getter]
    fn lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.episodes.iter().map(|e| e.length() as f64).collect())
    }

    /// Each episode's control steps flown.
    #[getter]
    fn steps<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.episodes.iter().map(|e| e.steps() as f64).collect())
    }

    /// Each episode's time, s.
    #[getter]
    fn time<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.episodes.iter().map(Episode::time).collect())
    }

    /// Each episode's true state `[q_r, q_d, ω, v]` (N, 14).
    fn states<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let x: Vec<_> = self.inner.episodes.iter().map(|e| e.state().to_vector()).collect();
        Array2::from_shape_fn((x.len(), 14), |(i, k)| x[i][k]).into_pyarray(py)
    }
}
