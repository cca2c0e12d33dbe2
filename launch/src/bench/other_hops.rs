//! Case 4, the hops that leave the host. Each is measured once its issue has landed; until
//! then the report says why it is missing.
//!
//! Where the Zenoh gateway hop goes (issue 4): a `pub fn gateway(plan: &Plan, under_load:
//! bool) -> anyhow::Result<Vec<Case>>` in this module, timing a sample from an iceoryx2
//! publisher through the gateway to a Zenoh subscriber on 127.0.0.1 (the peers and the
//! `LoopReturns`/`Latency` accumulators of `chain.rs` serve as they are), called from
//! `bench::run` beside `chain::cases` (a `Step::Gateway`) with a `Group::Gateway`, and its
//! entry below removed. The HIL serial hop follows the same pattern once the link exists.

use serde::Serialize;

/// A hop the suite does not measure yet, and why.
#[derive(Debug, Clone, Serialize)]
pub struct NotMeasured {
    pub hop: &'static str,
    pub why: &'static str,
}

pub fn not_measured() -> Vec<NotMeasured> {
    vec![
        NotMeasured {
            hop: "Zenoh gateway (iceoryx2 → gateway → Zenoh subscriber)",
            why: "the gateway (issue 4) is being built on main; its owner adds this hop to launch/src/bench/other_hops.rs after merging",
        },
        NotMeasured { hop: "HIL serial link (vehicle link over a serial port)", why: "the HIL serial link has not landed yet" },
    ]
}
