//! Python bindings (pyo3): the only file that knows Python. Flat C-contiguous numpy arrays
//! cross the boundary, one call per batch, with the GIL released around the stepping.
//! Bad input raises ValueError/TypeError naming the argument; nothing panics across FFI.

use std::ops::Range;

use nalgebra::Vector5;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::batch::{SimBatch, TaskBatch as RustTaskBatch};
use crate::episodes::{self, Autoreset, EpisodeOut, Episodes};
use crate::hybrid::integrator::Method;
use crate::model::contact::{foot_velocity, Contact};
use crate::model::decorator::{Decorator, FourierMotion, MAX_HARMONICS};
use crate::model::dynamics::DecoratorMount;
use crate::model::params::{Params as RustParams, FIELDS, PRESETS};
use crate::model::trig::Angles;
use crate::model::walker::{
    ContactModel, Event, EventKind, Failure, FrictionPolicy, Gait, Mode, ModelOptions,
};
use crate::sim::WalkerSim;
use crate::snapshot::SNAPSHOT_WORDS;
use crate::task::{
    Actuation, Decision, DecoratorAction, Init, StepOut, StepperConfig, TaskConfig, OBS_NAMES,
};
use crate::workers::Shared;

/// A declared slide may move against its direction by at most this [m/s] (a foot at rest).
const SLIDE_DIRECTION_TOL: f64 = 1e-8;

fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// `obj` as a C-contiguous float64 array of the given shape (None: any length on that axis),
/// finite. Accepts any numeric array-like; bool, complex, object and string input is a
/// TypeError naming `name`.
fn f64_array(
    obj: &Bound<'_, PyAny>,
    name: &str,
    shape: &[Option<usize>],
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    // Fast path, the common case of a step's actions: a C-contiguous float64 or float32 numpy
    // array of the right shape is read directly (the numpy calls below cost ~10 µs a step).
    if let Some(data) = contiguous_float(obj, shape) {
        return finite_or_error(data.0, data.1, name);
    }
    let py = obj.py();
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj,))
        .map_err(|_| PyTypeError::new_err(format!("`{name}` must be a numeric array")))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "i" | "u" | "f") {
        return Err(PyTypeError::new_err(format!(
            "`{name}` must be a real numeric array (int or float), got dtype {}",
            arr.getattr("dtype")?.str()?
        )));
    }
    let arr = np.call_method1("ascontiguousarray", (arr, np.getattr("float64")?))?;
    let arr = arr
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| PyTypeError::new_err(format!("`{name}`: not convertible to float64")))?;
    let ro = arr.readonly();
    let dims = ro.shape().to_vec();
    if !shape_fits(&dims, shape) {
        let want: Vec<String> = shape
            .iter()
            .map(|s| s.map_or("K".to_string(), |v| v.to_string()))
            .collect();
        return Err(value_error(format!(
            "`{name}` must have shape ({}), got {:?}",
            want.join(", "),
            dims
        )));
    }
    let data = ro
        .as_slice()
        .map_err(|_| value_error(format!("`{name}`: array is not contiguous")))?
        .to_vec();
    finite_or_error(data, dims, name)
}

/// Whether an array's dims match `shape` (`None`: any length there).
fn shape_fits(dims: &[usize], shape: &[Option<usize>]) -> bool {
    dims.len() == shape.len()
        && dims
            .iter()
            .zip(shape)
            .all(|(d, s)| s.is_none_or(|s| *d == s))
}

/// The data of a C-contiguous float64/float32 array whose shape matches `shape`, in logical
/// order (else None: the general path converts or reports it; a Fortran-ordered array is
/// contiguous too, but in the other order).
fn contiguous_float(
    obj: &Bound<'_, PyAny>,
    shape: &[Option<usize>],
) -> Option<(Vec<f64>, Vec<usize>)> {
    fn read<T: numpy::Element + Copy>(
        obj: &Bound<'_, PyAny>,
        shape: &[Option<usize>],
    ) -> Option<(Vec<T>, Vec<usize>)> {
        let a = obj.cast::<PyArrayDyn<T>>().ok()?;
        if !a.is_c_contiguous() {
            return None;
        }
        let ro = a.try_readonly().ok()?;
        let dims = ro.shape().to_vec();
        if !shape_fits(&dims, shape) {
            return None;
        }
        ro.as_slice().ok().map(|v| (v.to_vec(), dims))
    }
    read::<f64>(obj, shape).or_else(|| {
        read::<f32>(obj, shape).map(|(v, dims)| (v.into_iter().map(f64::from).collect(), dims))
    })
}

fn finite_or_error(
    data: Vec<f64>,
    dims: Vec<usize>,
    name: &str,
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        return Err(value_error(format!(
            "`{name}` must be finite, got {} at flat index {i}",
            data[i]
        )));
    }
    Ok((data, dims))
}

fn parse_gait(s: &str) -> PyResult<Gait> {
    match s {
        "stepladder" => Ok(Gait::Stepladder),
        "compass" => Ok(Gait::Compass),
        _ => Err(value_error(format!(
            "`gait` must be 'stepladder' or 'compass', got {s:?}"
        ))),
    }
}

fn parse_contact(s: &str) -> PyResult<ContactModel> {
    match s {
        "coulomb" => Ok(ContactModel::Coulomb),
        "stick" => Ok(ContactModel::Stick),
        _ => Err(value_error(format!(
            "`contact` must be 'coulomb' or 'stick', got {s:?}"
        ))),
    }
}

fn parse_mount(s: &str) -> PyResult<DecoratorMount> {
    DecoratorMount::from_name(s).ok_or_else(|| {
        value_error(format!(
            "`decorator_mount` must be 'hip', 'leg_a' or 'leg_b', got {s:?}"
        ))
    })
}

fn parse_friction(s: &str) -> PyResult<FrictionPolicy> {
    match s {
        "flag" => Ok(FrictionPolicy::Flag),
        "fail" => Ok(FrictionPolicy::Fail),
        _ => Err(value_error(format!(
            "`friction` must be 'flag' or 'fail', got {s:?}"
        ))),
    }
}

/// An optional (n,) boolean mask argument: a numpy bool array is read in place; anything
/// else goes through `numpy.asarray` and must come out boolean and 1-D.
fn bool_mask(
    py: Python<'_>,
    mask: Option<&Bound<'_, PyAny>>,
    n: usize,
    name: &str,
) -> PyResult<Option<Vec<bool>>> {
    let Some(m) = mask.filter(|m| !m.is_none()) else {
        return Ok(None);
    };
    let v: Vec<bool> = if let Ok(a) = m.cast::<numpy::PyArray1<bool>>() {
        a.readonly().as_array().to_vec()
    } else {
        let arr = py.import("numpy")?.call_method1("asarray", (m,))?;
        let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
        if kind != "b" {
            return Err(PyTypeError::new_err(format!(
                "`{name}` must be a boolean array"
            )));
        }
        arr.call_method0("tolist")?
            .extract()
            .map_err(|_| value_error(format!("`{name}` must be 1-D")))?
    };
    if v.len() != n {
        return Err(value_error(format!(
            "`{name}` must have {n} entries, got {}",
            v.len()
        )));
    }
    Ok(Some(v))
}

fn parse_method(
    integrator: &str,
    rtol: f64,
    atol: f64,
    h_max: f64,
    rk4_h: f64,
) -> PyResult<Method> {
    let positive = |name: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(value_error(format!(
                "`{name}` must be finite and > 0, got {v}"
            )))
        }
    };
    // A step far below any event tolerance only burns time: rk4_h = 1e-300 never ends.
    let step = |name: &str, v: f64| {
        positive(name, v)?;
        if v < MIN_STEP {
            return Err(value_error(format!(
                "`{name}` must be >= {MIN_STEP:e} s, got {v}"
            )));
        }
        Ok(())
    };
    match integrator {
        "dopri5" => {
            positive("rtol", rtol)?;
            positive("atol", atol)?;
            step("h_max", h_max)?;
            Ok(Method::Dopri5 { rtol, atol, h_max })
        }
        "dop853" => {
            positive("rtol", rtol)?;
            positive("atol", atol)?;
            step("h_max", h_max)?;
            Ok(Method::Dop853 { rtol, atol, h_max })
        }
        "rk4" => {
            step("rk4_h", rk4_h)?;
            Ok(Method::Rk4 { h: rk4_h })
        }
        _ => Err(value_error(format!(
            "`integrator` must be 'dopri5', 'dop853' or 'rk4', got {integrator:?}"
        ))),
    }
}

/// Smallest integration step accepted from Python [s].
const MIN_STEP: f64 = 1e-7;

/// Longest `Simulator.advance` in one call [s]: the work grows with the duration, and far
/// beyond it t loses the resolution of a step (t + h == t); longer runs take several calls.
const MAX_ADVANCE: f64 = 1e4;

fn check_threads(n: Option<i64>) -> PyResult<Option<usize>> {
    match n {
        None => Ok(None),
        Some(v) if (1..=1024).contains(&v) => Ok(Some(v as usize)),
        Some(v) => Err(value_error(format!(
            "`num_threads` must be in [1, 1024] or None, got {v}"
        ))),
    }
}

/// An integer count argument in [1, 2^31): taken as i64 so that a negative value is a
/// ValueError naming the argument, not pyo3's OverflowError.
fn count_arg(name: &str, v: i64) -> PyResult<usize> {
    if (1..(1i64 << 31)).contains(&v) {
        Ok(v as usize)
    } else {
        Err(value_error(format!(
            "`{name}` must be an integer >= 1, got {v}"
        )))
    }
}

/// Physical parameters of the walker (MODEL.md §1). `Params(**fields)` starts from the
/// 'stepladder' preset and overrides the given fields; every field is validated.
#[pyclass(
    module = "stepladder_env._core",
    name = "Params",
    frozen,
    eq,
    from_py_object
)]
#[derive(Clone, Copy, PartialEq)]
pub struct PyParams {
    pub inner: RustParams,
}

fn apply_fields(mut p: RustParams, fields: Option<&Bound<'_, PyDict>>) -> PyResult<RustParams> {
    if let Some(d) = fields {
        for (k, v) in d.iter() {
            let key: String = k
                .extract()
                .map_err(|_| PyTypeError::new_err("parameter names must be strings"))?;
            if !FIELDS.contains(&key.as_str()) {
                return Err(value_error(format!(
                    "unknown parameter `{key}`; fields are {}",
                    FIELDS.join(", ")
                )));
            }
            if v.is_instance_of::<pyo3::types::PyBool>() {
                return Err(PyTypeError::new_err(format!(
                    "parameter `{key}` must be a real number, got bool"
                )));
            }
            let val: f64 = v.extract().map_err(|_| {
                PyTypeError::new_err(format!("parameter `{key}` must be a real number"))
            })?;
            p.set(&key, val);
        }
    }
    p.validate().map_err(|e| value_error(e.to_string()))?;
    Ok(p)
}

#[pymethods]
impl PyParams {
    #[new]
    #[pyo3(signature = (**fields))]
    fn new(fields: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(Self {
            inner: apply_fields(RustParams::stepladder(), fields)?,
        })
    }

    /// A preset: 'goswami', 'garcia' or 'stepladder'.
    #[staticmethod]
    fn preset(name: &str) -> PyResult<Self> {
        RustParams::preset(name)
            .map(|inner| Self { inner })
            .ok_or_else(|| {
                value_error(format!(
                    "unknown preset {name:?}; presets are {}",
                    PRESETS.join(", ")
                ))
            })
    }

    /// Params from a dict of all or some fields (missing ones from 'stepladder').
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyDict>) -> PyResult<Self> {
        Self::new(Some(d))
    }

    /// A copy with the given fields replaced.
    #[pyo3(signature = (**fields))]
    fn replace(&self, fields: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(Self {
            inner: apply_fields(self.inner, fields)?,
        })
    }

    #[allow(clippy::wrong_self_convention)]
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for f in FIELDS {
            d.set_item(f, self.inner.get(f).unwrap_or(f64::NAN))?;
        }
        Ok(d)
    }

    /// Leg length l = a + b [m].
    #[getter]
    fn l(&self) -> f64 {
        self.inner.l()
    }
    /// Total mass M [kg].
    #[getter]
    fn total_mass(&self) -> f64 {
        self.inner.total_mass()
    }
    #[getter]
    fn a(&self) -> f64 {
        self.inner.a
    }
    #[getter]
    fn b(&self) -> f64 {
        self.inner.b
    }
    #[getter]
    fn m_leg(&self) -> f64 {
        self.inner.m_leg
    }
    #[getter]
    fn i_leg(&self) -> f64 {
        self.inner.i_leg
    }
    #[getter]
    fn m_hip(&self) -> f64 {
        self.inner.m_hip
    }
    #[getter]
    fn m_torso(&self) -> f64 {
        self.inner.m_torso
    }
    #[getter]
    fn l_torso(&self) -> f64 {
        self.inner.l_torso
    }
    #[getter]
    fn i_torso(&self) -> f64 {
        self.inner.i_torso
    }
    #[getter]
    fn g(&self) -> f64 {
        self.inner.g
    }
    #[getter]
    fn slope(&self) -> f64 {
        self.inner.slope
    }
    #[getter]
    fn mu(&self) -> f64 {
        self.inner.mu
    }

    fn __repr__(&self) -> String {
        let parts: Vec<String> = FIELDS
            .iter()
            .map(|f| format!("{f}={}", self.inner.get(f).unwrap_or(f64::NAN)))
            .collect();
        format!("Params({})", parts.join(", "))
    }

    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let ctor = py.get_type::<PyParams>().getattr("from_dict")?;
        Ok((ctor, PyTuple::new(py, [self.to_dict(py)?])?))
    }
}

fn event_dict<'py>(py: Python<'py>, e: &Event) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("type", e.kind.name())?;
    d.set_item("t", e.t)?;
    d.set_item("foot", e.foot.map(|k| if k == 0 { "A" } else { "B" }))?;
    d.set_item(
        "feet_before",
        (e.feet_before[0].name(), e.feet_before[1].name()),
    )?;
    d.set_item(
        "feet_after",
        (e.feet_after[0].name(), e.feet_after[1].name()),
    )?;
    d.set_item(
        "impulse",
        (
            (e.impulse[0][0], e.impulse[0][1]),
            (e.impulse[1][0], e.impulse[1][1]),
        ),
    )?;
    d.set_item("ke_minus", e.ke_minus)?;
    d.set_item("ke_plus", e.ke_plus)?;
    d.set_item("work_hip", e.work_hip)?;
    d.set_item("drive_impulse", e.drive_impulse)?;
    d.set_item("drive_work", e.drive_work)?;
    d.set_item("loss", e.loss)?;
    d.set_item("zeno", e.zeno)?;
    d.set_item("feet_s", (e.feet_s[0], e.feet_s[1]))?;
    Ok(d)
}

/// (N, 5) array of per-env 5-vectors (q or q̇).
fn rows5<'py>(
    py: Python<'py>,
    rows: impl Iterator<Item = Vector5<f64>>,
) -> Bound<'py, numpy::PyArray2<f64>> {
    flat_rows(py, rows.flat_map(|r| [r[0], r[1], r[2], r[3], r[4]]), 5)
}

/// (N, k) array from k values per row.
fn flat_rows<'py, T: numpy::Element>(
    py: Python<'py>,
    values: impl Iterator<Item = T>,
    k: usize,
) -> Bound<'py, numpy::PyArray2<T>> {
    let v: Vec<T> = values.collect();
    Array2::from_shape_vec((v.len() / k, k), v)
        .expect("shape")
        .into_pyarray(py)
}

/// The (N,) float entries of a step's info, in the order of the dict.
const INFO_F64: [&str; 10] = [
    "progress",
    "energy_step",
    "reward_progress",
    "reward_energy",
    "reward_fall",
    "reward_alive",
    "distance",
    "x_position",
    "energy",
    "cost_of_transport",
];

/// A step's outputs as fresh numpy arrays, allocated before the step and filled by the worker
/// threads ([`ColumnSink`]), each range of envs right after it was stepped: no serial pass over
/// the outputs after the step, whose memory the other threads' caches hold.
struct StepArrays<'py> {
    obs: Bound<'py, numpy::PyArray2<f32>>,
    reward: Bound<'py, numpy::PyArray1<f64>>,
    terminated: Bound<'py, numpy::PyArray1<bool>>,
    /// [`INFO_F64`], then t.
    f: Vec<Bound<'py, numpy::PyArray1<f64>>>,
    failure: Bound<'py, numpy::PyArray1<u8>>,
    n_events: Bound<'py, numpy::PyArray1<u32>>,
    support: Bound<'py, numpy::PyArray1<u8>>,
    q: Bound<'py, numpy::PyArray2<f64>>,
    qd: Bound<'py, numpy::PyArray2<f64>>,
    feet: Bound<'py, numpy::PyArray2<u8>>,
}

/// The memory of [`StepArrays`], lent to the workers by disjoint ranges of envs.
struct ColumnSink<'a> {
    reward: Shared<'a, f64>,
    terminated: Shared<'a, bool>,
    f: Vec<Shared<'a, f64>>,
    failure: Shared<'a, u8>,
    n_events: Shared<'a, u32>,
    support: Shared<'a, u8>,
    q: Shared<'a, f64>,
    qd: Shared<'a, f64>,
    feet: Shared<'a, u8>,
}

impl<'py> StepArrays<'py> {
    fn new(py: Python<'py>, n: usize, od: usize) -> Self {
        use numpy::{PyArray1, PyArray2};
        Self {
            obs: PyArray2::zeros(py, [n, od], false),
            reward: PyArray1::zeros(py, n, false),
            terminated: PyArray1::zeros(py, n, false),
            f: (0..=INFO_F64.len())
                .map(|_| PyArray1::zeros(py, n, false))
                .collect(),
            failure: PyArray1::zeros(py, n, false),
            n_events: PyArray1::zeros(py, n, false),
            support: PyArray1::zeros(py, n, false),
            q: PyArray2::zeros(py, [n, 5], false),
            qd: PyArray2::zeros(py, [n, 5], false),
            feet: PyArray2::zeros(py, [n, 2], false),
        }
    }

    /// The observations' memory and the sink of the other outputs.
    ///
    /// # Safety
    /// The arrays are fresh (no other reference to them exists) while the slices live.
    unsafe fn lend(&mut self) -> (&mut [f32], ColumnSink<'_>) {
        /// # Safety
        /// As [`StepArrays::lend`].
        #[allow(clippy::mut_from_ref)]
        unsafe fn mem<'b, T: numpy::Element, D: numpy::ndarray::Dimension>(
            a: &'b Bound<'_, numpy::PyArray<T, D>>,
        ) -> &'b mut [T] {
            // SAFETY: a fresh C-contiguous array (`new`), not yet handed to Python.
            unsafe { a.as_slice_mut().expect("fresh") }
        }
        // SAFETY: as above, for every array.
        unsafe {
            (
                mem(&self.obs),
                ColumnSink {
                    reward: Shared::new(mem(&self.reward)),
                    terminated: Shared::new(mem(&self.terminated)),
                    f: self.f.iter().map(|c| Shared::new(mem(c))).collect(),
                    failure: Shared::new(mem(&self.failure)),
                    n_events: Shared::new(mem(&self.n_events)),
                    support: Shared::new(mem(&self.support)),
                    q: Shared::new(mem(&self.q)),
                    qd: Shared::new(mem(&self.qd)),
                    feet: Shared::new(mem(&self.feet)),
                },
            )
        }
    }

    /// The info dict; with `valid`, each entry followed by its
    /// Gymnasium vector mask `_<entry>` (its own copy of `valid`).
    fn info(&self, py: Python<'py>, valid: Option<&[bool]>) -> PyResult<Bound<'py, PyDict>> {
        let info = PyDict::new(py);
        let put = |key: &str, value: &Bound<'py, PyAny>| -> PyResult<()> {
            info.set_item(key, value)?;
            if let Some(v) = valid {
                info.set_item(format!("_{key}"), numpy::PyArray1::from_slice(py, v))?;
            }
            Ok(())
        };
        for (key, column) in INFO_F64.iter().zip(&self.f) {
            put(key, column.as_any())?;
        }
        put("failure", self.failure.as_any())?;
        put("n_events", self.n_events.as_any())?;
        put("support", self.support.as_any())?;
        put("t", self.f[INFO_F64.len()].as_any())?;
        put("q", self.q.as_any())?;
        put("qd", self.qd.as_any())?;
        put("feet", self.feet.as_any())?;
        Ok(info)
    }
}

impl ColumnSink<'_> {
    /// Writes the outputs of envs `r` (on the worker that stepped them).
    fn write(&self, r: Range<usize>, outs: &[StepOut]) {
        // SAFETY: the ranges of one `step_then` are disjoint, each given once; rows of the
        // (N, k) arrays follow them.
        unsafe {
            let (reward, terminated) = (
                self.reward.range(r.clone()),
                self.terminated.range(r.clone()),
            );
            let mut f: [&mut [f64]; 11] = std::array::from_fn(|c| self.f[c].range(r.clone()));
            let (failure, n_events, support) = (
                self.failure.range(r.clone()),
                self.n_events.range(r.clone()),
                self.support.range(r.clone()),
            );
            let q = self.q.range(r.start * 5..r.end * 5);
            let qd = self.qd.range(r.start * 5..r.end * 5);
            let feet = self.feet.range(r.start * 2..r.end * 2);
            for (k, o) in outs.iter().enumerate() {
                reward[k] = o.reward;
                terminated[k] = o.terminated;
                let v = [
                    o.progress,
                    o.energy_step,
                    o.reward_progress,
                    o.reward_energy,
                    o.reward_fall,
                    o.reward_alive,
                    o.distance,
                    o.x_position,
                    o.energy,
                    o.cost_of_transport,
                    o.t,
                ];
                for (c, x) in f.iter_mut().zip(v) {
                    c[k] = x;
                }
                (failure[k], n_events[k], support[k]) = (o.failure, o.n_events, o.support);
                q[5 * k..5 * k + 5].copy_from_slice(&o.q);
                qd[5 * k..5 * k + 5].copy_from_slice(&o.qd);
                feet[2 * k..2 * k + 2].copy_from_slice(&o.feet);
            }
        }
    }
}

/// One env's SB3 info (`stepladder_env.sb3.INFO_KEYS`, then `failure`, "" for none, and the
/// support `mode`) as plain Python values.
fn sb3_info(py: Python<'_>, d: &Bound<'_, PyDict>, o: &StepOut) -> PyResult<()> {
    use pyo3::intern;
    let scalars = [
        (intern!(py, "reward_progress"), o.reward_progress),
        (intern!(py, "reward_energy"), o.reward_energy),
        (intern!(py, "reward_fall"), o.reward_fall),
        (intern!(py, "reward_alive"), o.reward_alive),
        (intern!(py, "progress"), o.progress),
        (intern!(py, "energy_step"), o.energy_step),
        (intern!(py, "distance"), o.distance),
        (intern!(py, "x_position"), o.x_position),
        (intern!(py, "energy"), o.energy),
        (intern!(py, "cost_of_transport"), o.cost_of_transport),
        (intern!(py, "t"), o.t),
    ];
    for (key, value) in scalars {
        d.set_item(key, value)?;
    }
    d.set_item(intern!(py, "n_events"), o.n_events)?;
    let failure = Failure::from_code(o.failure).map_or("", Failure::name);
    d.set_item(intern!(py, "failure"), failure)?;
    d.set_item(intern!(py, "mode"), support_name(o.support))
}

/// The support name of a [`crate::task::support_code`].
fn support_name(code: u8) -> &'static str {
    let foot = |bit: u8| {
        if code & bit != 0 {
            Contact::Stick
        } else {
            Contact::Off
        }
    };
    Mode::new([foot(1), foot(2)]).support_name()
}

/// A caller's (N,) numpy array of `T`, writable, lent to Rust for the call.
fn writable<'py, T: numpy::Element>(
    obj: &Bound<'py, PyAny>,
    n: usize,
    name: &str,
    dtype: &str,
) -> PyResult<numpy::PyReadwriteArray1<'py, T>> {
    let arr = obj
        .cast::<numpy::PyArray1<T>>()
        .map_err(|_| PyTypeError::new_err(format!("`{name}` must be a 1-D {dtype} numpy array")))?;
    let rw = arr
        .try_readwrite()
        .map_err(|_| value_error(format!("`{name}` must be writable (and not borrowed)")))?;
    if rw.len() != n || !rw.is_contiguous() {
        return Err(value_error(format!(
            "`{name}` must be a contiguous array of {n} entries, got {} entries",
            rw.len()
        )));
    }
    Ok(rw)
}

/// (N, 2) contact-state codes of per-env feet.
fn feet_codes<'py>(
    py: Python<'py>,
    feet: impl Iterator<Item = [Contact; 2]>,
) -> Bound<'py, numpy::PyArray2<u8>> {
    flat_rows(py, feet.flat_map(|f| f.map(Contact::code)), 2)
}

fn status_name(s: Option<Failure>) -> &'static str {
    s.map_or("ok", |f| f.name())
}

/// A support name ("A", "B", "DS": the feet on the ground stick) or the contact state of each
/// foot as the events name them, "<A>,<B>" with "off", "stick", "slide+" or "slide-" (e.g.
/// "slide+,stick": A sliding forward, B sticking).
fn support_feet(name: &str) -> PyResult<[Contact; 2]> {
    let bad = || {
        value_error(format!(
            "`mode` entries must be 'A', 'B', 'DS' or '<A>,<B>' with each of off, stick, \
             slide+, slide- (e.g. 'slide+,stick'), got {name:?}"
        ))
    };
    match name {
        "A" => Ok([Contact::Stick, Contact::Off]),
        "B" => Ok([Contact::Off, Contact::Stick]),
        "DS" => Ok([Contact::Stick, Contact::Stick]),
        _ => {
            let (a, b) = name.split_once(',').ok_or_else(bad)?;
            let parse = |s: &str| {
                [0u8, 1, 2, 3]
                    .into_iter()
                    .filter_map(Contact::from_code)
                    .find(|c| c.name() == s.trim())
            };
            let feet = [parse(a).ok_or_else(bad)?, parse(b).ok_or_else(bad)?];
            if !feet.iter().any(|c| c.on_ground()) {
                return Err(value_error(format!(
                    "`mode` {name:?}: at least one foot must be on the ground (no flight phase is modelled)"
                )));
            }
            Ok(feet)
        }
    }
}

/// N walkers driven directly (the control researcher's API).
#[pyclass(module = "stepladder_env._core", name = "Simulator")]
pub struct PySimulator {
    batch: SimBatch,
}

impl PySimulator {
    fn n(&self) -> usize {
        self.batch.sims.len()
    }
}

#[pymethods]
impl PySimulator {
    #[new]
    #[pyo3(signature = (params, num_envs=1, gait="stepladder", contact="coulomb", friction="flag", integrator="dopri5", rtol=1e-8, atol=1e-9, h_max=0.02, rk4_h=0.005, num_threads=None, fall_height=0.4, max_events=64, decorator_mount="hip", zeno_speed=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        params: &Bound<'_, PyAny>,
        num_envs: i64,
        gait: &str,
        contact: &str,
        friction: &str,
        integrator: &str,
        rtol: f64,
        atol: f64,
        h_max: f64,
        rk4_h: f64,
        num_threads: Option<i64>,
        fall_height: f64,
        max_events: i64,
        decorator_mount: &str,
        zeno_speed: Option<f64>,
    ) -> PyResult<Self> {
        let num_envs = count_arg("num_envs", num_envs)?;
        let max_events = count_arg("max_events", max_events)?;
        let per_env: Vec<RustParams> = if let Ok(p) = params.extract::<PyParams>() {
            vec![p.inner; num_envs]
        } else if let Ok(list) = params.extract::<Vec<PyParams>>() {
            if list.len() != num_envs {
                return Err(value_error(format!(
                    "`params`: got {} Params for num_envs = {num_envs}",
                    list.len()
                )));
            }
            list.into_iter().map(|p| p.inner).collect()
        } else {
            return Err(PyTypeError::new_err(
                "`params` must be a Params or a list of num_envs Params",
            ));
        };
        if !(fall_height.is_finite() && (0.0..1.0).contains(&fall_height)) {
            return Err(value_error(format!(
                "`fall_height` must be in [0, 1), got {fall_height}"
            )));
        }
        let def = ModelOptions::default();
        let zeno_speed = zeno_speed.unwrap_or(def.zeno_speed);
        if !(zeno_speed.is_finite() && zeno_speed >= 0.0) {
            return Err(value_error(format!(
                "`zeno_speed` must be a finite speed ≥ 0 [m/s], got {zeno_speed}"
            )));
        }
        let opts = ModelOptions {
            gait: parse_gait(gait)?,
            contact: parse_contact(contact)?,
            friction: parse_friction(friction)?,
            mount: parse_mount(decorator_mount)?,
            fall_height,
            zeno_speed,
            ..def
        };
        let method = parse_method(integrator, rtol, atol, h_max, rk4_h)?;
        let sims = per_env
            .into_iter()
            .map(|p| {
                let mut s = WalkerSim::new(p, opts, method);
                s.settings.max_events = max_events;
                s
            })
            .collect();
        Ok(Self {
            batch: SimBatch::new(sims, check_threads(num_threads)?),
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.n()
    }

    /// Sets the hybrid state: support mode per env ("A", "B", "DS", or per foot "<A>,<B>" such
    /// as "slide+,stick", a sliding foot with the sign of its tangential velocity), extended q
    /// and q̇ (N, 5).
    #[pyo3(signature = (mode, q, qd, t=0.0))]
    fn set_state(
        &mut self,
        mode: &Bound<'_, PyAny>,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
        t: f64,
    ) -> PyResult<()> {
        let n = self.n();
        let modes: Vec<String> = if let Ok(s) = mode.extract::<String>() {
            vec![s; n]
        } else {
            mode.extract().map_err(|_| {
                PyTypeError::new_err("`mode` must be a string or a sequence of strings")
            })?
        };
        if modes.len() != n {
            return Err(value_error(format!(
                "`mode` must have {n} entries, got {}",
                modes.len()
            )));
        }
        let feet: Vec<[Contact; 2]> = modes
            .iter()
            .map(|m| support_feet(m))
            .collect::<PyResult<_>>()?;
        let (q, _) = f64_array(q, "q", &[Some(n), Some(5)])?;
        let (qd, _) = f64_array(qd, "qd", &[Some(n), Some(5)])?;
        if !t.is_finite() {
            return Err(value_error("`t` must be finite"));
        }
        // A sliding foot must move the way its state says (after the projection onto the
        // contact constraints), else nothing is changed: with one declared, set copies first.
        let sliding = feet
            .iter()
            .flatten()
            .any(|c| matches!(c, Contact::Slide(_)));
        let mut trials = if sliding {
            self.batch.sims.clone()
        } else {
            std::mem::take(&mut self.batch.sims)
        };
        for (i, s) in trials.iter_mut().enumerate() {
            let qi = Vector5::from_row_slice(&q[5 * i..5 * i + 5]);
            let qdi = Vector5::from_row_slice(&qd[5 * i..5 * i + 5]);
            s.set_state(feet[i], &qi, &qdi, t);
            let ang = Angles::of(&s.q());
            for (k, name) in ["A", "B"].iter().enumerate() {
                if let Contact::Slide(dir) = feet[i][k] {
                    let w = &s.walker;
                    let vt = foot_velocity(&w.params, &w.ground, &ang, &s.qd(), k)[0];
                    if vt * f64::from(dir) < -SLIDE_DIRECTION_TOL {
                        return Err(value_error(format!(
                            "env {i}: foot {name} is declared sliding {} but moves at {vt:.3e} m/s \
                             along the slope: give its slip direction (slide+ / slide-)",
                            if dir > 0 { "forward (slide+)" } else { "backward (slide-)" }
                        )));
                    }
                }
            }
        }
        self.batch.sims = trials;
        Ok(())
    }

    /// θ3(t) = offset + ρ(t) Σ_k amp_k sin(omega_k t + phase_k): (N,), (N, K) × 3, K ≤ 8;
    /// ρ ramps the oscillation in over [0, ramp] s of simulation time (quintic smoothstep).
    #[pyo3(signature = (offset, amp, omega, phase, ramp=0.0))]
    fn set_decorator_fourier(
        &mut self,
        offset: &Bound<'_, PyAny>,
        amp: &Bound<'_, PyAny>,
        omega: &Bound<'_, PyAny>,
        phase: &Bound<'_, PyAny>,
        ramp: f64,
    ) -> PyResult<()> {
        if !(ramp.is_finite() && ramp >= 0.0) {
            return Err(value_error(format!(
                "`ramp` must be a finite time ≥ 0 [s], got {ramp}"
            )));
        }
        let n = self.n();
        let (off, _) = f64_array(offset, "offset", &[Some(n)])?;
        let (a, dims) = f64_array(amp, "amp", &[Some(n), None])?;
        let k = dims[1];
        if k > MAX_HARMONICS {
            return Err(value_error(format!(
                "`amp`: at most {MAX_HARMONICS} harmonics, got {k}"
            )));
        }
        let (w, _) = f64_array(omega, "omega", &[Some(n), Some(k)])?;
        let (ph, _) = f64_array(phase, "phase", &[Some(n), Some(k)])?;
        for (i, s) in self.batch.sims.iter_mut().enumerate() {
            let r = k * i..k * (i + 1);
            s.set_decorator(
                Decorator::fourier(off[i], &a[r.clone()], &w[r.clone()], &ph[r]).with_ramp(ramp),
            );
        }
        Ok(())
    }

    /// Critically damped tracking of `target` (N,) [rad] with bandwidth `omega` [rad/s].
    #[pyo3(signature = (target, omega=15.0))]
    fn set_decorator_target(&mut self, target: &Bound<'_, PyAny>, omega: f64) -> PyResult<()> {
        let (tg, _) = f64_array(target, "target", &[Some(self.n())])?;
        if !(omega.is_finite() && omega > 0.0) {
            return Err(value_error(format!(
                "`omega` must be finite and > 0, got {omega}"
            )));
        }
        for (s, t) in self.batch.sims.iter_mut().zip(tg) {
            s.set_decorator(Decorator::Track { target: t, omega });
        }
        Ok(())
    }

    /// θ̈3 commanded directly (N,) [rad/s²].
    fn set_decorator_accel(&mut self, accel: &Bound<'_, PyAny>) -> PyResult<()> {
        let (ac, _) = f64_array(accel, "accel", &[Some(self.n())])?;
        for (s, v) in self.batch.sims.iter_mut().zip(ac) {
            s.set_decorator(Decorator::Accel { value: v });
        }
        Ok(())
    }

    /// A world-frame hip impulse P (N, 2) [N s] at the current time.
    #[pyo3(name = "apply_hip_impulse")]
    fn py_apply_hip_impulse(&mut self, py: Python<'_>, impulse: &Bound<'_, PyAny>) -> PyResult<()> {
        let (p, _) = f64_array(impulse, "P", &[Some(self.n()), Some(2)])?;
        let pairs: Vec<[f64; 2]> = p.chunks(2).map(|c| [c[0], c[1]]).collect();
        let batch = &mut self.batch;
        py.detach(|| batch.apply_hip_impulse(&pairs));
        Ok(())
    }

    /// Advances every env by `duration` seconds through all events; with
    /// `until="touchdown"` each env stops right after its first touchdown (at most `duration`).
    #[pyo3(signature = (duration, until=None))]
    fn advance(&mut self, py: Python<'_>, duration: f64, until: Option<&str>) -> PyResult<()> {
        if !(duration.is_finite() && (0.0..=MAX_ADVANCE).contains(&duration)) {
            return Err(value_error(format!(
                "`duration` must be in [0, {MAX_ADVANCE:e}] s, got {duration}"
            )));
        }
        let until = match until {
            None => None,
            Some("touchdown") => Some(EventKind::Touchdown),
            Some(other) => {
                return Err(value_error(format!(
                    "`until` must be None or 'touchdown', got {other:?}"
                )))
            }
        };
        let batch = &mut self.batch;
        py.detach(|| batch.advance_until(duration, until));
        Ok(())
    }

    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        Array1::from_iter(self.batch.sims.iter().map(|s| s.z.t)).into_pyarray(py)
    }

    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        rows5(py, self.batch.sims.iter().map(|s| s.q()))
    }

    #[getter]
    fn qd<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        rows5(py, self.batch.sims.iter().map(|s| s.qd()))
    }

    /// Support mode per env: "A", "B", "DS" or "flight".
    #[getter]
    fn mode(&self) -> Vec<&'static str> {
        self.batch
            .sims
            .iter()
            .map(|s| s.z.mode.support_name())
            .collect()
    }

    /// Contact state codes (N, 2): 0 off, 1 stick, 2 slide+, 3 slide−.
    #[getter]
    fn feet<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<u8>> {
        feet_codes(py, self.batch.sims.iter().map(|s| s.z.mode.feet))
    }

    /// "ok" or the failure name (MODEL.md §4).
    #[getter]
    fn status(&self) -> Vec<&'static str> {
        self.batch
            .sims
            .iter()
            .map(|s| status_name(s.status))
            .collect()
    }

    /// Events of the last call to advance/apply_hip_impulse, per env.
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for s in &self.batch.sims {
            let l = PyList::empty(py);
            for e in &s.events {
                l.append(event_dict(py, e)?)?;
            }
            out.append(l)?;
        }
        Ok(out)
    }

    /// Kinetic and potential energy and the ledger, each (N,) [J].
    fn energy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let es: Vec<_> = self.batch.sims.iter().map(|s| s.energy()).collect();
        let d = PyDict::new(py);
        let col = |f: &dyn Fn(&crate::sim::Energy) -> f64| {
            Array1::from_iter(es.iter().map(f)).into_pyarray(py)
        };
        d.set_item("kinetic", col(&|e| e.kinetic))?;
        d.set_item("potential", col(&|e| e.potential))?;
        d.set_item("drive_work", col(&|e| e.ledger.drive_work))?;
        d.set_item("drive_work_abs", col(&|e| e.ledger.drive_work_abs))?;
        d.set_item("hip_work", col(&|e| e.ledger.hip_work))?;
        d.set_item("hip_work_abs", col(&|e| e.ledger.hip_work_abs))?;
        d.set_item("friction_loss", col(&|e| e.ledger.friction_loss))?;
        d.set_item("impact_loss", col(&|e| e.ledger.impact_loss))?;
        Ok(d)
    }

    /// Contact forces (λ_t, λ_n) per foot at the current state, (N, 2, 2) [N].
    fn contact_forces<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray3<f64>> {
        let v: Vec<f64> = self
            .batch
            .sims
            .iter()
            .flat_map(|s| {
                let f = s.contact_forces();
                [f[0][0], f[0][1], f[1][0], f[1][1]]
            })
            .collect();
        Array3::from_shape_vec((self.n(), 2, 2), v)
            .expect("shape")
            .into_pyarray(py)
    }
}

const CONFIG_KEYS: [&str; 33] = [
    "preset",
    "params",
    "actuation",
    "init",
    "gait",
    "contact",
    "friction",
    "decorator_mount",
    "control_dt",
    "impulse_max",
    "theta3_max",
    "drive_omega",
    "decorator_action",
    "feedforward",
    "accel_max",
    "stance_half_angle",
    "reset_noise",
    "w_progress",
    "w_energy",
    "w_fall",
    "w_alive",
    "fall_height",
    "integrator",
    "rtol",
    "atol",
    "h_max",
    "rk4_h",
    "max_events",
    "decision",
    "max_stride_time",
    "stepper",
    "residual_max",
    "max_cycle_time",
];

fn get_f64(d: &Bound<'_, PyDict>, key: &str, default: f64) -> PyResult<f64> {
    match d.get_item(key)? {
        None => Ok(default),
        Some(v) if v.is_instance_of::<pyo3::types::PyBool>() => Err(PyTypeError::new_err(format!(
            "config `{key}` must be a real number, got bool"
        ))),
        Some(v) => v
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("config `{key}` must be a real number"))),
    }
}

fn get_str(d: &Bound<'_, PyDict>, key: &str, default: &str) -> PyResult<String> {
    match d.get_item(key)? {
        None => Ok(default.to_string()),
        Some(v) => v
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("config `{key}` must be a string"))),
    }
}

fn parse_task_config(d: &Bound<'_, PyDict>) -> PyResult<TaskConfig> {
    for (k, _) in d.iter() {
        let key: String = k
            .extract()
            .map_err(|_| PyTypeError::new_err("config keys must be strings"))?;
        if !CONFIG_KEYS.contains(&key.as_str()) {
            return Err(value_error(format!(
                "unknown config key `{key}`; keys are {}",
                CONFIG_KEYS.join(", ")
            )));
        }
    }
    let def = TaskConfig::default();
    let actuation = match get_str(d, "actuation", "impulse")?.as_str() {
        "impulse" => Actuation::Impulse,
        "decorator" => Actuation::Decorator,
        other => {
            return Err(value_error(format!(
                "config `actuation` must be 'impulse' or 'decorator', got {other:?}"
            )))
        }
    };
    let base = match d.get_item("preset")? {
        None => match actuation {
            Actuation::Impulse => RustParams::stepladder().without_decorator(),
            Actuation::Decorator => RustParams::stepladder(),
        },
        Some(v) => {
            let name: String = v
                .extract()
                .map_err(|_| PyTypeError::new_err("config `preset` must be a string"))?;
            let p = RustParams::preset(&name).ok_or_else(|| {
                value_error(format!(
                    "config `preset`: unknown preset {name:?}; presets are {}",
                    PRESETS.join(", ")
                ))
            })?;
            // The impulse task is the 4-DOF model (MODEL.md §5): a preset's decorator is
            // dropped; a held decorator can still be had through explicit `params`.
            match actuation {
                Actuation::Impulse => p.without_decorator(),
                Actuation::Decorator => p,
            }
        }
    };
    let params = match d.get_item("params")? {
        None => apply_fields(base, None)?,
        Some(v) if v.is_none() => apply_fields(base, None)?,
        Some(v) => {
            let pd = v.cast_into::<PyDict>().map_err(|_| {
                PyTypeError::new_err("config `params` must be a dict of parameter overrides")
            })?;
            apply_fields(base, Some(&pd))?
        }
    };
    let init = match get_str(d, "init", "stand")?.as_str() {
        "stand" => Init::Stand,
        "goswami" => Init::Goswami,
        other => {
            return Err(value_error(format!(
                "config `init` must be 'stand' or 'goswami', got {other:?}"
            )))
        }
    };
    let decorator_action = match get_str(d, "decorator_action", "target")?.as_str() {
        "target" => DecoratorAction::Target,
        "accel" => DecoratorAction::Accel,
        "residual" => DecoratorAction::Residual,
        other => {
            return Err(value_error(format!(
                "config `decorator_action` must be 'target', 'accel' or 'residual', got {other:?}"
            )))
        }
    };
    let feedforward = parse_feedforward(d)?;
    let (rtol, atol, h_max, rk4_h) = match def.method {
        Method::Dopri5 { rtol, atol, h_max } | Method::Dop853 { rtol, atol, h_max } => {
            (rtol, atol, h_max, 0.005)
        }
        Method::Rk4 { h } => (1e-8, 1e-9, 0.02, h),
    };
    let default_integrator = match def.method {
        Method::Dopri5 { .. } => "dopri5",
        Method::Dop853 { .. } => "dop853",
        Method::Rk4 { .. } => "rk4",
    };
    let method = parse_method(
        &get_str(d, "integrator", default_integrator)?,
        get_f64(d, "rtol", rtol)?,
        get_f64(d, "atol", atol)?,
        get_f64(d, "h_max", h_max)?,
        get_f64(d, "rk4_h", rk4_h)?,
    )?;
    let max_events = get_f64(d, "max_events", def.max_events as f64)?;
    if !((1.0..=1e6).contains(&max_events) && max_events.fract() == 0.0) {
        return Err(value_error(format!(
            "config `max_events` must be an integer in [1, 1e6], got {max_events}"
        )));
    }
    let cfg = TaskConfig {
        params,
        model: ModelOptions {
            gait: parse_gait(&get_str(d, "gait", "stepladder")?)?,
            contact: parse_contact(&get_str(d, "contact", "coulomb")?)?,
            friction: parse_friction(&get_str(d, "friction", "flag")?)?,
            mount: parse_mount(&get_str(d, "decorator_mount", def.model.mount.name())?)?,
            fall_height: get_f64(d, "fall_height", def.model.fall_height)?,
            ..def.model
        },
        method,
        actuation,
        init,
        control_dt: get_f64(d, "control_dt", def.control_dt)?,
        impulse_max: get_f64(d, "impulse_max", def.impulse_max)?,
        theta3_max: get_f64(d, "theta3_max", def.theta3_max)?,
        drive_omega: get_f64(d, "drive_omega", def.drive_omega)?,
        decorator_action,
        accel_max: get_f64(d, "accel_max", def.accel_max)?,
        feedforward,
        stance_half_angle: get_f64(d, "stance_half_angle", def.stance_half_angle)?,
        reset_noise: get_f64(d, "reset_noise", def.reset_noise)?,
        weights: crate::task::RewardWeights {
            progress: get_f64(d, "w_progress", def.weights.progress)?,
            energy: get_f64(d, "w_energy", def.weights.energy)?,
            fall: get_f64(d, "w_fall", def.weights.fall)?,
            alive: get_f64(d, "w_alive", def.weights.alive)?,
        },
        max_events: max_events as usize,
        decision: match get_str(d, "decision", "clock")?.as_str() {
            "clock" => Decision::Clock,
            "touchdown" => Decision::Touchdown,
            "cycle" => Decision::Cycle,
            other => {
                return Err(value_error(format!(
                    "config `decision` must be 'clock', 'touchdown' or 'cycle', got {other:?}"
                )))
            }
        },
        max_stride_time: get_f64(d, "max_stride_time", def.max_stride_time)?,
        stepper: parse_stepper(d, &def.stepper)?,
    };
    cfg.validate().map_err(|e| value_error(e.to_string()))?;
    Ok(cfg)
}

/// Config `stepper` (a dict: `targets` [rad] ×6, `settle` [s] ×2, `lift_timeout` [s], `rest`,
/// `gain`, `reference` [rad], `max_correction` [rad]; `stepladder_env.analysis.stepper.Stepper`'s
/// `to_dict()`), with `residual_max` [rad] and `max_cycle_time` [s]: the cycle decision's
/// controller.
fn parse_stepper(d: &Bound<'_, PyDict>, def: &StepperConfig) -> PyResult<StepperConfig> {
    let mut st = StepperConfig {
        residual_max: get_f64(d, "residual_max", def.residual_max)?,
        max_cycle_time: get_f64(d, "max_cycle_time", def.max_cycle_time)?,
        ..*def
    };
    let Some(v) = d.get_item("stepper")? else {
        return Ok(st);
    };
    if v.is_none() {
        return Ok(st);
    }
    const KEYS: [&str; 7] = [
        "targets",
        "settle",
        "lift_timeout",
        "rest",
        "gain",
        "reference",
        "max_correction",
    ];
    let f = v.cast_into::<PyDict>().map_err(|_| {
        PyTypeError::new_err(format!(
            "config `stepper` must be a dict with {}",
            KEYS.join(", ")
        ))
    })?;
    for (k, _) in f.iter() {
        let key: String = k.extract().unwrap_or_default();
        if !KEYS.contains(&key.as_str()) {
            return Err(value_error(format!(
                "config `stepper`: unknown key {key:?}; keys are {}",
                KEYS.join(", ")
            )));
        }
    }
    let array = |key: &str, out: &mut [f64]| -> PyResult<()> {
        if let Some(v) = f.get_item(key)? {
            let list: Vec<f64> = v.extract().map_err(|_| {
                PyTypeError::new_err(format!("config `stepper.{key}` must be a list of numbers"))
            })?;
            if list.len() != out.len() {
                return Err(value_error(format!(
                    "config `stepper.{key}` must have {} entries, got {}",
                    out.len(),
                    list.len()
                )));
            }
            out.copy_from_slice(&list);
        }
        Ok(())
    };
    array("targets", &mut st.targets)?;
    array("settle", &mut st.settle)?;
    st.lift_timeout = get_f64(&f, "lift_timeout", st.lift_timeout)?;
    st.gain = get_f64(&f, "gain", st.gain)?;
    st.reference = get_f64(&f, "reference", st.reference)?;
    st.max_correction = get_f64(&f, "max_correction", st.max_correction)?;
    if let Some(v) = f.get_item("rest")? {
        st.rest = v
            .extract()
            .map_err(|_| PyTypeError::new_err("config `stepper.rest` must be a bool"))?;
    }
    Ok(st)
}

/// Config `feedforward`: the residual task's open-loop gait, a dict with `offset` [rad], `amp`
/// [rad], `omega` [rad/s], `phase` [rad] (equal-length lists, ≤ 8 harmonics) and `ramp` [s].
fn parse_feedforward(d: &Bound<'_, PyDict>) -> PyResult<FourierMotion> {
    let Some(v) = d.get_item("feedforward")? else {
        return Ok(FourierMotion::default());
    };
    if v.is_none() {
        return Ok(FourierMotion::default());
    }
    let f = v.cast_into::<PyDict>().map_err(|_| {
        PyTypeError::new_err(
            "config `feedforward` must be a dict with offset, amp, omega, phase, ramp",
        )
    })?;
    for (k, _) in f.iter() {
        let key: String = k.extract().unwrap_or_default();
        if !["offset", "amp", "omega", "phase", "ramp"].contains(&key.as_str()) {
            return Err(value_error(format!(
                "config `feedforward`: unknown key {key:?}; keys are offset, amp, omega, phase, ramp"
            )));
        }
    }
    let list = |key: &str| -> PyResult<Vec<f64>> {
        match f.get_item(key)? {
            None => Ok(Vec::new()),
            Some(v) => v.extract().map_err(|_| {
                PyTypeError::new_err(format!(
                    "config `feedforward.{key}` must be a list of numbers"
                ))
            }),
        }
    };
    let (amp, omega, phase) = (list("amp")?, list("omega")?, list("phase")?);
    if amp.len() > MAX_HARMONICS || omega.len() != amp.len() || phase.len() != amp.len() {
        return Err(value_error(format!(
            "config `feedforward`: amp, omega, phase must have the same length ≤ {MAX_HARMONICS}, got {}, {}, {}",
            amp.len(),
            omega.len(),
            phase.len()
        )));
    }
    let mut m = FourierMotion::new(get_f64(&f, "offset", 0.0)?, &amp, &omega, &phase);
    m.ramp = get_f64(&f, "ramp", 0.0)?;
    Ok(m)
}

fn config_dict<'py>(py: Python<'py>, c: &TaskConfig) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let pd = PyParams { inner: c.params }.to_dict(py)?;
    d.set_item("params", pd)?;
    d.set_item(
        "actuation",
        match c.actuation {
            Actuation::Impulse => "impulse",
            Actuation::Decorator => "decorator",
        },
    )?;
    d.set_item(
        "init",
        match c.init {
            Init::Stand => "stand",
            Init::Goswami => "goswami",
        },
    )?;
    d.set_item(
        "gait",
        match c.model.gait {
            Gait::Stepladder => "stepladder",
            Gait::Compass => "compass",
        },
    )?;
    d.set_item(
        "contact",
        match c.model.contact {
            ContactModel::Coulomb => "coulomb",
            ContactModel::Stick => "stick",
        },
    )?;
    d.set_item(
        "friction",
        match c.model.friction {
            FrictionPolicy::Flag => "flag",
            FrictionPolicy::Fail => "fail",
        },
    )?;
    d.set_item("decorator_mount", c.model.mount.name())?;
    d.set_item("control_dt", c.control_dt)?;
    d.set_item("impulse_max", c.impulse_max)?;
    d.set_item("theta3_max", c.theta3_max)?;
    d.set_item("drive_omega", c.drive_omega)?;
    d.set_item(
        "decorator_action",
        match c.decorator_action {
            DecoratorAction::Target => "target",
            DecoratorAction::Accel => "accel",
            DecoratorAction::Residual => "residual",
        },
    )?;
    let ff = PyDict::new(py);
    let m = &c.feedforward;
    ff.set_item("offset", m.offset)?;
    ff.set_item("amp", m.amp[..m.n].to_vec())?;
    ff.set_item("omega", m.omega[..m.n].to_vec())?;
    ff.set_item("phase", m.phase[..m.n].to_vec())?;
    ff.set_item("ramp", m.ramp)?;
    d.set_item("feedforward", ff)?;
    d.set_item("accel_max", c.accel_max)?;
    d.set_item("stance_half_angle", c.stance_half_angle)?;
    d.set_item("reset_noise", c.reset_noise)?;
    d.set_item("w_progress", c.weights.progress)?;
    d.set_item("w_energy", c.weights.energy)?;
    d.set_item("w_fall", c.weights.fall)?;
    d.set_item("w_alive", c.weights.alive)?;
    d.set_item("fall_height", c.model.fall_height)?;
    match c.method {
        Method::Dopri5 { rtol, atol, h_max } => {
            d.set_item("integrator", "dopri5")?;
            d.set_item("rtol", rtol)?;
            d.set_item("atol", atol)?;
            d.set_item("h_max", h_max)?;
        }
        Method::Dop853 { rtol, atol, h_max } => {
            d.set_item("integrator", "dop853")?;
            d.set_item("rtol", rtol)?;
            d.set_item("atol", atol)?;
            d.set_item("h_max", h_max)?;
        }
        Method::Rk4 { h } => {
            d.set_item("integrator", "rk4")?;
            d.set_item("rk4_h", h)?;
        }
    }
    d.set_item("max_events", c.max_events)?;
    d.set_item(
        "decision",
        match c.decision {
            Decision::Clock => "clock",
            Decision::Touchdown => "touchdown",
            Decision::Cycle => "cycle",
        },
    )?;
    d.set_item("max_stride_time", c.max_stride_time)?;
    let st = PyDict::new(py);
    st.set_item("targets", c.stepper.targets.to_vec())?;
    st.set_item("settle", c.stepper.settle.to_vec())?;
    st.set_item("lift_timeout", c.stepper.lift_timeout)?;
    st.set_item("rest", c.stepper.rest)?;
    st.set_item("gain", c.stepper.gain)?;
    st.set_item("reference", c.stepper.reference)?;
    st.set_item("max_correction", c.stepper.max_correction)?;
    d.set_item("stepper", st)?;
    d.set_item("residual_max", c.stepper.residual_max)?;
    d.set_item("max_cycle_time", c.stepper.max_cycle_time)?;
    Ok(d)
}

/// The RL task for N envs: one Rust call per batch step, GIL released.
#[pyclass(module = "stepladder_env._core", name = "TaskBatch")]
pub struct PyTaskBatch {
    batch: RustTaskBatch,
    obs: Vec<f32>,
    out: Vec<StepOut>,
    seed: u64,
    num_threads: Option<usize>,
    /// Seconds spent in the Rust batch step (GIL released), summed over `step` calls.
    step_seconds: f64,
}

impl PyTaskBatch {
    /// The step of [`crate::episodes::step`] with the caller's arrays checked, the
    /// observations written to `obs` and the other outputs also to `sink`: returns the truncated flags, the reset mask and the observations before
    /// same-step resets.
    #[allow(clippy::type_complexity, clippy::too_many_arguments)]
    fn step_with(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
        elapsed: &Bound<'_, PyAny>,
        pending: &mut [bool],
        max_episode_steps: Option<i64>,
        mode: Autoreset,
        obs: &mut [f32],
        sink: Option<&ColumnSink<'_>>,
    ) -> PyResult<(Vec<bool>, Vec<bool>, Vec<f32>)> {
        let n = self.batch.num_envs();
        if max_episode_steps.is_some_and(|m| m < 1) {
            return Err(value_error("`max_episode_steps` must be >= 1 or None"));
        }
        let (acts, _) = f64_array(
            actions,
            "actions",
            &[Some(n), Some(self.batch.cfg.act_dim())],
        )?;
        let mut elapsed = writable::<i64>(elapsed, n, "elapsed", "int64")?;
        let (mut truncated, mut reset, mut final_obs) = (vec![false; n], vec![false; n], vec![]);
        let ep = Episodes {
            elapsed: elapsed.as_slice_mut().expect("contiguous"),
            pending,
            max_steps: max_episode_steps,
        };
        let eo = EpisodeOut {
            truncated: &mut truncated,
            reset: &mut reset,
            final_obs: &mut final_obs,
        };
        let (batch, out) = (&mut self.batch, &mut self.out);
        let then = |r: Range<usize>, outs: &[StepOut]| {
            if let Some(sink) = sink {
                sink.write(r, outs);
            }
        };
        let t0 = std::time::Instant::now();
        py.detach(|| episodes::step(batch, &acts, mode, ep, obs, out, eo, then));
        self.step_seconds += t0.elapsed().as_secs_f64();
        Ok((truncated, reset, final_obs))
    }

    /// The observations of the last step or reset, (N, obs_dim), a fresh array.
    fn obs_array<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f32>> {
        numpy::PyArray1::from_slice(py, &self.obs)
            .reshape([self.batch.num_envs(), self.batch.cfg.obs_dim()])
            .expect("shape")
    }
}

#[pymethods]
impl PyTaskBatch {
    #[new]
    #[pyo3(signature = (config=None, num_envs=1, seed=0, num_threads=None))]
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyDict>>,
        num_envs: i64,
        seed: i128,
        num_threads: Option<i64>,
    ) -> PyResult<Self> {
        let num_envs = count_arg("num_envs", num_envs)?;
        let seed = u64::try_from(seed).map_err(|_| {
            value_error(format!(
                "`seed` must be an integer in [0, 2^64), got {seed}"
            ))
        })?;
        let cfg = match config {
            Some(d) => parse_task_config(d)?,
            None => parse_task_config(&PyDict::new(py))?,
        };
        let threads = check_threads(num_threads)?;
        let batch = py
            .detach(|| RustTaskBatch::new(cfg, num_envs, seed, threads))
            .map_err(|e| value_error(e.to_string()))?;
        Ok(Self {
            obs: vec![0.0; num_envs * batch.cfg.obs_dim()],
            batch,
            out: vec![StepOut::default(); num_envs],
            seed,
            num_threads: threads,
            step_seconds: 0.0,
        })
    }

    /// Wall seconds spent in the Rust batch step (the GIL released), summed over all `step`
    /// calls: what a Python caller's time per step is compared against to get its overhead
    /// in the same calls (`benchmarks/`).
    #[getter]
    fn step_seconds(&self) -> f64 {
        self.step_seconds
    }

    /// Flow evaluations of the integrator so far, summed over the envs (the cost measure of the
    /// benchmarks' drive-bandwidth table: what sets an env step's price, machine-independent).
    #[getter]
    fn flow_evaluations(&self) -> u64 {
        self.batch
            .envs
            .iter()
            .map(|e| e.sim.integrator.evaluations)
            .sum()
    }

    /// Bit-exact snapshot of every env, (N, SNAPSHOT_WORDS) uint64: restoring it with
    /// `set_state` continues each env bit-for-bit (same config required).
    fn get_state<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<u64>> {
        let n = self.batch.num_envs();
        let mut words = vec![0u64; n * SNAPSHOT_WORDS];
        for (env, out) in self.batch.envs.iter().zip(words.chunks_mut(SNAPSHOT_WORDS)) {
            env.snapshot(out);
        }
        Array2::from_shape_vec((n, SNAPSHOT_WORDS), words)
            .expect("shape")
            .into_pyarray(py)
    }

    /// Restores a `get_state` snapshot. All envs or none: the batch is unchanged on error.
    fn set_state(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.batch.num_envs();
        let arr = state
            .cast::<numpy::PyArray2<u64>>()
            .map_err(|_| PyTypeError::new_err("`state` must be a uint64 array from get_state()"))?;
        let ro = arr.readonly();
        if ro.shape() != [n, SNAPSHOT_WORDS] {
            return Err(value_error(format!(
                "`state` must have shape ({n}, {SNAPSHOT_WORDS}), got {:?}",
                ro.shape()
            )));
        }
        let words = ro.as_array().iter().copied().collect::<Vec<u64>>();
        let mut envs = self.batch.envs.clone();
        for (i, (env, w)) in envs
            .iter_mut()
            .zip(words.chunks(SNAPSHOT_WORDS))
            .enumerate()
        {
            env.restore(w)
                .map_err(|e| value_error(format!("`state` row {i}: {e}")))?;
        }
        self.batch.envs = envs;
        Ok(())
    }

    /// The current observation of every env (a fresh array).
    fn observe<'py>(&mut self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f32>> {
        let od = self.batch.cfg.obs_dim();
        for (env, o) in self.batch.envs.iter().zip(self.obs.chunks_mut(od)) {
            env.observe(o);
        }
        self.obs_array(py)
    }

    /// Time per env (N,) [s].
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        Array1::from_iter(self.batch.envs.iter().map(|e| e.sim.z.t)).into_pyarray(py)
    }

    /// Extended coordinates (xA, yA, θ1, θ2, θ3) per env (N, 5).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        rows5(py, self.batch.envs.iter().map(|e| e.sim.q()))
    }

    /// Their rates (N, 5).
    #[getter]
    fn qd<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        rows5(py, self.batch.envs.iter().map(|e| e.sim.qd()))
    }

    /// Contact state codes (N, 2): 0 off, 1 stick, 2 slide+, 3 slide−.
    #[getter]
    fn feet<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<u8>> {
        feet_codes(py, self.batch.envs.iter().map(|e| e.sim.z.mode.feet))
    }

    /// Support mode per env: "A", "B", "DS" or "flight".
    #[getter]
    fn mode(&self) -> Vec<&'static str> {
        self.batch
            .envs
            .iter()
            .map(|e| e.sim.z.mode.support_name())
            .collect()
    }

    /// Pickling: config, size, seed, threads, then the bit-exact state.
    #[allow(clippy::type_complexity)]
    fn __getnewargs__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyDict>, usize, u64, Option<usize>)> {
        Ok((
            config_dict(py, &self.batch.cfg)?,
            self.batch.num_envs(),
            self.seed,
            self.num_threads,
        ))
    }

    fn __getstate__<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<u64>> {
        self.get_state(py)
    }

    fn __setstate__(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        self.set_state(state)
    }

    /// The default config (every key, resolved).
    #[staticmethod]
    fn default_config(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        config_dict(py, &parse_task_config(&PyDict::new(py))?)
    }

    /// The resolved config of this batch.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        config_dict(py, &self.batch.cfg)
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.batch.num_envs()
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.batch.cfg.obs_dim()
    }

    #[getter]
    fn act_dim(&self) -> usize {
        self.batch.cfg.act_dim()
    }

    #[getter]
    fn obs_names(&self) -> Vec<&'static str> {
        self.batch.cfg.obs_names()
    }

    /// Resets the masked envs (all if None), reseeding those given seeds (N,) uint64.
    #[pyo3(signature = (seeds=None, mask=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<&Bound<'py, PyAny>>,
        mask: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f32>>> {
        let n = self.batch.num_envs();
        let seeds: Option<Vec<u64>> = match seeds {
            None => None,
            Some(s) if s.is_none() => None,
            Some(s) => {
                let v: Vec<i128> = s
                    .call_method0("tolist")
                    .and_then(|l| l.extract())
                    .or_else(|_| s.extract())
                    .map_err(|_| {
                        PyTypeError::new_err("`seeds` must be a sequence of non-negative integers")
                    })?;
                if v.len() != n {
                    return Err(value_error(format!(
                        "`seeds` must have {n} entries, got {}",
                        v.len()
                    )));
                }
                Some(
                    v.into_iter()
                        .map(|x| {
                            u64::try_from(x).map_err(|_| {
                                value_error(format!(
                                    "`seeds` entries must be in [0, 2^64), got {x}"
                                ))
                            })
                        })
                        .collect::<PyResult<_>>()?,
                )
            }
        };
        let mask = bool_mask(py, mask, n, "mask")?;
        let (batch, obs) = (&mut self.batch, &mut self.obs);
        py.detach(|| batch.reset(seeds.as_deref(), mask.as_deref(), obs));
        Ok(self.obs_array(py))
    }

    /// One control step of every env. Actions (N, act_dim) are clipped to [−1, 1].
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, numpy::PyArray2<f32>>,
        Bound<'py, numpy::PyArray1<f64>>,
        Bound<'py, numpy::PyArray1<bool>>,
        Bound<'py, PyDict>,
    )> {
        let n = self.batch.num_envs();
        let act_dim = self.batch.cfg.act_dim();
        let (acts, _) = f64_array(actions, "actions", &[Some(n), Some(act_dim)])?;
        let mut arrays = StepArrays::new(py, n, self.batch.cfg.obs_dim());
        {
            // SAFETY: the arrays are fresh; the slices end with this block.
            let (obs, sink) = unsafe { arrays.lend() };
            let (batch, out) = (&mut self.batch, &mut self.out);
            let t0 = std::time::Instant::now();
            py.detach(|| batch.step_then(&acts, None, obs, out, |r, o| sink.write(r, o)));
            self.step_seconds += t0.elapsed().as_secs_f64();
        }
        let info = arrays.info(py, None)?;
        Ok((arrays.obs, arrays.reward, arrays.terminated, info))
    }

    /// One control step with a vector env's episode bookkeeping (`crate::episodes`), in
    /// place of a dozen numpy operations around [`PyTaskBatch::step`]: `elapsed` (N,) int64
    /// (steps since each env's reset) and `pending` (N,) bool (the env ended at the last step)
    /// are the caller's and are updated in place; `max_episode_steps` truncates (None: never);
    /// `autoreset` is Gymnasium's mode name ("NextStep", "SameStep", "Disabled"); `masks` adds
    /// the Gymnasium vector-info mask `_<key>` (the envs not reset in the call) of each entry.
    /// Returns obs, reward, terminated, truncated, info, the (N,) mask of the envs reset in the
    /// call, and for "SameStep" with a reset the observations before the resets (else None).
    #[allow(clippy::type_complexity, clippy::too_many_arguments)]
    #[pyo3(signature = (actions, elapsed, pending, max_episode_steps=None, autoreset="NextStep", masks=false))]
    fn step_episodes<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        elapsed: &Bound<'py, PyAny>,
        pending: &Bound<'py, PyAny>,
        max_episode_steps: Option<i64>,
        autoreset: &str,
        masks: bool,
    ) -> PyResult<(
        Bound<'py, numpy::PyArray2<f32>>,
        Bound<'py, numpy::PyArray1<f64>>,
        Bound<'py, numpy::PyArray1<bool>>,
        Bound<'py, numpy::PyArray1<bool>>,
        Bound<'py, PyDict>,
        Bound<'py, numpy::PyArray1<bool>>,
        Option<Bound<'py, numpy::PyArray2<f32>>>,
    )> {
        let n = self.batch.num_envs();
        let od = self.batch.cfg.obs_dim();
        let mode = Autoreset::from_name(autoreset).ok_or_else(|| {
            value_error(format!(
                "`autoreset` must be 'NextStep', 'SameStep' or 'Disabled', got {autoreset:?}"
            ))
        })?;
        let mut pending = writable::<bool>(pending, n, "pending", "bool")?;
        let pending = pending.as_slice_mut().expect("contiguous");
        let mut arrays = StepArrays::new(py, n, od);
        // SAFETY: the arrays are fresh; the slices end with this call's step.
        let (obs, sink) = unsafe { arrays.lend() };
        let (truncated, reset, final_obs) = self.step_with(
            py,
            actions,
            elapsed,
            pending,
            max_episode_steps,
            mode,
            obs,
            Some(&sink),
        )?;
        drop(sink);
        let valid: Option<Vec<bool>> = masks.then(|| reset.iter().map(|r| !r).collect());
        let info = arrays.info(py, valid.as_deref())?;
        let final_obs = (!final_obs.is_empty()).then(|| {
            Array2::from_shape_vec((n, od), final_obs)
                .expect("shape")
                .into_pyarray(py)
        });
        Ok((
            arrays.obs,
            arrays.reward,
            arrays.terminated,
            numpy::PyArray1::from_vec(py, truncated),
            info,
            numpy::PyArray1::from_vec(py, reset),
            final_obs,
        ))
    }

    /// One control step as an SB3 VecEnv's `step_wait` returns it, the same-step resets and
    /// the time limit included (`elapsed` as for [`PyTaskBatch::step_episodes`]): obs (the
    /// first of the next episode where one ended), float32 rewards, dones, and one info dict
    /// per env: the step's scalar entries (`failure` and the support `mode` as names), and for
    /// an env that ended `terminal_observation` and `TimeLimit.truncated` (the limit, not a
    /// failure, ended it). `info_mode` "lean": the dicts of the envs that did not end are
    /// empty. The step's whole info, as columns: [`PyTaskBatch::step_info`].
    #[allow(clippy::type_complexity)]
    #[pyo3(signature = (actions, elapsed, max_episode_steps=None, info_mode="full"))]
    fn step_sb3<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        elapsed: &Bound<'py, PyAny>,
        max_episode_steps: Option<i64>,
        info_mode: &str,
    ) -> PyResult<(
        Bound<'py, numpy::PyArray2<f32>>,
        Bound<'py, numpy::PyArray1<f32>>,
        Bound<'py, numpy::PyArray1<bool>>,
        Bound<'py, PyList>,
    )> {
        let lean = match info_mode {
            "full" => false,
            "lean" => true,
            _ => {
                return Err(value_error(format!(
                    "`info_mode` must be 'full' or 'lean', got {info_mode:?}"
                )))
            }
        };
        let n = self.batch.num_envs();
        let od = self.batch.cfg.obs_dim();
        let mut pending = vec![false; n];
        let obs = numpy::PyArray2::<f32>::zeros(py, [n, od], false);
        // SAFETY: a fresh array; the slice ends with this call's step.
        let obs_mem = unsafe { obs.as_slice_mut().expect("fresh") };
        let (truncated, dones, final_obs) = self.step_with(
            py,
            actions,
            elapsed,
            &mut pending,
            max_episode_steps,
            Autoreset::SameStep,
            obs_mem,
            None,
        )?;
        let infos = PyList::empty(py);
        for (i, o) in self.out.iter().enumerate() {
            let d = PyDict::new(py);
            if !lean || dones[i] {
                sb3_info(py, &d, o)?;
            }
            if dones[i] {
                let row = numpy::PyArray1::from_slice(py, &final_obs[i * od..(i + 1) * od]);
                d.set_item(pyo3::intern!(py, "terminal_observation"), row)?;
                d.set_item(
                    pyo3::intern!(py, "TimeLimit.truncated"),
                    truncated[i] && !o.terminated,
                )?;
            }
            infos.append(d)?;
        }
        let reward: Vec<f32> = self.out.iter().map(|o| o.reward as f32).collect();
        Ok((
            obs,
            numpy::PyArray1::from_vec(py, reward),
            numpy::PyArray1::from_vec(py, dones),
            infos,
        ))
    }

    /// The info of the last step (of any step method), one (N,) or (N, k) array per entry.
    fn step_info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let mut arrays = StepArrays::new(py, self.batch.num_envs(), self.batch.cfg.obs_dim());
        {
            // SAFETY: the arrays are fresh; the slices end with this block.
            let (_, sink) = unsafe { arrays.lend() };
            sink.write(0..self.out.len(), &self.out);
        }
        arrays.info(py, None)
    }

    /// Events of the last step, per env.
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for env in &self.batch.envs {
            let l = PyList::empty(py);
            for e in &env.sim.events {
                l.append(event_dict(py, e)?)?;
            }
            out.append(l)?;
        }
        Ok(out)
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<PyParams>()?;
    m.add_class::<PySimulator>()?;
    m.add_class::<PyTaskBatch>()?;
    m.add("PARAM_FIELDS", PyTuple::new(py, FIELDS)?)?;
    m.add("PRESETS", PyTuple::new(py, PRESETS)?)?;
    let failures = PyDict::new(py);
    for f in Failure::ALL {
        failures.set_item(f as u8, f.name())?;
    }
    m.add("FAILURE_NAMES", failures)?;
    let support = PyDict::new(py);
    for code in 0..4u8 {
        support.set_item(code, support_name(code))?;
    }
    m.add("SUPPORT_NAMES", support)?;
    m.add("OBS_NAMES", PyTuple::new(py, OBS_NAMES)?)?;
    m.add("SNAPSHOT_WORDS", SNAPSHOT_WORDS)?;
    let contact = PyDict::new(py);
    for code in 0..4u8 {
        if let Some(c) = Contact::from_code(code) {
            contact.set_item(code, c.name())?;
        }
    }
    m.add("CONTACT_NAMES", contact)?;
    Ok(())
}
