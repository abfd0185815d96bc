//! CDR, the wire and bag encoding of ROS 2 messages: a 4-byte encapsulation header
//! (`00 01 00 00` = plain CDR, little-endian; `00 00 00 00` = big-endian) followed by the body.

use serde::{Deserialize, Serialize};

/// Encapsulation header of little-endian plain CDR, what every ROS 2 RMW writes on x86/ARM.
pub const HEADER_LE: [u8; 4] = [0, 1, 0, 0];
/// Encapsulation header of big-endian plain CDR.
pub const HEADER_BE: [u8; 4] = [0, 0, 0, 0];

/// Why bytes are not a message of the expected type.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    /// Fewer than 4 bytes: no encapsulation header.
    #[error("{0} bytes: too short for a CDR encapsulation header")]
    TooShort(usize),
    /// An encapsulation kind other than plain CDR (e.g. XCDR2, or not CDR at all).
    #[error("unsupported CDR encapsulation {0:02x} {1:02x} (only plain CDR, 00 00 / 00 01)")]
    Encapsulation(u8, u8),
    /// The body does not decode as the type.
    #[error("not a valid {type_name}: {reason}")]
    Body {
        /// `pkg/msg/Name`.
        type_name: String,
        /// What the decoder said.
        reason: String,
    },
    /// The body decodes, but leaves more than alignment padding unread.
    #[error("{type_name}: {extra} bytes left after the message (wrong type?)")]
    Trailing {
        /// `pkg/msg/Name`.
        type_name: String,
        /// Unread bytes.
        extra: usize,
    },
}

/// A message as little-endian CDR with its encapsulation header.
pub fn to_cdr<M: Serialize>(message: &M) -> Vec<u8> {
    // One allocation (a recorder encodes every message of a study): the header, then the body,
    // whose alignment the serialiser counts from its own first byte, as CDR's is from the end
    // of the encapsulation header. The size hint is cdr_encoding's own `to_vec`'s.
    let mut out = Vec::with_capacity(HEADER_LE.len() + 2 * std::mem::size_of_val(message));
    out.extend_from_slice(&HEADER_LE);
    // Serialising a plain struct of primitives, strings and arrays into a Vec cannot fail.
    cdr_encoding::to_writer::<M, byteorder::LittleEndian, _>(&mut out, message)
        .expect("CDR serialisation of a message into memory");
    out
}

/// Decodes CDR bytes (with encapsulation header) as `M`; `type_name` is for the error message.
pub fn from_cdr<M: for<'de> Deserialize<'de>>(
    bytes: &[u8],
    type_name: &str,
) -> Result<M, CdrError> {
    if bytes.len() < 4 {
        return Err(CdrError::TooShort(bytes.len()));
    }
    let body = &bytes[4..];
    let body_err = |e: cdr_encoding::Error| CdrError::Body {
        type_name: type_name.to_string(),
        reason: e.to_string(),
    };
    let (message, used) = match (bytes[0], bytes[1]) {
        (0, 1) => cdr_encoding::from_bytes::<M, byteorder::LittleEndian>(body).map_err(body_err)?,
        (0, 0) => cdr_encoding::from_bytes::<M, byteorder::BigEndian>(body).map_err(body_err)?,
        (a, b) => return Err(CdrError::Encapsulation(a, b)),
    };
    // Writers pad the body to a multiple of 4 (the options bytes say how much): allow < 8.
    let extra = body.len().saturating_sub(used);
    if extra >= 8 {
        return Err(CdrError::Trailing {
            type_name: type_name.to_string(),
            extra,
        });
    }
    Ok(message)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Header, WindSample};

    #[test]
    fn round_trip_and_errors() {
        let w = WindSample {
            header: Header::at(12.5),
            sequence: 7,
            total: 9,
            valid: true,
            measured_speed: 8.25,
            true_speed: 8.5,
            duration: 600.0,
            turbulence_intensity: 0.1,
            turbulence_seed: 3,
        };
        let bytes = to_cdr(&w);
        assert_eq!(&bytes[..4], &HEADER_LE);
        // The body as cdr_encoding encodes it alone: its alignment counts from the body's start.
        let body = cdr_encoding::to_vec::<WindSample, byteorder::LittleEndian>(&w).unwrap();
        assert_eq!(&bytes[4..], &body[..]);
        assert_eq!(bytes.len(), 4 + body.len());
        let back: WindSample = from_cdr(&bytes, "turbine_msgs/msg/WindSample").unwrap();
        assert_eq!(back, w);
        assert!(matches!(
            from_cdr::<WindSample>(&bytes[..2], "x"),
            Err(CdrError::TooShort(2))
        ));
        assert!(matches!(
            from_cdr::<WindSample>(&bytes[..20], "x"),
            Err(CdrError::Body { .. })
        ));
        let mut xcdr2 = bytes.clone();
        xcdr2[1] = 7;
        assert!(matches!(
            from_cdr::<WindSample>(&xcdr2, "x"),
            Err(CdrError::Encapsulation(0, 7))
        ));
    }

    #[test]
    fn big_endian_decodes() {
        let h = Header::at(3.0);
        let mut be = HEADER_BE.to_vec();
        be.extend(cdr_encoding::to_vec::<Header, byteorder::BigEndian>(&h).unwrap());
        assert_eq!(from_cdr::<Header>(&be, "std_msgs/msg/Header").unwrap(), h);
    }
}
