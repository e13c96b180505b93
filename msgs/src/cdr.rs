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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::random_message;
    use crate::sensor_msgs::LaserScan;
    use crate::std_msgs::{Bool, Empty, String as RosString};

    /// Bytes produced by `rosbags` 0.11.9 (`Typestore.serialize_cdr`, Humble store).
    #[test]
    fn known_bytes_from_rosbags() {
        let s = RosString { data: "ab".into() };
        assert_eq!(to_cdr(&s), [0, 1, 0, 0, 3, 0, 0, 0, b'a', b'b', 0]);
        assert_eq!(to_cdr(&Bool { data: true }), [0, 1, 0, 0, 1]);
        assert_eq!(to_cdr(&Empty::default()), [0, 1, 0, 0, 0]);
    }

    /// Alignment is relative to the end of the header: a float64 after a uint8 starts at body 8.
    #[test]
    fn alignment_is_relative_to_the_body() {
        let st = crate::diagnostic_msgs::DiagnosticStatus {
            level: 0xfe,
            name: "x".into(),
            ..Default::default()
        };
        let b = to_cdr(&st);
        // level at body 0, padding to 4, string length 2 at body 4..8, "x\0" at 8..10.
        assert_eq!(&b[4..14], &[0xfe, 0, 0, 0, 2, 0, 0, 0, b'x', 0]);
        let p = crate::geometry_msgs::PoseStamped::default();
        let b = to_cdr(&p);
        // header: stamp (8) + frame_id len (4) + "\0" (1) = 13, pad to 16, then 7 float64.
        assert_eq!(b.len(), 4 + 16 + 7 * 8);
    }

    macro_rules! roundtrip_all {
        ($($t:ty),*) => {$(
            for seed in 0..100u64 {
                let v: $t = random_message(seed);
                let bytes = to_cdr(&v);
                let back: $t = from_cdr(&bytes).unwrap_or_else(|e| panic!("{} seed {seed}: {e}", stringify!($t)));
                assert_eq!(to_cdr(&back), bytes, "{} seed {seed}", stringify!($t));
                // Up to 3 bytes of padding are accepted, 4 are not.
                for pad in 1..=3 {
                    let mut p = bytes.clone();
                    p.extend(std::iter::repeat_n(0u8, pad));
                    assert_eq!(to_cdr(&from_cdr::<$t>(&p).unwrap()), bytes);
                }
                let mut p = bytes.clone();
                p.extend([0u8; 4]);
                assert!(matches!(from_cdr::<$t>(&p), Err(CdrError::TrailingBytes { .. })));
                // Every strict prefix is an error (it lacks part of the last member), never a panic.
                if seed < 5 {
                    let step = (bytes.len() / 256).max(1);
                    for cut in (0..bytes.len()).step_by(step) {
                        assert!(from_cdr::<$t>(&bytes[..cut]).is_err(), "{} seed {seed} cut {cut}", stringify!($t));
                    }
                }
            }
        )*};
    }

    #[test]
    fn every_type_roundtrips_with_padding_and_never_panics_on_prefixes() {
        crate::for_each_message_type!(roundtrip_all);
    }

    #[test]
    fn big_endian_payloads_decode() {
        let v: LaserScan = random_message(11);
        let mut be = CDR_BE_HEADER.to_vec();
        cdr_encoding::to_writer::<_, byteorder::BigEndian, _>(&mut be, &v).unwrap();
        let back: LaserScan = from_cdr(&be).unwrap();
        assert_eq!(to_cdr(&back), to_cdr(&v));
    }

    #[test]
    fn huge_sequence_length_is_truncated_error_not_allocation() {
        let mut b = to_cdr(&LaserScan::default());
        // ranges length sits right after header(4+4+4+1 -> padded 16)... find it: the first
        // zero u32 after the 7 float32 fields. Body: header 16, 7*4 = 28 -> ranges len at 44.
        b[4 + 44..4 + 48].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(
            from_cdr::<LaserScan>(&b),
            Err(CdrError::Truncated { .. })
        ));
        let mut img = to_cdr(&crate::sensor_msgs::Image::default());
        let n = img.len();
        img[n - 4..].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(
            from_cdr::<crate::sensor_msgs::Image>(&img),
            Err(CdrError::Truncated { .. })
        ));
    }

    #[test]
    fn garbage_gives_typed_errors() {
        assert!(matches!(
            from_cdr::<Bool>(&[0, 1]),
            Err(CdrError::MissingHeader { len: 2 })
        ));
        assert!(matches!(
            from_cdr::<Bool>(&[0, 7, 0, 0, 1]),
            Err(CdrError::UnsupportedEncapsulation { id: [0, 7] })
        ));
        assert!(matches!(
            from_cdr::<Bool>(&[0, 1, 0, 0, 2]),
            Err(CdrError::Invalid { .. })
        ));
        assert!(matches!(
            from_cdr::<RosString>(&[0, 1, 0, 0, 2, 0, 0, 0, 0xff, 0]),
            Err(CdrError::Invalid { .. })
        ));
        let e = from_cdr::<LaserScan>(&[0, 1, 0, 0, 1]).unwrap_err();
        assert!(e.to_string().contains("LaserScan"), "{e}");
    }
}
