//! PLACEHOLDER: to be replaced by the real baseline.
pub struct RabcPosition;
impl RabcPosition { pub fn new(_g: &skyloop_types::RabcGains) -> Self { Self } }
impl crate::PositionLaw for RabcPosition { fn step(&mut self, _s: &crate::State, _r: &crate::Reference, _m: &crate::Model, _dt: f64) -> crate::PositionOutput { unimplemented!() } }
pub struct RabcAttitude;
impl RabcAttitude { pub fn new(_g: &skyloop_types::RabcGains) -> Self { Self } }
impl crate::AttitudeLaw for RabcAttitude { fn step(&mut self, _s: &crate::State, _q: &nalgebra::UnitQuaternion<f64>, _w: &nalgebra::Vector3<f64>, _m: &crate::Model, _dt: f64) -> crate::AttitudeOutput { unimplemented!() } }
