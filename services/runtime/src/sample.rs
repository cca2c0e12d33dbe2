//! Every sample type of the graph, chosen by name at run time: for the graph's checks and for the
//! ports of a node whose types its declaration gives (the node contract, [`crate::contract`],
//! which the Python and C bindings run).

use skyloop_types::topics::{self, Topic};
use skyloop_types::{
    ActuatorCommand, AttitudeSetpoint, ControllerStatus, GuidanceCommand, Header, Heartbeat,
    LinkStatus, Measurement, Reference, VehicleState, Wind,
};

use crate::{HasHeader, Message, type_name};

/// Calls `$m!` with every sample type, for code generated over all of them (here, and in the
/// language bindings: a match over [`Sample`] in each).
#[macro_export]
macro_rules! each_sample {
    ($m:ident) => {
        $m!(
            VehicleState,
            Measurement,
            Wind,
            Reference,
            AttitudeSetpoint,
            ActuatorCommand,
            ControllerStatus,
            Heartbeat,
            GuidanceCommand,
            LinkStatus
        );
    };
}

macro_rules! define_sample {
    ($($t:ident),*) => {
        /// A sample of any of the graph's types.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub enum Sample {
            $($t($t)),*
        }

        /// Every sample type's full name (`skyloop::VehicleState@v1`).
        pub fn types() -> Vec<&'static str> {
            vec![$(type_name::<$t>()),*]
        }

        impl Sample {
            /// The default (zeroed) sample of the type named `name` (full).
            pub fn default_of(name: &str) -> Option<Sample> {
                $(if name == type_name::<$t>() {
                    return Some(Sample::$t($t::default()));
                })*
                None
            }

            pub fn type_name(&self) -> &'static str {
                match self {
                    $(Sample::$t(_) => type_name::<$t>()),*
                }
            }

            pub fn header(&self) -> &Header {
                match self {
                    $(Sample::$t(s) => s.header()),*
                }
            }

            pub fn header_mut(&mut self) -> &mut Header {
                match self {
                    $(Sample::$t(s) => s.header_mut()),*
                }
            }

            /// The sample's bytes, as it lies in shared memory (`#[repr(C)]`).
            pub fn as_bytes(&self) -> &[u8] {
                match self {
                    $(Sample::$t(s) => bytes_of(s)),*
                }
            }

            /// The sample's bytes, to be written in place (by a C node).
            pub fn as_bytes_mut(&mut self) -> &mut [u8] {
                match self {
                    $(Sample::$t(s) => crate::sys::bytes_of_mut(s)),*
                }
            }

            /// Whether every number in it is finite (no NaN, no infinity).
            pub fn finite(&self) -> bool {
                let value = match self {
                    $(Sample::$t(s) => toml::Value::try_from(s)),*
                };
                value.is_ok_and(|v| finite(&v))
            }
        }

        $(impl From<$t> for Sample {
            fn from(s: $t) -> Self {
                Sample::$t(s)
            }
        }

        impl TryFrom<Sample> for $t {
            type Error = Sample;
            fn try_from(s: Sample) -> Result<Self, Sample> {
                match s {
                    Sample::$t(x) => Ok(x),
                    other => Err(other),
                }
            }
        })*
    };
}

each_sample!(define_sample);

fn bytes_of<T: Message>(s: &T) -> &[u8] {
    crate::sys::bytes_of(s)
}

fn finite(v: &toml::Value) -> bool {
    match v {
        toml::Value::Float(x) => x.is_finite(),
        toml::Value::Array(a) => a.iter().all(finite),
        toml::Value::Table(t) => t.values().all(finite),
        _ => true,
    }
}

/// The short name of a full type name: `Wind` of `skyloop::Wind@v1`.
pub fn short(full: &str) -> &str {
    let name = full.strip_prefix("skyloop::").unwrap_or(full);
    name.split('@').next().unwrap_or(name)
}

/// The sample type of a built-in topic.
pub fn of_topic(topic: &str) -> Option<&'static str> {
    fn ty<T: Message>(t: &Topic<T>) -> (&'static str, &'static str) {
        (t.name(), type_name::<T>())
    }
    [
        ty(&topics::STATE),
        ty(&topics::MEASUREMENT),
        ty(&topics::WIND),
        ty(&topics::REFERENCE),
        ty(&topics::ATTITUDE_SETPOINT),
        ty(&topics::ACTUATOR),
        ty(&topics::CONTROLLER_STATUS),
        ty(&topics::HEARTBEAT),
        ty(&topics::ATTITUDE_STATUS),
        ty(&topics::LOGGER_PROGRESS),
        ty(&topics::COMMAND),
        ty(&topics::LINK_STATUS),
    ]
    .into_iter()
    .find(|(name, _)| *name == topic)
    .map(|(_, t)| t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_has_its_type() {
        for t in topics::SHARED_MEMORY
            .into_iter()
            .chain([topics::MEASUREMENT.name()])
        {
            assert!(of_topic(t).is_some(), "{t}");
        }
        assert_eq!(of_topic("state"), Some("skyloop::VehicleState@v1"));
        assert_eq!(short("skyloop::VehicleState@v1"), "VehicleState");
    }

    #[test]
    fn a_sample_knows_its_bytes_and_its_finiteness() {
        let mut s = Sample::default_of("skyloop::Wind@v1").unwrap();
        assert_eq!(s.as_bytes().len(), std::mem::size_of::<Wind>());
        assert!(s.finite());
        if let Sample::Wind(w) = &mut s {
            w.velocity[1] = f64::NAN;
        }
        assert!(!s.finite());
        assert_eq!(types().len(), 10);
    }
}
