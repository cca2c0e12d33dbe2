//! skyloop's shared vocabulary: the fixed-layout samples that cross shared memory,
//! the topic names, and the parameter structs that configure every core.
//!
//! Samples are plain `#[repr(C)]` arrays of numbers so that a process in any language
//! can read them; the cores convert them to nalgebra types at their edge.

#![forbid(unsafe_code)]

pub mod config;
pub mod convert;
pub mod params;
pub mod samples;
pub mod topics;

pub use config::{Config, ConfigError};
pub use params::*;
pub use samples::*;
