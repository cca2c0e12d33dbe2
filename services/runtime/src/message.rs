//! What may travel through a typed port: a fixed-layout shared-types sample that starts
//! with a [`Header`]. The header access lets the runtime stamp `t_pub_ns` and implement the
//! lockstep barrier without knowing the sample's other fields.

use std::fmt::Debug;

use iceoryx2::prelude::ZeroCopySend;
use skyloop_types::{
    ActuatorCommand, AttitudeSetpoint, ControllerStatus, GuidanceCommand, Header, Heartbeat,
    LinkStatus, Probe, Reference, VehicleState, Wind,
};

/// Access to the leading [`Header`] of a sample.
pub trait HasHeader {
    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;
}

/// A sample type a [`Publisher`](crate::Publisher) or [`Subscriber`](crate::Subscriber) can carry.
/// Implemented for every type that has the bounds; there is nothing to implement by hand.
pub trait Message: ZeroCopySend + Copy + Debug + HasHeader + 'static {}

impl<T: ZeroCopySend + Copy + Debug + HasHeader + 'static> Message for T {}

/// The explicit, versioned type name of a sample, e.g. `skyloop::VehicleState@v1`.
pub fn type_name<T: Message>() -> &'static str {
    // SAFETY: the derive's `type_name` returns the name given in `#[type_name(...)]`, nothing else.
    unsafe { <T as ZeroCopySend>::type_name() }
}

macro_rules! header_first {
    ($($t:ty),* $(,)?) => {$(
        impl HasHeader for $t {
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
        }
    )*};
}

header_first!(
    VehicleState,
    Wind,
    Reference,
    AttitudeSetpoint,
    ActuatorCommand,
    ControllerStatus,
    Heartbeat,
    GuidanceCommand,
    LinkStatus,
);

impl<const N: usize> HasHeader for Probe<N> {
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seq_of<T: HasHeader>(s: &T) -> u64 {
        s.header().seq
    }

    #[test]
    fn header_is_reachable_generically() {
        let mut s = ActuatorCommand::default();
        s.header_mut().seq = 7;
        assert_eq!(seq_of(&s), 7);
    }
}
