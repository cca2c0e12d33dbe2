//! Case 4, the hops that leave the host: the Zenoh gateway is `gateway.rs`; the HIL
//! serial hop is measured once that link exists, and until then the report says why not.

use serde::Serialize;

/// A hop the suite does not measure yet, and why.
#[derive(Debug, Clone, Serialize)]
pub struct NotMeasured {
    pub hop: &'static str,
    pub why: &'static str,
}

pub fn not_measured() -> Vec<NotMeasured> {
    vec![
        NotMeasured { hop: "HIL serial link (vehicle link over a serial port)", why: "the HIL serial link has not landed yet" },
    ]
}
