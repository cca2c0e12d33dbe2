//! Baseline controllers of Table II and the modern reference: PID cascade, QISM, RABC,
//! geometric SE(3); and the PID that I&I-BSMC equals inside its boundary layer.

pub mod geometric;
pub mod pid;
pub mod qism;
pub mod rabc;
