//! PLACEHOLDER: to be replaced by the real baseline.
pub struct GeometricPosition;
impl GeometricPosition { pub fn new(_g: &skyloop_types::GeometricGains) -> Self { Self } }
impl crate::PositionLaw for GeometricPosition { fn step(&mut self, _s: &crate::State, _r: &crate::Reference, _m: &crate::Model, _dt: f64) -> crate::PositionOutput { unimplemented!() } }
pub struct GeometricAttitude;
impl GeometricAttitude { pub fn new(_g: &skyloop_types::GeometricGains) -> Self { Self } }
impl crate::AttitudeLaw for GeometricAttitude { fn step(&mut self, _s: &crate::State, _q: &nalgebra::UnitQuaternion<f64>, _w: &nalgebra::Vector3<f64>, _m: &crate::Model, _dt: f64) -> crate::AttitudeOutput { unimplemented!() } }
