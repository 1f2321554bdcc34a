//! The one `cdr` payload codec of slew: what DDS puts on the wire and rosbag2/MCAP store.
//!
//! A payload is the 4-byte encapsulation header (`00 01 00 00` = CDR little endian,
//! `00 00 00 00` = CDR big endian) followed by the CDR body, done by the `cdr-encoding` crate
//! (the one RustDDS uses). CDR is positional: the structs of [`crate::types`] list the fields
//! of their `.msg` files in order.

use serde::{de::DeserializeOwned, Serialize};

/// A `cdr` payload that could not be decoded, or a message that could not be encoded.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum CdrError {
    /// Fewer bytes than the encapsulation header.
    #[error("payload of {0} bytes is shorter than the 4-byte encapsulation header")]
    Short(usize),
    /// An encapsulation other than plain CDR (e.g. XCDR2, PL_CDR).
    #[error(
        "unsupported encapsulation kind {0:#04x} (only plain CDR, 0x00 or 0x01, is supported)"
    )]
    Encapsulation(u8),
    /// The body ended before the message did.
    #[error("the CDR body ends before the message does")]
    Truncated,
    /// The body holds a value its field cannot take (a bad bool, char or UTF-8 string, …).
    #[error("CDR body: {0}")]
    BadValue(String),
    /// A message that CDR cannot encode (e.g. a sequence of unknown length).
    #[error("cannot encode as CDR: {0}")]
    Encode(String),
}

impl CdrError {
    fn from_decode(e: cdr_encoding::Error) -> CdrError {
        match e {
            cdr_encoding::Error::Eof => CdrError::Truncated,
            other => CdrError::BadValue(other.to_string()),
        }
    }
}

/// Decode a `cdr` payload (encapsulation header + CDR body, either byte order).
pub fn decode<M: DeserializeOwned>(payload: &[u8]) -> Result<M, CdrError> {
    if payload.len() < 4 {
        return Err(CdrError::Short(payload.len()));
    }
    let body = &payload[4..];
    let r = match (payload[0], payload[1]) {
        (0x00, 0x01) => cdr_encoding::from_bytes::<M, byteorder::LittleEndian>(body),
        (0x00, 0x00) => cdr_encoding::from_bytes::<M, byteorder::BigEndian>(body),
        (_, k) => return Err(CdrError::Encapsulation(k)),
    };
    r.map(|(m, _)| m).map_err(CdrError::from_decode)
}

/// Encode a message as a `cdr` payload (`00 01 00 00` + little-endian CDR).
pub fn encode<M: Serialize>(m: &M) -> Result<Vec<u8>, CdrError> {
    let body = cdr_encoding::to_vec::<M, byteorder::LittleEndian>(m)
        .map_err(|e| CdrError::Encode(e.to_string()))?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    out.extend_from_slice(&body);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::{Float64MultiArray, JointState, MultiArrayLayout, Time};

    #[test]
    fn float64_multi_array_layout_matches_rosbag2() {
        let m = Float64MultiArray {
            layout: MultiArrayLayout::default(),
            data: vec![1.5, -2.0],
        };
        let p = encode(&m).unwrap();
        assert_eq!(&p[..4], &[0, 1, 0, 0]);
        // dim length, data_offset, data length, 4 bytes padding to 8, two f64
        assert_eq!(&p[4..16], &[0, 0, 0, 0, 0, 0, 0, 0, 2, 0, 0, 0]);
        assert_eq!(p.len(), 4 + 12 + 4 + 16);
        assert_eq!(decode::<Float64MultiArray>(&p).unwrap(), m);
    }

    #[test]
    fn bad_payloads_say_why() {
        assert_eq!(decode::<JointState>(&[0, 1]), Err(CdrError::Short(2)));
        assert_eq!(
            decode::<JointState>(&[0, 7, 0, 0, 1]),
            Err(CdrError::Encapsulation(7))
        );
        assert_eq!(
            decode::<JointState>(&[0, 1, 0, 0, 255, 255, 255, 255]),
            Err(CdrError::Truncated)
        );
        assert_eq!(
            decode::<Time>(&[0, 1, 0, 0, 1, 0]),
            Err(CdrError::Truncated)
        );
    }
}
