//! `kinfault._kinfault`, the native module of the Python package `kinfault`
//! (`python/kinfault/`, docs/PYTHON.md): the model and its array kinematics, and one entry
//! point that runs a study and returns its JSON document, the CLI's `--json`. Every setting
//! is mapped onto the library's, which validates it; the Python layer only names the keyword
//! arguments and wraps the documents.
//!
//! Angles are radians on this side. Long calls run on a worker thread with the GIL released
//! while this thread polls for Ctrl-C (the library's cancellation token stops the worker)
//! and forwards progress to a Python callback; a panic of the library comes back as a
//! `KinfaultError`, never as a Python `PanicException`.

use kinfault::configurations;
use kinfault::control::{CancelToken, Event, Progress};
use kinfault::criterion::Criterion;
use kinfault::document::{Document, FreeswingReport, SweepReport, WorkspaceReport};
use kinfault::model::{self, Model};
use kinfault::paper::PaperRequest;
use kinfault::settings::{default_step_deg, Method, Mode, PreventionSettings, SamplingOptions, Settings, Task};
use kinfault::strategy::Scenario;
use kinfault::units::AngleUnit;
use kinfault::{Error, JointNumber};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayDyn, PyArrayLikeDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::panic::AssertUnwindSafe;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

pyo3::create_exception!(kinfault, KinfaultError, PyValueError, "Bad input or a failed analysis, with the library's message.");

/// The library's error as Python sees it: Ctrl-C as `KeyboardInterrupt`, the rest as
/// `KinfaultError` with the library's message.
fn py_err(e: Error) -> PyErr {
    match e {
        Error::Cancelled => PyKeyboardInterrupt::new_err("interrupted"),
        e => KinfaultError::new_err(e.to_string()),
    }
}

/// Runs `f`, a panic of the library turned into a `KinfaultError`.
fn guarded<T>(f: impl FnOnce() -> kinfault::Result<T>) -> PyResult<T> {
    match std::panic::catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r.map_err(py_err),
        Err(panic) => Err(panicked(panic)),
    }
}

fn panicked(panic: Box<dyn std::any::Any + Send>) -> PyErr {
    let what = panic.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| panic.downcast_ref::<String>().cloned());
    KinfaultError::new_err(format!("internal error (please report it): {}", what.unwrap_or_else(|| "a panic".into())))
}

/// An arm: a preset, a DH table or a URDF chain, with its locked joints.
#[pyclass(name = "Model", module = "kinfault._kinfault", frozen)]
struct PyModel {
    model: Model,
}

#[pymethods]
impl PyModel {
    /// A preset arm by name (`ssrms`, `ssrms-5m`).
    #[staticmethod]
    fn preset(name: &str) -> PyResult<PyModel> {
        if name.ends_with(".toml") || name.ends_with(".urdf") {
            return Err(KinfaultError::new_err(format!("unknown preset `{name}`: use Model.from_file for a model file")));
        }
        guarded(|| model::load(name, None)).map(|model| PyModel { model })
    }

    /// A DH table (`*.toml`, degrees as in the file) or a URDF chain (`*.urdf`, ending at the
    /// link `tip`, or at the chain's single leaf).
    #[staticmethod]
    #[pyo3(signature = (path, tip = None))]
    fn from_file(path: std::path::PathBuf, tip: Option<&str>) -> PyResult<PyModel> {
        let spec = path.to_string_lossy();
        if !(spec.ends_with(".toml") || spec.ends_with(".urdf")) {
            return Err(KinfaultError::new_err(format!("{spec}: a model file must end in .toml or .urdf")));
        }
        guarded(|| model::load(&spec, tip)).map(|model| PyModel { model })
    }

    /// A DH table as the JSON of the TOML file's fields, angles in radians.
    #[staticmethod]
    fn _from_dh_json(text: &str) -> PyResult<PyModel> {
        guarded(|| model::load_dh_json(text, "from_dh", AngleUnit::Radians)).map(|model| PyModel { model })
    }

    /// The chain as `model show --json` gives it (`ModelSummary`: per moving joint its axis,
    /// origin xyz and roll-pitch-yaw, limits; the locked joints; the tool), degrees.
    fn _summary_json(&self) -> PyResult<String> {
        guarded(|| json(&model::ModelSummary::of(&self.model)))
    }

    /// The arm's name.
    #[getter]
    fn name(&self) -> &str {
        self.model.name()
    }

    /// Moving joints D_f.
    #[getter]
    fn dof(&self) -> usize {
        self.model.dof()
    }

    /// Joints of the chain, locked ones included.
    #[getter]
    fn chain_length(&self) -> usize {
        self.model.chain_len()
    }

    /// Names of the moving joints.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model.joints().iter().map(|j| j.name.clone()).collect()
    }

    /// Chain numbers (from 1) of the moving joints.
    #[getter]
    fn joint_numbers(&self) -> Vec<usize> {
        self.model.joints().iter().map(|j| j.number.get()).collect()
    }

    /// Physical limits of the moving joints, radians, shape (dof, 2).
    #[getter]
    fn limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let flat: Vec<f64> = self.model.joints().iter().flat_map(|j| [j.limits.min, j.limits.max]).collect();
        flat.into_pyarray(py).reshape(vec![self.model.dof(), 2])
    }

    /// Every joint of the chain in chain order: (number, name, locked angle or None).
    fn _locks(&self) -> Vec<(usize, String, Option<f64>)> {
        let mut all: Vec<(usize, String, Option<f64>)> =
            self.model.joints().iter().map(|j| (j.number.get(), j.name.clone(), None)).collect();
        all.extend(self.model.locked().iter().map(|l| (l.number.get(), l.name.clone(), Some(l.angle))));
        all.sort_by_key(|j| j.0);
        all
    }

    /// A new model with the joints of `locks` ({chain number: angle in radians}) locked.
    fn locked(&self, locks: Vec<(usize, f64)>) -> PyResult<PyModel> {
        let locks: Vec<(JointNumber, f64)> = locks.into_iter().map(|(j, a)| (JointNumber(j), a)).collect();
        guarded(|| self.model.locked_all(&locks)).map(|model| PyModel { model })
    }

    /// Tool poses, (..., 4, 4).
    fn fk<'py>(&self, py: Python<'py>, q: PyArrayLikeDyn<'py, f64, AllowTypeChange>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (rows, lead) = self.rows(&q)?;
        let out = py.allow_threads(|| guarded(|| configurations::poses(&self.model, &rows)))?;
        out.into_pyarray(py).reshape([lead, vec![4, 4]].concat())
    }

    /// Geometric Jacobians, (..., 6, dof).
    fn jacobian<'py>(&self, py: Python<'py>, q: PyArrayLikeDyn<'py, f64, AllowTypeChange>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (rows, lead) = self.rows(&q)?;
        let out = py.allow_threads(|| guarded(|| configurations::jacobians(&self.model, &rows)))?;
        out.into_pyarray(py).reshape([lead, vec![6, self.model.dof()]].concat())
    }

    /// σ_min, k, D and w, each of the leading shape of `q`.
    #[pyo3(signature = (q, length = None))]
    fn indices<'py>(
        &self,
        py: Python<'py>,
        q: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
        length: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (rows, lead) = self.rows(&q)?;
        let inv_length = length.map_or(1.0, |l| 1.0 / l);
        let ix = py.allow_threads(|| guarded(|| configurations::indices(&self.model, &rows, inv_length)))?;
        let d = PyDict::new(py);
        for (key, v) in [
            ("sigma_min", ix.min_singular_value),
            ("condition_number", ix.condition_number),
            ("dexterity", ix.dexterity),
            ("manipulability", ix.manipulability),
        ] {
            d.set_item(key, v.into_pyarray(py).reshape(lead.clone())?)?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let locked: Vec<String> = self.model.locked().iter().map(|l| format!("J{}={:.6} rad", l.number, l.angle)).collect();
        let locks = if locked.is_empty() { String::new() } else { format!(", locked {}", locked.join(", ")) };
        format!("kinfault.Model('{}', dof={}{locks})", self.model.name(), self.model.dof())
    }
}

impl PyModel {
    /// `q` as row-major rows of D_f values (a copy, so that no other Python thread can change
    /// them while the GIL is released), and its leading shape: () for (dof,), (n,) for (n, dof).
    fn rows(&self, q: &PyArrayLikeDyn<'_, f64, AllowTypeChange>) -> PyResult<(Vec<f64>, Vec<usize>)> {
        let shape = q.shape().to_vec();
        let dof = self.model.dof();
        let lead = match shape.as_slice() {
            [d] if *d == dof => vec![],
            [n, d] if *d == dof => vec![*n],
            _ => {
                let shown = shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ");
                let shown = if shape.len() == 1 { format!("({shown},)") } else { format!("({shown})") };
                return Err(KinfaultError::new_err(format!(
                    "q: shape {shown}: the model `{}` has {dof} moving joints; expected shape ({dof},) or (n, {dof}), radians",
                    self.model.name()
                )));
            }
        };
        // Non-contiguous arrays (a slice, a transpose) are copied in row-major order.
        let rows = match q.as_slice() {
            Ok(s) if q.is_c_contiguous() => s.to_vec(),
            _ => q.as_array().iter().copied().collect(),
        };
        Ok((rows, lead))
    }
}

/// The keyword arguments of a study; `None` (or a missing key) leaves the library's default.
struct Kw<'a, 'py>(&'a Bound<'py, PyDict>);

impl<'py> Kw<'_, 'py> {
    fn get<T: FromPyObject<'py>>(&self, key: &str) -> PyResult<Option<T>> {
        match self.0.get_item(key)? {
            Some(v) if !v.is_none() => v.extract().map(Some).map_err(|e| {
                let shown = v.repr().map_or_else(|_| "?".to_string(), |r| r.to_string());
                KinfaultError::new_err(format!("{key} = {shown}: {e}"))
            }),
            _ => Ok(None),
        }
    }

    fn need<T: FromPyObject<'py>>(&self, key: &str) -> PyResult<T> {
        self.get(key)?.ok_or_else(|| KinfaultError::new_err(format!("{key}: a value is needed")))
    }

    fn sampling(&self) -> PyResult<SamplingOptions> {
        let d = SamplingOptions::default();
        Ok(SamplingOptions {
            samples: self.get("samples")?.unwrap_or(d.samples),
            seed: self.get("seed")?.unwrap_or(d.seed),
            length: self.get("length")?,
            condition_cap: self.get("condition_cap")?.unwrap_or(d.condition_cap),
            tau_full: self.get("tau_full")?.unwrap_or(d.tau_full),
            tau_partial: self.get("tau_partial")?.unwrap_or(d.tau_partial),
            max_memory_gb: self.get("max_memory")?,
            orientation_error_bars: self.get("orientation_error_bars")?.unwrap_or(d.orientation_error_bars),
            orientation_ik: self.get("orientation_ik")?.unwrap_or(d.orientation_ik),
        })
    }

    /// `step` (radians), else the default Δq of `criterion`.
    fn step(&self, criterion: &Criterion) -> PyResult<f64> {
        Ok(self.get("step")?.unwrap_or_else(|| default_step_deg(criterion).to_radians()))
    }

    /// The CKPI definition: the cost transform and the fluctuation sub-indices, by name (the
    /// CLI's defaults: reciprocal, cv).
    fn ckpi(&self) -> PyResult<(String, String)> {
        Ok((self.get("cost_transform")?.unwrap_or_else(|| "reciprocal".into()), self.get("fluctuation")?.unwrap_or_else(|| "cv".into())))
    }

    fn prevention(&self) -> PyResult<PreventionSettings> {
        let d = PreventionSettings::default();
        Ok(PreventionSettings {
            tolerance: self.get("tolerance")?.unwrap_or(d.tolerance),
            max_iterations: self.get("max_iterations")?.unwrap_or(d.max_iterations),
            ..d
        })
    }

    /// The physical limits with `limits` ({joint: (min, max)}, radians) in place.
    fn ranges(&self, m: &Model) -> PyResult<Vec<kinfault::JointRange>> {
        let mut ranges = m.physical_limits();
        for (j, (min, max)) in self.get::<Vec<(usize, (f64, f64))>>("limits")?.unwrap_or_default() {
            guarded(|| m.set_range(&mut ranges, JointNumber(j), min, max, &format!("limits[{j}]")))?;
        }
        Ok(ranges)
    }
}

/// What the worker last reported, for the polling thread to pass on.
#[derive(Default)]
struct Heard {
    phase: String,
    step: String,
    work: Option<(&'static str, u64, u64)>,
    fresh: bool,
}

/// How often the waiting thread looks for Ctrl-C and progress.
const POLL: Duration = Duration::from_millis(50);

/// Runs `f` on a worker thread with the GIL released, handing it a progress sink and a
/// cancellation token. Meanwhile this thread checks for signals and calls
/// `callback(phase, step, unit, done, total)` with the latest report. On Ctrl-C (or an
/// exception of the callback) the token is cancelled and the exception raised at once: the
/// worker stops at its next chunk of work on its own, and its result is dropped.
fn run_study<T: Send + 'static>(
    py: Python<'_>,
    callback: Option<PyObject>,
    f: impl FnOnce(Progress, CancelToken) -> kinfault::Result<T> + Send + 'static,
) -> PyResult<T> {
    let cancel = CancelToken::new();
    let heard = Arc::new(Mutex::new(Heard::default()));
    let progress = match &callback {
        None => Progress::default(),
        Some(_) => {
            let heard = heard.clone();
            Progress::with_events(move |phase, e| {
                let mut h = heard.lock().unwrap_or_else(|e| e.into_inner());
                match e {
                    Event::Step(step) => (h.phase, h.step) = (phase.to_string(), step.to_string()),
                    Event::Work { unit, done, total } => {
                        h.phase = phase.to_string();
                        h.work = Some((unit, *done, *total));
                    }
                    _ => return,
                }
                h.fresh = true;
            })
        }
    };
    let (tx, mut rx) = std::sync::mpsc::channel();
    let token = cancel.clone();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(AssertUnwindSafe(|| f(progress, token)));
        // Nobody listens any more after an interrupt.
        let _ = tx.send(r);
    });
    loop {
        let waiting = &mut rx;
        match py.allow_threads(move || waiting.recv_timeout(POLL)) {
            Ok(Ok(r)) => return r.map_err(py_err),
            Ok(Err(panic)) => return Err(panicked(panic)),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                return Err(KinfaultError::new_err("internal error: the worker thread vanished"))
            }
        }
        let mut stop = py.check_signals().err();
        if let (None, Some(cb)) = (&stop, &callback) {
            let report = {
                let mut h = heard.lock().unwrap_or_else(|e| e.into_inner());
                std::mem::take(&mut h.fresh).then(|| (h.phase.clone(), h.step.clone(), h.work))
            };
            if let Some((phase, step, work)) = report {
                let (unit, done, total) = work.map_or((None, None, None), |(u, d, t)| (Some(u), Some(d), Some(t)));
                stop = cb.call1(py, (phase, step, unit, done, total)).err();
            }
        }
        if let Some(e) = stop {
            cancel.cancel();
            return Err(e);
        }
    }
}

/// A document as JSON text.
fn json<T: serde::Serialize>(doc: &T) -> kinfault::Result<String> {
    serde_json::to_string(doc).map_err(|e| Error::encoding("the JSON document", e))
}

/// Runs study `study` on `model` with the keyword arguments `kw` (radians); returns its JSON
/// document, as the CLI's `--json` prints it.
#[pyfunction]
#[pyo3(signature = (study, model, kw, progress = None))]
fn run(
    py: Python<'_>,
    study: &str,
    model: Option<PyRef<'_, PyModel>>,
    kw: &Bound<'_, PyDict>,
    progress: Option<PyObject>,
) -> PyResult<String> {
    let kw = Kw(kw);
    let m = || model.as_ref().map(|m| &m.model).ok_or_else(|| KinfaultError::new_err(format!("{study}: a model is needed")));
    // Every keyword is read (and type-checked) here, before the worker starts.
    let sampling = kw.sampling()?;
    let (transform, fluctuation) = kw.ckpi()?;
    let started = Instant::now();
    let seconds = move || started.elapsed().as_secs_f64();
    match study {
        "workspace" => {
            let m = m()?.clone();
            let ranges = kw.ranges(&m)?;
            run_study(py, progress, move |p, c| {
                let s = Settings {
                    cancel: c,
                    ..sampling.settings(
                        kinfault::settings::DEFAULT_STEP_DEG.to_radians(),
                        ("reciprocal", "spread"),
                        p.phase("workspace"),
                    )?
                };
                json(&Document::new("workspace", &m, Some(&s), seconds(), WorkspaceReport::evaluate(&m, &ranges, &s)))
            })
        }
        "sweep" => {
            let m = m()?.clone();
            let (ranges, joint, step) = (kw.ranges(&m)?, JointNumber(kw.need("joint")?), kw.step(&Criterion::CKPI)?);
            run_study(py, progress, move |p, c| {
                let s = Settings { cancel: c, ..sampling.settings(step, (transform.as_str(), fluctuation.as_str()), p)? };
                json(&Document::new("sweep", &m, Some(&s), seconds(), SweepReport::evaluate(&m, &ranges, joint, &s)?))
            })
        }
        "limits" => {
            let m = m()?.clone();
            let task = task(&kw)?;
            let prevention = PreventionSettings {
                method: Method::parse(&kw.get::<String>("method")?.unwrap_or_else(|| "auto".into())).map_err(py_err)?,
                ..kw.prevention()?
            };
            let step = kw.step(&task.criterion)?;
            run_study(py, progress, move |p, c| {
                let s = Settings { cancel: c, ..sampling.settings(step, (transform.as_str(), fluctuation.as_str()), p)? };
                json(&Document::new("limits", &m, Some(&s), seconds(), kinfault::limits::artificial_limits(&m, &task, &prevention, &s)?))
            })
        }
        "freeswing" => {
            let m = m()?.clone();
            let criterion = Criterion::parse(&kw.get::<String>("criterion")?.unwrap_or_else(|| "ckpi".into())).map_err(py_err)?;
            let (joint, stop, step) = (JointNumber(kw.need("joint")?), kw.need::<f64>("stop")?, kw.step(&criterion)?);
            let tie_tolerance = kw.get("tie_tolerance")?.unwrap_or(kinfault::settings::DEFAULT_TIE_TOLERANCE);
            run_study(py, progress, move |p, c| {
                let s = Settings { cancel: c, tie_tolerance, ..sampling.settings(step, (transform.as_str(), fluctuation.as_str()), p)? };
                s.validate()?;
                json(&Document::new("freeswing", &m, Some(&s), seconds(), FreeswingReport::treat(&m, joint, stop, &criterion, &s)?))
            })
        }
        "cope" => {
            let m = m()?.clone();
            let sc = match (kw.get::<std::path::PathBuf>("scenario_file")?, kw.get::<String>("scenario_json")?) {
                (Some(path), _) => {
                    let text = std::fs::read_to_string(&path).map_err(|source| py_err(Error::Io { path: path.clone(), source }))?;
                    guarded(|| Scenario::from_toml(&text, &path, &m))?
                }
                (None, Some(text)) => guarded(|| Scenario::from_json(&text, "scenario", &m, AngleUnit::Radians))?,
                (None, None) => return Err(KinfaultError::new_err("scenario: a scenario file or dict is needed")),
            };
            run_study(py, progress, move |p, c| {
                let s = Settings { cancel: c, ..sampling.settings(sc.step, (transform.as_str(), fluctuation.as_str()), p)? };
                json(&Document::new("cope", &m, Some(&s), seconds(), kinfault::strategy::cope(&m, &sc, &s)?))
            })
        }
        "threshold" => {
            let m = m()?.clone();
            let reqs: Vec<Criterion> =
                kw.need::<Vec<String>>("requirements")?.iter().map(|r| Criterion::parse(r)).collect::<Result<_, _>>().map_err(py_err)?;
            let step = kw.step(&Criterion::CKPI)?;
            run_study(py, progress, move |p, c| {
                let s = Settings { cancel: c, ..sampling.settings(step, (transform.as_str(), fluctuation.as_str()), p)? };
                json(&Document::new("threshold", &m, Some(&s), seconds(), kinfault::planning::derive_ckpi_threshold(&m, &reqs, &s)?))
            })
        }
        "tolerance" => {
            let m = m()?.clone();
            let (task, prevention) = (task(&kw)?, kw.prevention()?);
            let depth = kw.get("depth")?.unwrap_or(1);
            let step = kw.step(&task.criterion)?;
            let out = kw.get::<std::path::PathBuf>("out")?;
            run_study(py, progress, move |p, c| {
                let s = Settings { cancel: c, ..sampling.settings(step, (transform.as_str(), fluctuation.as_str()), p)? };
                // Checked (and locked) before the computation, not after it.
                let dir = out.as_deref().map(kinfault_report::OutputDir::prepare).transpose()?;
                let r = kinfault::planning::tolerance_map(&m, &task, &prevention, depth, &s)?;
                if let Some(dir) = dir {
                    kinfault_report::write_tolerance(&r, m.name(), dir)?;
                }
                json(&Document::new("tolerance", &m, Some(&s), seconds(), r))
            })
        }
        "paper" => {
            let request = PaperRequest {
                study: kw.get("study")?,
                model: kw.get("model")?,
                tip: kw.get("tip")?,
                quick: kw.get("quick")?.unwrap_or(false),
                samples: kw.get("samples")?,
                seed: kw.get("seed")?,
                step: kw.get("step")?,
                ckpi_step: kw.get("ckpi_step")?,
                tolerance_depth: kw.get("tolerance_depth")?,
                cost_transform: kw.get("cost_transform")?,
                fluctuation: kw.get("fluctuation")?,
                max_memory_gb: sampling.max_memory_gb,
                orientation_error_bars: kw.get("orientation_error_bars")?,
                orientation_ik: kw.get("orientation_ik")?,
            };
            let out: std::path::PathBuf = kw.get("out")?.unwrap_or_else(|| "out/paper".into());
            run_study(py, progress, move |p, c| {
                let (m, mut o) = request.resolve()?;
                let dir = kinfault_report::OutputDir::prepare(&out)?;
                (o.settings.progress, o.settings.cancel) = (p, c);
                let r = kinfault::paper::run(&m, &o)?;
                let text = json(&r)?;
                kinfault_report::write_paper(&r, dir)?;
                Ok(text)
            })
        }
        "ik" => {
            use kinfault::document::{IkRequest, DEFAULT_IK_DISTINCT_DEG, DEFAULT_IK_STARTS};
            let m = m()?.clone();
            let (position, rpy) = IkRequest::target_of(&kw.need::<[[f64; 4]; 4]>("pose")?).map_err(py_err)?;
            let request = IkRequest {
                position,
                rpy,
                q0: kw.get("q0")?,
                position_only: kw.get("position_only")?.unwrap_or(false),
                starts: kw.get("starts")?.unwrap_or(DEFAULT_IK_STARTS),
                seed: kw.get("seed")?.unwrap_or(1),
                distinct: kw.get("distinct")?.unwrap_or(DEFAULT_IK_DISTINCT_DEG.to_radians()),
            };
            run_study(py, progress, move |_, _| json(&Document::new("ik", &m, None, seconds(), request.solve(&m)?)))
        }
        other => Err(KinfaultError::new_err(format!("unknown study `{other}`"))),
    }
}

/// Reads and checks the study file `study` and the model it names, as `paper` would before
/// running it (`quick`: its small settings), and runs nothing.
#[pyfunction]
fn _check_paper(study: String, quick: bool) -> PyResult<()> {
    let request = PaperRequest {
        study: Some(study),
        model: None,
        tip: None,
        quick,
        samples: None,
        seed: None,
        step: None,
        ckpi_step: None,
        tolerance_depth: None,
        cost_transform: None,
        fluctuation: None,
        max_memory_gb: None,
        orientation_error_bars: None,
        orientation_ik: None,
    };
    guarded(|| request.resolve().map(|_| ()))
}

fn task(kw: &Kw<'_, '_>) -> PyResult<Task> {
    let criterion = Criterion::parse(&kw.need::<String>("criterion")?).map_err(py_err)?;
    let mode = Mode::parse(&kw.need::<String>("mode")?).map_err(py_err)?;
    Ok(Task::new(criterion, mode))
}

/// The library's defaults, for the Python signatures (angles in radians).
#[pyfunction]
fn defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let (s, p, d) = (SamplingOptions::default(), PreventionSettings::default(), PyDict::new(py));
    d.set_item("samples", s.samples)?;
    d.set_item("seed", s.seed)?;
    d.set_item("condition_cap", s.condition_cap)?;
    d.set_item("tau_full", s.tau_full)?;
    d.set_item("tau_partial", s.tau_partial)?;
    d.set_item("tolerance", p.tolerance)?;
    d.set_item("max_iterations", p.max_iterations)?;
    d.set_item("tie_tolerance", kinfault::settings::DEFAULT_TIE_TOLERANCE)?;
    d.set_item("orientation_ik", s.orientation_ik)?;
    d.set_item("ik_starts", kinfault::document::DEFAULT_IK_STARTS)?;
    d.set_item("ik_distinct", kinfault::document::DEFAULT_IK_DISTINCT_DEG.to_radians())?;
    d.set_item("schema_version", kinfault::units::SCHEMA_VERSION)?;
    Ok(d)
}

#[pymodule]
fn _kinfault(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("KinfaultError", m.py().get_type::<KinfaultError>())?;
    m.add_class::<PyModel>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(defaults, m)?)?;
    m.add_function(wrap_pyfunction!(_check_paper, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
