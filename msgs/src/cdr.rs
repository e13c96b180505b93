//! CDR (XCDR1, "plain CDR") encoding with the 4-byte encapsulation header, as ROS 2 puts it on
//! the wire and in bags.
//!
//! Entry points: [`to_cdr`], [`try_to_cdr`], [`from_cdr`]. The body is encoded by
//! [`cdr_encoding`], the serializer RustDDS / `ros2-client` use, so our bytes are the bytes
//! `ros2-client` publishes for the same struct. Alignment is relative to the end of the header.

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::RosMessage;

/// Encapsulation header of little-endian plain CDR (`CDR_LE`), what ROS 2 writes.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Encapsulation header of big-endian plain CDR (`CDR_BE`).
pub const CDR_BE_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];
/// Most trailing bytes [`from_cdr`] accepts after the last member (the payload is padded to a
/// multiple of 4 by some writers, e.g. Fast-CDR).
pub const MAX_TRAILING_PADDING: usize = 3;

/// A CDR payload that cannot be decoded (or a value that cannot be encoded).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CdrError {
    /// Fewer than 4 bytes: no encapsulation header.
    #[error("CDR payload of {len} bytes has no 4-byte encapsulation header")]
    MissingHeader {
        /// Payload length.
        len: usize,
    },
    /// An encapsulation other than plain CDR LE/BE (e.g. XCDR2 or parameter lists).
    #[error(
        "unsupported CDR encapsulation {id:02x?} (want 00 01 little-endian or 00 00 big-endian)"
    )]
    UnsupportedEncapsulation {
        /// The two representation-identifier bytes.
        id: [u8; 2],
    },
    /// The payload ended inside a member (a length larger than the remaining bytes included).
    #[error("{type_name}: CDR payload truncated ({body_len} body bytes)")]
    Truncated {
        /// The type being decoded.
        type_name: &'static str,
        /// Body length after the header.
        body_len: usize,
    },
    /// More bytes left after the last member than padding can explain.
    #[error(
        "{type_name}: {trailing} bytes left after the message (at body offset {consumed}); at most 3 bytes of padding are allowed"
    )]
    TrailingBytes {
        /// The type being decoded.
        type_name: &'static str,
        /// Body bytes consumed by the message.
        consumed: usize,
        /// Bytes left over.
        trailing: usize,
    },
    /// A member's value is invalid (bad bool, bad UTF-8, ...).
    #[error("{type_name}: invalid CDR data: {cause}")]
    Invalid {
        /// The type being decoded (or encoded).
        type_name: &'static str,
        /// What was wrong, from the CDR decoder.
        #[source]
        cause: cdr_encoding::Error,
    },
}

/// Serializes a message: `00 01 00 00` then the little-endian CDR body.
pub fn to_cdr<T: RosMessage>(msg: &T) -> Vec<u8> {
    try_to_cdr(msg).expect("ste-msgs message types always serialize to CDR (tested for every type)")
}

/// Serializes any serde value as little-endian CDR with the encapsulation header. Fails only for
/// shapes CDR cannot express (maps or sequences of unknown length).
pub fn try_to_cdr<T: Serialize>(value: &T) -> Result<Vec<u8>, CdrError> {
    let mut out = Vec::with_capacity(64);
    out.extend_from_slice(&CDR_LE_HEADER);
    cdr_encoding::to_writer::<T, byteorder::LittleEndian, _>(&mut out, value).map_err(|cause| {
        CdrError::Invalid {
            type_name: std::any::type_name::<T>(),
            cause,
        }
    })?;
    Ok(out)
}

/// Deserializes a CDR payload with its encapsulation header (little- or big-endian), allowing up
/// to [`MAX_TRAILING_PADDING`] bytes after the message. Never panics; a sequence length larger
/// than the remaining bytes is [`CdrError::Truncated`] without allocating for it.
pub fn from_cdr<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    let type_name = std::any::type_name::<T>();
    let (header, body) = bytes
        .split_first_chunk::<4>()
        .ok_or(CdrError::MissingHeader { len: bytes.len() })?;
    let result = match [header[0], header[1]] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body),
        [0x00, 0x00] => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(body),
        id => return Err(CdrError::UnsupportedEncapsulation { id }),
    };
    let (value, consumed) = result.map_err(|cause| match cause {
        cdr_encoding::Error::Eof => CdrError::Truncated {
            type_name,
            body_len: body.len(),
        },
        cause => CdrError::Invalid { type_name, cause },
    })?;
    let trailing = body.len().saturating_sub(consumed);
    if trailing > MAX_TRAILING_PADDING {
        return Err(CdrError::TrailingBytes {
            type_name,
            consumed,
            trailing,
        });
    }
    Ok(value)
}
