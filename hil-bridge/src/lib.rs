//! Zenoh gateway and the vehicle link that stands in for the plant. Not built yet.
