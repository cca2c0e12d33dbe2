//! What may travel through a typed port: a fixed-layout shared-types sample that starts
//! with a [`Header`]. The header access lets the runtime stamp `t_pub_ns` and implement the
//! lockstep barrier without knowing the sample's other fields.

use std::fmt::Debug;

use iceoryx2::prelude::ZeroCopySend;
use skyloop_types::*;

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
    crate::sys::zero_copy_type_name::<T>()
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

crate::each_sample!(header_first);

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

    /// Checked here, not in shared-types, because iceoryx2's `type_name` is unsafe to call and
    /// this crate's `type_name` is its one safe wrapper.
    #[test]
    fn type_names_are_explicit_and_versioned() {
        let names = [
            type_name::<VehicleState>(),
            type_name::<Measurement>(),
            type_name::<Wind>(),
            type_name::<Reference>(),
            type_name::<AttitudeSetpoint>(),
            type_name::<ActuatorCommand>(),
            type_name::<ControllerStatus>(),
            type_name::<Heartbeat>(),
            type_name::<GuidanceCommand>(),
            type_name::<LinkStatus>(),
        ];
        for n in names {
            assert!(n.starts_with("skyloop::") && n.ends_with("@v1"), "{n}");
        }
    }

    #[test]
    fn header_is_reachable_generically() {
        let mut s = ActuatorCommand::default();
        s.header_mut().seq = 7;
        assert_eq!(seq_of(&s), 7);
    }
}
