//! `import skyloop`: a node of your own in Python. The node contract (waits, the start barrier,
//! headers and flags, END, heartbeats) is the runtime's ([`skyloop_runtime::contract`]); this
//! module only turns samples into Python dicts and back, through serde, so that every field
//! name is the Rust type's own.
//!
//! ```python
//! import skyloop
//! node = skyloop.Node()                 # the node the launcher started
//! def step(tick, inputs):               # inputs: {topic: dict, None, or a list of dicts}
//!     return {"attitude_setpoint": {...}, "controller_status": {...}}
//! node.run(step)
//! ```

mod train;

use pyo3::exceptions::{PyKeyError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use pythonize::{depythonize, pythonize};
use skyloop_runtime::contract::{Answer, Contract, Received, Tick, started_run};
use skyloop_runtime::graph::topic_type;
use skyloop_runtime::launch::{Launch, NodeSpec, node_name, report_failure};
use skyloop_runtime::sample::{self, Sample};
use skyloop_types::*;

fn runtime_error(e: anyhow::Error) -> PyErr {
    PyRuntimeError::new_err(format!("{e:#}"))
}

macro_rules! conversions {
    ($($t:ident),*) => {
        /// A sample as a dict of its fields.
        fn to_py<'py>(py: Python<'py>, s: &Sample) -> PyResult<Bound<'py, PyAny>> {
            let any = match s {
                $(Sample::$t(x) => pythonize(py, x),)*
            };
            any.map_err(|e| PyValueError::new_err(e.to_string()))
        }

        /// A dict of fields as a sample of type `ty`.
        fn from_py(ty: &str, d: &Bound<'_, PyAny>) -> PyResult<Sample> {
            $(if ty == skyloop_runtime::type_name::<$t>() {
                return depythonize::<$t>(d)
                    .map(Sample::$t)
                    .map_err(|e| PyValueError::new_err(e.to_string()));
            })*
            Err(PyValueError::new_err(format!("no sample type {ty}")))
        }
    };
}

skyloop_runtime::each_sample!(conversions);

/// What one output becomes in Python: its topic, its type, and its default as a dict, which a
/// step's answer is laid over.
struct Out {
    topic: String,
    ty: &'static str,
    default: Py<PyDict>,
}

/// `base` with the fields of `given` over it, each checked to be one of the sample's; the
/// header likewise, field by field.
fn laid_over<'py>(
    py: Python<'py>,
    out: &Out,
    given: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let base = out.default.bind(py).copy()?;
    let given = given.cast::<PyDict>().map_err(|_| {
        PyValueError::new_err(format!("{}: a sample is a dict of its fields", out.topic))
    })?;
    for (k, v) in given.iter() {
        let Some(field) = base.get_item(&k)? else {
            let fields: Vec<String> = base.keys().iter().map(|k| k.to_string()).collect();
            return Err(PyKeyError::new_err(format!(
                "{} ({}) has no field {k} (fields: {})",
                out.topic,
                sample::short(out.ty),
                fields.join(", ")
            )));
        };
        if let (Ok(header), Ok(h)) = (field.cast::<PyDict>(), v.cast::<PyDict>()) {
            let header = header.copy()?;
            for (hk, hv) in h.iter() {
                if header.get_item(&hk)?.is_none() {
                    return Err(PyKeyError::new_err(format!(
                        "{}: the header has no field {hk}",
                        out.topic
                    )));
                }
                header.set_item(hk, hv)?;
            }
            base.set_item(k, header)?;
        } else {
            base.set_item(k, v)?;
        }
    }
    Ok(base)
}

/// The node the launcher started this process as.
#[pyclass(name = "Node", unsendable)]
pub(crate) struct PyNode {
    pub(crate) launch: Launch,
    run_dir: std::path::PathBuf,
    spec: NodeSpec,
}

#[pymethods]
impl PyNode {
    /// Joins the run: the launch and node name come from the environment the launcher gives.
    #[new]
    fn new() -> PyResult<Self> {
        let (launch, run_dir) = started_run().map_err(runtime_error)?;
        let id = node_name("external");
        let spec = launch
            .node(&id)
            .ok_or_else(|| PyRuntimeError::new_err(format!("the launch has no node {id:?}")))?
            .clone();
        Ok(Self {
            launch,
            run_dir,
            spec,
        })
    }

    /// Its name in the graph.
    #[getter]
    fn id(&self) -> &str {
        &self.spec.id
    }

    /// The run's resolved configuration (gains, vehicle, rates, ...), as `skyloop config` shows it.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pythonize(py, &self.launch.config).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The controller the launch names (`pid`, `iibsmc`, ...).
    #[getter]
    fn controller(&self) -> String {
        self.launch.controller.clone()
    }

    /// Its inputs' topics, in the order a step is handed them.
    #[getter]
    fn inputs(&self) -> Vec<String> {
        self.spec.inputs.iter().map(|i| i.topic.clone()).collect()
    }

    /// Its outputs' topics.
    #[getter]
    fn outputs(&self) -> Vec<String> {
        self.spec.outputs.iter().map(|o| o.topic.clone()).collect()
    }

    /// Whether it owns time (it publishes the state): `run` then needs `first`.
    #[getter]
    fn owns_time(&self) -> bool {
        self.spec.owns_time()
    }

    /// Runs the node until the flight ends. `step(tick, inputs)` is called once a tick with a
    /// dict of its inputs by topic (a sample as a dict of its fields, `None` if there is none
    /// yet, a list for a recorded input) and returns a dict of its outputs by topic (each a
    /// dict of the fields it sets over the sample's defaults; the runtime stamps the header's
    /// tick, time and source, and VALID unless `header.flags` is given). A node that owns time
    /// gives its outputs of the first tick as `first`.
    #[pyo3(signature = (step, first = None))]
    fn run(&self, py: Python<'_>, step: Py<PyAny>, first: Option<Py<PyAny>>) -> PyResult<()> {
        let nodes = &self.launch.nodes;
        let outs: Vec<Out> = (self.spec.outputs.iter())
            .map(|o| {
                let ty = topic_type(nodes, &o.topic).expect("a settled graph types its topics");
                let default = Sample::default_of(ty).expect("a sample type");
                Ok(Out {
                    topic: o.topic.clone(),
                    ty,
                    default: to_py(py, &default)?.cast_into::<PyDict>()?.unbind(),
                })
            })
            .collect::<PyResult<_>>()?;
        let inputs: Vec<String> = self.inputs();
        let answer = |py: Python<'_>, returned: &Bound<'_, PyAny>| -> PyResult<Answer> {
            let returned = returned.cast::<PyDict>().map_err(|_| {
                PyValueError::new_err("a step returns a dict of its outputs by topic")
            })?;
            if let Some(k) = (returned.keys().iter())
                .map(|k| k.to_string())
                .find(|k| !outs.iter().any(|o| &o.topic == k))
            {
                return Err(PyKeyError::new_err(format!(
                    "{k} is not an output of node {} (its outputs: {})",
                    self.spec.id,
                    self.outputs().join(", ")
                )));
            }
            (outs.iter())
                .map(|o| match returned.get_item(&o.topic)? {
                    Some(v) if !v.is_none() => {
                        from_py(o.ty, laid_over(py, o, &v)?.as_any()).map(Some)
                    }
                    _ => Ok(None),
                })
                .collect()
        };
        let first = first.map(|f| answer(py, f.bind(py))).transpose()?;
        let contract = Contract::new(&self.launch, |tick: &Tick| {
            Python::attach(|py| {
                let d = PyDict::new(py);
                for (topic, r) in inputs.iter().zip(tick.inputs) {
                    match r {
                        Received::One(None) => d.set_item(topic, py.None())?,
                        Received::One(Some(s)) => d.set_item(topic, to_py(py, s)?)?,
                        Received::Batch(all) => {
                            let items = all
                                .iter()
                                .map(|s| to_py(py, s))
                                .collect::<PyResult<Vec<_>>>()?;
                            d.set_item(topic, PyList::new(py, items)?)?
                        }
                    }
                }
                let returned = step.bind(py).call1((tick.clock.tick, d))?;
                answer(py, &returned)
            })
            .map_err(|e: PyErr| Python::attach(|py| anyhow::anyhow!(traceback(py, &e))))
        })
        .map_err(runtime_error)?;
        skyloop_runtime::init_tracing(&self.spec.id);
        let (launch, dir) = (&self.launch, &self.run_dir);
        py.detach(|| contract.run(launch, dir, first))
            .inspect_err(|e| report_failure(dir, &self.spec.id, e))
            .map_err(runtime_error)
    }
}

/// A Python error as Python prints it, traceback and all.
fn traceback(py: Python<'_>, e: &PyErr) -> String {
    let tb = e
        .traceback(py)
        .and_then(|tb| tb.format().ok())
        .unwrap_or_default();
    format!("{tb}{e}")
}

/// Every sample type's full name.
#[pyfunction]
fn types() -> Vec<&'static str> {
    sample::types()
}

/// The default sample of a type (short `Wind` or full name), as a dict of its fields.
#[pyfunction]
fn default<'py>(py: Python<'py>, ty: &str) -> PyResult<Bound<'py, PyAny>> {
    let full = (sample::types().into_iter())
        .find(|t| *t == ty || sample::short(t) == ty)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "no sample type {ty}: one of {}",
                sample::types().join(", ")
            ))
        })?;
    to_py(py, &Sample::default_of(full).expect("a sample type"))
}

#[pymodule]
#[pyo3(name = "_skyloop")]
fn skyloop_py(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyNode>()?;
    m.add_class::<train::PyBatch>()?;
    m.add_class::<train::PyInterface>()?;
    m.add_function(wrap_pyfunction!(types, m)?)?;
    m.add_function(wrap_pyfunction!(default, m)?)?;
    m.add("VALID", flags::VALID)?;
    m.add("DISARMED", flags::DISARMED)?;
    m.add("NON_FINITE", flags::NON_FINITE)?;
    m.add("FAILSAFE", flags::FAILSAFE)?;
    m.add("END", flags::END)?;
    Ok(())
}
