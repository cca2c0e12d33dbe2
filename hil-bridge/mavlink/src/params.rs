//! The parameter protocol (PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET, PARAM_VALUE) over
//! one table of parameters under PX4's names. A few are the endpoint's own and may be set
//! (within PX4's bounds, of the right type); the rest say what the launch file configured and
//! are read-only, since the graph's nodes read them once, at start. Values go out encoded
//! bytewise, as PX4 encodes them (an INT32's bytes in PARAM_VALUE's float), which
//! AUTOPILOT_VERSION advertises (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE).

use mavlink::dialects::common::{MavMessage, MavParamType, PARAM_VALUE_DATA};
use skyloop_types::{Config, Px4Params};

/// A parameter's type and bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    Real32 { min: f64, max: f64 },
    Int32 { min: i32, max: i32 },
}

impl Kind {
    pub fn mav_type(self) -> MavParamType {
        match self {
            Kind::Real32 { .. } => MavParamType::MAV_PARAM_TYPE_REAL32,
            Kind::Int32 { .. } => MavParamType::MAV_PARAM_TYPE_INT32,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub name: &'static str,
    pub kind: Kind,
    pub value: f64,
    /// `None`: a station may set it; else where to change it instead.
    pub read_only: Option<&'static str>,
}

/// The endpoint's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    table: Vec<Param>,
}

/// Names of the parameters the endpoint flies by.
pub const TAKEOFF_ALT: &str = "MIS_TAKEOFF_ALT";
pub const ACCEPTANCE_RADIUS: &str = "NAV_ACC_RAD";
pub const DISARM_LAND: &str = "COM_DISARM_LAND";

/// What a PARAM_SET got.
#[derive(Debug, Clone, PartialEq)]
pub enum SetOutcome {
    /// Set: the new PARAM_VALUE.
    Set(MavMessage),
    /// Refused, with the reason, and the parameter's unchanged PARAM_VALUE (PX4 answers a
    /// refused set with the current value, so that the station shows what holds).
    Refused { why: String, value: MavMessage },
    /// No such parameter: nothing to send but the reason.
    Unknown(String),
}

fn real(min: f64, max: f64) -> Kind {
    Kind::Real32 { min, max }
}

impl Params {
    pub fn new(cfg: &Config) -> Self {
        let px4 = &cfg.mavlink.px4;
        let range = |(lo, hi): (f64, f64)| real(lo, hi);
        let launch = Some("set it in the launch file");
        let table = vec![
            Param {
                name: "MAV_SYS_ID",
                kind: Kind::Int32 { min: 1, max: 255 },
                value: f64::from(cfg.mavlink.system_id),
                read_only: Some("set mavlink.system_id in the launch file"),
            },
            Param {
                name: TAKEOFF_ALT,
                kind: range(Px4Params::TAKEOFF_ALT_RANGE_M),
                value: px4.takeoff_alt_m,
                read_only: None,
            },
            Param {
                name: ACCEPTANCE_RADIUS,
                kind: range(Px4Params::ACCEPTANCE_RADIUS_RANGE_M),
                value: px4.acceptance_radius_m,
                read_only: None,
            },
            Param {
                name: DISARM_LAND,
                kind: range(Px4Params::DISARM_LAND_RANGE_S),
                value: px4.disarm_land_s,
                read_only: None,
            },
            Param {
                name: "MPC_XY_CRUISE",
                kind: real(0.0, f64::MAX),
                value: cfg.commands.transfer_speed_mps,
                read_only: Some("set commands.transfer_speed_mps in the launch file"),
            },
            Param {
                name: "MPC_LAND_SPEED",
                kind: real(0.0, f64::MAX),
                value: cfg.commands.land_speed_mps,
                read_only: Some("set commands.land_speed_mps in the launch file"),
            },
            Param {
                name: "SKY_MASS_KG",
                kind: real(0.0, f64::MAX),
                value: cfg.vehicle.mass_kg,
                read_only: launch,
            },
        ];
        Self { table }
    }

    pub fn len(&self) -> usize {
        self.table.len()
    }

    pub fn is_empty(&self) -> bool {
        self.table.is_empty()
    }

    /// A parameter's value by name (the table's own names: a typo is a panic in a test, not a
    /// silent zero in flight).
    pub fn get(&self, name: &str) -> f64 {
        self.table
            .iter()
            .find(|p| p.name == name)
            .unwrap_or_else(|| panic!("no parameter {name}"))
            .value
    }

    pub fn index(&self, name: &str) -> Option<usize> {
        self.table.iter().position(|p| p.name == name)
    }

    /// PARAM_VALUE of the `i`th parameter.
    pub fn value(&self, i: usize) -> MavMessage {
        let p = &self.table[i];
        let param_value = match p.kind {
            Kind::Real32 { .. } => p.value as f32,
            // Bytewise: the integer's bytes, as PX4 sends them.
            Kind::Int32 { .. } => f32::from_le_bytes((p.value as i32).to_le_bytes()),
        };
        MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value,
            param_count: self.table.len() as u16,
            param_index: i as u16,
            param_id: p.name.into(),
            param_type: p.kind.mav_type(),
        })
    }

    /// Every PARAM_VALUE, for PARAM_REQUEST_LIST.
    pub fn all(&self) -> Vec<MavMessage> {
        (0..self.table.len()).map(|i| self.value(i)).collect()
    }

    /// PARAM_REQUEST_READ: by index, or by name when the index is -1.
    pub fn read(&self, name: &str, index: i16) -> Result<MavMessage, String> {
        let i = if index >= 0 {
            Some(index as usize).filter(|&i| i < self.table.len())
        } else {
            self.index(name)
        };
        i.map(|i| self.value(i)).ok_or_else(|| {
            if index >= 0 {
                format!("no parameter has index {index}")
            } else {
                format!("unknown parameter {name}")
            }
        })
    }

    /// PARAM_SET: the type must be the parameter's, the value within its bounds, and the
    /// parameter one a station may set.
    pub fn set(&mut self, name: &str, raw: f32, ty: MavParamType) -> SetOutcome {
        let Some(i) = self.index(name) else {
            return SetOutcome::Unknown(format!("unknown parameter {name}"));
        };
        let p = &self.table[i];
        let refused = |why: String| SetOutcome::Refused {
            why,
            value: self.value(i),
        };
        if ty != p.kind.mav_type() {
            return refused(format!("{name} is {:?}, not {ty:?}", p.kind.mav_type()));
        }
        if let Some(where_) = p.read_only {
            return refused(format!("{name} is read-only: {where_}"));
        }
        let value = match p.kind {
            Kind::Real32 { min, max } => {
                let v = f64::from(raw);
                if !(min..=max).contains(&v) {
                    return refused(format!("{name} = {raw} is outside [{min}, {max}]"));
                }
                v
            }
            Kind::Int32 { min, max } => {
                let v = i32::from_le_bytes(raw.to_le_bytes());
                if !(min..=max).contains(&v) {
                    return refused(format!("{name} = {v} is outside [{min}, {max}]"));
                }
                f64::from(v)
            }
        };
        self.table[i].value = value;
        SetOutcome::Set(self.value(i))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> Params {
        Params::new(&Config::default())
    }

    #[test]
    fn a_set_is_checked_for_name_type_bounds_and_writability() {
        let mut p = params();
        let real = MavParamType::MAV_PARAM_TYPE_REAL32;
        assert!(matches!(p.set(TAKEOFF_ALT, 4.0, real), SetOutcome::Set(_)));
        assert_eq!(p.get(TAKEOFF_ALT), 4.0);
        for (name, value, ty, why) in [
            (TAKEOFF_ALT, 81.0, real, "outside"),
            (TAKEOFF_ALT, f32::NAN, real, "outside"),
            (TAKEOFF_ALT, 3.0, MavParamType::MAV_PARAM_TYPE_INT32, "not"),
            ("MPC_XY_CRUISE", 2.0, real, "read-only"),
        ] {
            let SetOutcome::Refused { why: got, value: v } = p.set(name, value, ty) else {
                panic!("{name} = {value} was not refused")
            };
            assert!(got.contains(why), "{got}");
            // The answer is the value that holds.
            let MavMessage::PARAM_VALUE(v) = v else {
                unreachable!()
            };
            assert_eq!(f64::from(v.param_value), p.get(name), "{name}");
        }
        assert_eq!(
            p.set("NO_SUCH", 1.0, real),
            SetOutcome::Unknown("unknown parameter NO_SUCH".into())
        );
        assert!(p.read("NO_SUCH", -1).is_err());
        assert!(p.read("", p.len() as i16).is_err());
    }

    #[test]
    fn integers_go_out_bytewise_as_px4_sends_them() {
        let p = params();
        let i = p.index("MAV_SYS_ID").unwrap();
        let MavMessage::PARAM_VALUE(v) = p.value(i) else {
            unreachable!()
        };
        assert_eq!(v.param_type, MavParamType::MAV_PARAM_TYPE_INT32);
        assert_eq!(i32::from_le_bytes(v.param_value.to_le_bytes()), 1);
        assert_eq!(usize::from(v.param_count), p.len());
    }
}
