//! PLACEHOLDER: to be replaced by the real baseline.
pub struct QismPosition;
impl QismPosition { pub fn new(_g: &skyloop_types::QismGains) -> Self { Self } }
impl crate::PositionLaw for QismPosition { fn step(&mut self, _s: &crate::State, _r: &crate::Reference, _m: &crate::Model, _dt: f64) -> crate::PositionOutput { unimplemented!() } }
pub struct QismAttitude;
impl QismAttitude { pub fn new(_g: &skyloop_types::QismGains) -> Self { Self } }
impl crate::AttitudeLaw for QismAttitude { fn step(&mut self, _s: &crate::State, _q: &nalgebra::UnitQuaternion<f64>, _w: &nalgebra::Vector3<f64>, _m: &crate::Model, _dt: f64) -> crate::AttitudeOutput { unimplemented!() } }
