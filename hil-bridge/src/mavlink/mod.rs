//! MAVLink, the protocol of PX4, ArduPilot and their ground stations. So far its frames
//! ([`frames`]): the ground-station endpoint and the vehicle link convert every position,
//! velocity, attitude and rate through them.

pub mod frames;
