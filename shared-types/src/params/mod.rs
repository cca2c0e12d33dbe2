//! Parameter structs. Every field has a documented default; the defaults reproduce the
//! paper's scenario (Table I, Section V) with the readings of `docs/paper-notes.md`.
//! All structs deserialize from TOML with missing fields taking their defaults, and
//! unknown fields rejected so that a typo never passes silently.

mod baselines;
mod commands;
mod failsafe;
mod foxglove;
mod gains;
mod gateway;
mod hil;
mod indi;
mod log;
mod mavlink;
mod mission;
mod scenario;
mod sensors;
mod train;
mod validate;
mod vehicle;
mod wind;

pub use baselines::*;
pub use commands::*;
pub use failsafe::*;
pub use foxglove::*;
pub use gains::*;
pub use gateway::*;
pub use hil::*;
pub use indi::*;
pub use log::*;
pub use mavlink::*;
pub use mission::*;
pub use scenario::*;
pub use sensors::*;
pub use train::*;
pub use validate::{Validate, check};
pub use vehicle::*;
pub use wind::*;
