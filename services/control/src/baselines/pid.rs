//! PLACEHOLDER: to be replaced by the real baseline.
pub struct PidPosition;
impl PidPosition { pub fn new(_g: &skyloop_types::PidGains) -> Self { Self } }
impl crate::PositionLaw for PidPosition { fn step(&mut self, _s: &crate::State, _r: &crate::Reference, _m: &crate::Model, _dt: f64) -> crate::PositionOutput { unimplemented!() } }
pub struct PidAttitude;
impl PidAttitude { pub fn new(_g: &skyloop_types::PidGains) -> Self { Self } }
impl crate::AttitudeLaw for PidAttitude { fn step(&mut self, _s: &crate::State, _q: &nalgebra::UnitQuaternion<f64>, _w: &nalgebra::Vector3<f64>, _m: &crate::Model, _dt: f64) -> crate::AttitudeOutput { unimplemented!() } }
pub struct EquivalentPid;
impl EquivalentPid { pub fn new(_g: &skyloop_types::IiPositionGains) -> Self { Self } }
impl crate::PositionLaw for EquivalentPid { fn step(&mut self, _s: &crate::State, _r: &crate::Reference, _m: &crate::Model, _dt: f64) -> crate::PositionOutput { unimplemented!() } }
