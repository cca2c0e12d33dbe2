//! An external node: joins a running graph and prints every vehicle state it sees.
//!
//! Add it to a launch file and the launcher starts it with the run's vehicle and iceoryx2 prefix
//! in its environment (and stops it when the run ends):
//!
//! ```toml
//! [[nodes]]
//! id = "print-state"
//! exec = "target/release/print-state"
//! inputs = ["state"]   # the plant then waits for it before tick 0
//! ```
//!
//! Or run it by hand beside a graph, with `SKYLOOP_VEHICLE` and `SKYLOOP_PREFIX` set to the run's
//! (the launcher prints them; `skyloop run --realtime` leaves time to start it).
#![forbid(unsafe_code)]

use std::time::Duration;

use skyloop_runtime::{NodeOptions, Runtime, WaitOutcome, Waiter, init_tracing};
use skyloop_types::{flags, topics};

fn main() -> anyhow::Result<()> {
    init_tracing("print-state");
    let env = |key: &str| std::env::var(key).map_err(|_| anyhow::anyhow!("{key} is not set"));
    let (vehicle, prefix) = (env("SKYLOOP_VEHICLE")?, env("SKYLOOP_PREFIX")?);
    // A node of its own in the run's prefix; the services exist already, or appear with the
    // graph's nodes (open-or-create, with the graph's service limits).
    let rt = Runtime::new(NodeOptions::new(&vehicle, &prefix, "print-state"))?;
    let state = rt.subscriber(&topics::STATE)?;
    let mut waiter = Waiter::new()?;
    let inputs = waiter.attach(&[&state])?;
    loop {
        match inputs.wait(Duration::from_secs(1))? {
            WaitOutcome::Shutdown => return Ok(()),
            WaitOutcome::TimedOut => continue,
            WaitOutcome::Ready(_) => {}
        }
        while let Some(s) = state.next()? {
            let [x, y, z] = s.p;
            println!(
                "tick {:>7}  t {:>8.3} s  p [{x:>7.3} {y:>7.3} {z:>7.3}] m",
                s.header.seq,
                s.header.t_sim_ns as f64 * 1e-9
            );
            if s.header.flags & flags::END != 0 {
                return Ok(());
            }
        }
    }
}
