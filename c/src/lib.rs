//! The node contract for C (and so C++): a node of your own whose step is a C function, run by
//! the runtime's contract ([`skyloop_runtime::contract`]) as every other node is. The header,
//! `include/skyloop_node.h`, is generated from this file and the sample types.
//!
//! ```c
//! int step(void *user, SkyloopTick *tick) {
//!     const SkyloopVehicleState *s = skyloop_input(tick, "state");
//!     SkyloopActuatorCommand *a = skyloop_output(tick, "actuator");
//!     a->thrust = ...;
//!     return 0;
//! }
//! int main(void) {
//!     SkyloopNode *node = skyloop_node_open();
//!     if (!node) { fprintf(stderr, "%s\n", skyloop_last_error()); return 1; }
//!     int rc = skyloop_node_run(node, step, NULL);
//!     skyloop_node_close(node);
//!     return rc;
//! }
//! ```
//!
//! Every pointer a function returns stays valid until the call it belongs to ends: an input or
//! output until the step returns, the last error until the next failing call.

// What C hands us is raw pointers; each `unsafe` below says why it holds.
#![allow(unsafe_code)]

use std::cell::RefCell;
use std::ffi::{CStr, CString, c_char, c_int, c_void};

use skyloop_runtime::contract::{Answer, Contract, Received, Tick, started_run};
use skyloop_runtime::graph::topic_type;
use skyloop_runtime::launch::{Launch, NodeSpec, node_name, report_failure};
use skyloop_runtime::sample::Sample;

// The sample types, for the header (cbindgen exports what it finds reachable from here too).
pub use skyloop_types::{
    ActuatorCommand, AttitudeSetpoint, ControllerStatus, GuidanceCommand, Header, Heartbeat,
    LinkStatus, Measurement, Reference, VehicleState, Wind,
};

/// The bits of `header.flags` a node reads or sets (skyloop_types::flags), written out for the
/// header; checked against the Rust ones below.
pub const FLAG_VALID: u32 = 1;
pub const FLAG_FAILSAFE: u32 = 1 << 1;
pub const FLAG_END: u32 = 1 << 5;
pub const FLAG_DISARMED: u32 = 1 << 6;
pub const FLAG_NON_FINITE: u32 = 1 << 7;
const _: () = assert!(
    FLAG_VALID == skyloop_types::flags::VALID
        && FLAG_FAILSAFE == skyloop_types::flags::FAILSAFE
        && FLAG_END == skyloop_types::flags::END
        && FLAG_DISARMED == skyloop_types::flags::DISARMED
        && FLAG_NON_FINITE == skyloop_types::flags::NON_FINITE
);

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn fail(e: impl std::fmt::Display) {
    let text = CString::new(e.to_string().replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|l| *l.borrow_mut() = text);
}

/// The node the launcher started this process as (opaque).
pub struct SkyloopNode {
    launch: Launch,
    run_dir: std::path::PathBuf,
    spec: NodeSpec,
}

/// One tick, during a step (opaque): its inputs, and the outputs the step fills.
pub struct SkyloopTick<'a> {
    tick: &'a Tick<'a>,
    spec: &'a NodeSpec,
    outputs: Vec<Option<Sample>>,
    types: &'a [&'static str],
}

/// A step: fills the tick's outputs from its inputs; 0 for success, anything else fails the
/// run (with the last error set by the step through `skyloop_fail`, if any).
pub type Step = Option<unsafe extern "C" fn(user: *mut c_void, tick: *mut SkyloopTick) -> c_int>;

/// The last error of this thread, as text (never NULL; empty if none).
#[unsafe(no_mangle)]
pub extern "C" fn skyloop_last_error() -> *const c_char {
    LAST_ERROR.with(|l| l.borrow().as_ptr())
}

/// Sets the last error, for a step that fails (then return non-zero).
///
/// # Safety
/// `message` is NULL or a NUL-terminated string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn skyloop_fail(message: *const c_char) {
    if !message.is_null() {
        // SAFETY: the caller passes a NUL-terminated string, read here only.
        fail(unsafe { CStr::from_ptr(message) }.to_string_lossy());
    }
}

/// Joins the run the launcher started this process into (from its environment). NULL on
/// failure, with the reason in `skyloop_last_error()`.
#[unsafe(no_mangle)]
pub extern "C" fn skyloop_node_open() -> *mut SkyloopNode {
    let open = || -> anyhow::Result<SkyloopNode> {
        let (launch, run_dir) = started_run()?;
        let id = node_name("external");
        let spec = launch
            .node(&id)
            .ok_or_else(|| anyhow::anyhow!("the launch has no node {id:?}"))?
            .clone();
        skyloop_runtime::init_tracing(&id);
        Ok(SkyloopNode {
            launch,
            run_dir,
            spec,
        })
    };
    match open() {
        Ok(node) => Box::into_raw(Box::new(node)),
        Err(e) => {
            fail(format!("{e:#}"));
            std::ptr::null_mut()
        }
    }
}

/// Frees a node.
///
/// # Safety
/// `node` is NULL or came from `skyloop_node_open` and is not used after.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn skyloop_node_close(node: *mut SkyloopNode) {
    if !node.is_null() {
        // SAFETY: it came from Box::into_raw in skyloop_node_open, and is freed once.
        drop(unsafe { Box::from_raw(node) });
    }
}

/// A number of the run's resolved configuration by its dotted key (`controllers.pid.rate_p.0`
/// for an array's element, `scenario.dt_s`; booleans read as 0 or 1). Returns 0 and writes
/// `out`, or -1 with the last error set.
///
/// # Safety
/// `node` came from `skyloop_node_open`; `key` is a NUL-terminated string; `out` is writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn skyloop_config_f64(
    node: *const SkyloopNode,
    key: *const c_char,
    out: *mut f64,
) -> c_int {
    // SAFETY: as the caller promises.
    let (node, key) = unsafe { (&*node, CStr::from_ptr(key).to_string_lossy()) };
    let config = toml::Value::try_from(&node.launch.config).unwrap_or(toml::Value::Boolean(false));
    let mut value = Some(&config);
    for part in key.split('.') {
        value = value.and_then(|v| match part.parse::<usize>() {
            Ok(i) => v.get(i),
            Err(_) => v.get(part),
        });
    }
    let number = match value {
        Some(toml::Value::Float(x)) => *x,
        Some(toml::Value::Integer(i)) => *i as f64,
        Some(toml::Value::Boolean(b)) => f64::from(u8::from(*b)),
        Some(_) => {
            fail(format!("configuration key {key:?} is not a number"));
            return -1;
        }
        None => {
            fail(format!(
                "no configuration key {key:?} (see `skyloop config`)"
            ));
            return -1;
        }
    };
    // SAFETY: `out` is writable, as the caller promises.
    unsafe { *out = number };
    0
}

/// Runs the node until the flight ends, calling `step` once a tick. 0 when the flight ended,
/// -1 on failure (the reason in `skyloop_last_error()`).
///
/// # Safety
/// `node` came from `skyloop_node_open`; `step` is a function that may be called with `user`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn skyloop_node_run(
    node: *mut SkyloopNode,
    step: Step,
    user: *mut c_void,
) -> c_int {
    // SAFETY: as the caller promises.
    let node = unsafe { &*node };
    let Some(step) = step else {
        fail("skyloop_node_run: no step function");
        return -1;
    };
    let run = || -> anyhow::Result<()> {
        let types: Vec<&'static str> = (node.spec.outputs.iter())
            .map(|o| topic_type(&node.launch.nodes, &o.topic).unwrap_or_default())
            .collect();
        let contract = Contract::new(&node.launch, |tick: &Tick| -> anyhow::Result<Answer> {
            let mut t = SkyloopTick {
                tick,
                spec: &node.spec,
                outputs: vec![None; types.len()],
                types: &types,
            };
            // SAFETY: `step` is the caller's C function, called with its own `user` and a
            // tick that lives until it returns.
            let rc = unsafe { step(user, &mut t) };
            if rc != 0 {
                let said = LAST_ERROR.with(|l| l.borrow().to_string_lossy().into_owned());
                anyhow::bail!("the step returned {rc}: {said}");
            }
            Ok(t.outputs)
        })?;
        contract.run(&node.launch, &node.run_dir, None)
    };
    match run() {
        Ok(()) => 0,
        Err(e) => {
            report_failure(&node.run_dir, &node.spec.id, &e);
            fail(format!("{e:#}"));
            -1
        }
    }
}

/// The tick a step answers.
///
/// # Safety
/// `tick` is the step's.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn skyloop_tick(tick: *const SkyloopTick) -> u64 {
    // SAFETY: as the caller promises.
    unsafe { (*tick).tick.clock.tick }
}

/// The tick's sample of input `topic` (cast it to its type, e.g. `const SkyloopVehicleState *`),
/// or NULL when there is none yet, when the graph does not publish it, or when the node does
/// not read `topic`. A recorded input gives its newest sample.
///
/// # Safety
/// `tick` is the step's; `topic` is a NUL-terminated string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn skyloop_input(
    tick: *const SkyloopTick,
    topic: *const c_char,
) -> *const c_void {
    // SAFETY: as the caller promises.
    let (t, topic) = unsafe { (&*tick, CStr::from_ptr(topic).to_string_lossy()) };
    let Some(i) = t.spec.inputs.iter().position(|i| i.topic == topic) else {
        fail(format!("node {} reads no {topic:?}", t.spec.id));
        return std::ptr::null();
    };
    let sample = match &t.tick.inputs[i] {
        Received::One(s) => s.as_ref(),
        Received::Batch(all) => all.last(),
    };
    sample.map_or(std::ptr::null(), |s| s.as_bytes().as_ptr().cast())
}

/// The tick's sample of output `topic` to fill in (cast it to its type), zeroed on first use;
/// NULL if the node has no such output. The runtime stamps its header's tick, time and source,
/// and VALID unless the step sets `header.flags`; an output the step never asks for goes out
/// invalid.
///
/// # Safety
/// `tick` is the step's; `topic` is a NUL-terminated string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn skyloop_output(
    tick: *mut SkyloopTick,
    topic: *const c_char,
) -> *mut c_void {
    // SAFETY: as the caller promises.
    let (t, topic) = unsafe { (&mut *tick, CStr::from_ptr(topic).to_string_lossy()) };
    let Some(i) = t.spec.outputs.iter().position(|o| o.topic == topic) else {
        fail(format!("node {} writes no {topic:?}", t.spec.id));
        return std::ptr::null_mut();
    };
    let ty = t.types[i];
    let sample = t.outputs[i].get_or_insert_with(|| Sample::default_of(ty).expect("a sample type"));
    sample.as_bytes_mut().as_mut_ptr().cast()
}
