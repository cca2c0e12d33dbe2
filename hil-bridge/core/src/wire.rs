//! The wire format of everything a bridge sends and receives beyond shared memory: the Zenoh
//! gateway's payloads (docs/zenoh.md is the reference for other languages) and, at a version of
//! its own, the vehicle link's samples (docs/hil.md).
//!
//! A binary payload is one format-version byte, [`WIRE_VERSION`], followed by the postcard
//! encoding of the value (serde field order; integers as varints, `f64` as 8 little-endian
//! bytes, strings and sequences length-prefixed). A JSON payload is the same value as a JSON
//! object. Command payloads may be either; the first byte tells which.

use serde::Serialize;
use serde::de::DeserializeOwned;

/// The format version that leads every binary payload the gateway sends or takes. Bumped with
/// any change of a payload's fields (the layouts docs/zenoh.md lists, generated from the types
/// and tied to this number by `tests/wire_layouts.rs`); a receiver refuses versions it does not
/// know. 2: `LinkHealth` gained `commands_rate_limited`, `Setpoint` its `takeoff` and `Mode` its
/// `rtl`.
pub const WIRE_VERSION: u8 = 2;

/// Why a payload could not be decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    #[error("empty payload")]
    Empty,
    #[error("format version {found} is not supported (this end speaks version {speaks})")]
    Version { found: u8, speaks: u8 },
    #[error("malformed postcard payload: {0}")]
    Postcard(String),
    #[error("malformed JSON payload: {0}")]
    Json(String),
}

/// `[WIRE_VERSION] ++ postcard(value)`.
pub fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    encode_as(WIRE_VERSION, value)
}

/// `[version] ++ postcard(value)`: a contract with a version of its own (the vehicle link's).
pub fn encode_as<T: Serialize>(version: u8, value: &T) -> Vec<u8> {
    let mut out = vec![version];
    // postcard only fails on types serde cannot describe, none of which are sent.
    out.extend(postcard::to_stdvec(value).expect("wire types serialize"));
    out
}

/// The JSON form of `value`.
pub fn encode_json<T: Serialize>(value: &T) -> Vec<u8> {
    serde_json::to_vec(value).expect("wire types serialize")
}

/// Decodes a binary (version byte + postcard) or JSON (`{...}`) payload. Trailing bytes
/// after a postcard value are refused: a payload is exactly one value.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, WireError> {
    match bytes.first() {
        Some(b'{') => serde_json::from_slice(bytes).map_err(|e| WireError::Json(e.to_string())),
        _ => decode_as(WIRE_VERSION, bytes),
    }
}

/// Decodes a binary payload of a contract at `version`; no JSON.
pub fn decode_as<T: DeserializeOwned>(version: u8, bytes: &[u8]) -> Result<T, WireError> {
    match bytes.first() {
        None => Err(WireError::Empty),
        Some(&found) if found != version => Err(WireError::Version {
            found,
            speaks: version,
        }),
        Some(_) => match postcard::take_from_bytes(&bytes[1..]) {
            Ok((value, [])) => Ok(value),
            Ok((_, rest)) => Err(WireError::Postcard(format!(
                "{} trailing bytes",
                rest.len()
            ))),
            Err(e) => Err(WireError::Postcard(e.to_string())),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skyloop_types::VehicleState;

    #[test]
    fn binary_and_json_round_trip_bit_exactly() {
        let mut s = VehicleState::default();
        s.header.seq = 42;
        s.p = [1.0 / 3.0, -2.5e-300, f64::MAX];
        s.q = [0.1, 0.2, 0.3, 0.4];
        let b = encode(&s);
        assert_eq!(b[0], WIRE_VERSION);
        assert_eq!(decode::<VehicleState>(&b).unwrap(), s);
        assert_eq!(decode::<VehicleState>(&encode_json(&s)).unwrap(), s);
    }

    #[test]
    fn bad_payloads_are_reasoned() {
        let s = encode(&VehicleState::default());
        assert_eq!(decode::<VehicleState>(&[]), Err(WireError::Empty));
        assert_eq!(
            decode::<VehicleState>(&[9, 1, 2]),
            Err(WireError::Version {
                found: 9,
                speaks: WIRE_VERSION
            })
        );
        assert!(matches!(
            decode::<VehicleState>(&s[..s.len() - 1]),
            Err(WireError::Postcard(_))
        ));
        let mut long = s.clone();
        long.push(0);
        assert_eq!(
            decode::<VehicleState>(&long),
            Err(WireError::Postcard("1 trailing bytes".into()))
        );
        assert!(matches!(
            decode::<VehicleState>(b"{\"p\":1}"),
            Err(WireError::Json(_))
        ));
    }
}
