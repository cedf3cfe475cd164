//! ROS 2 CDR as ROS 2 writes it: a 4-byte encapsulation header (`00 00` big endian, `00 01`
//! little endian, then two option bytes), after which primitives are aligned to their own size
//! counted from the end of that header. Decoding borrows large byte arrays (image and cloud data)
//! from the message buffer, so validating a log never copies its images.

use byteorder::{BigEndian, ByteOrder, LittleEndian};
use serde::{Deserialize, Serialize};

use super::msg::DecodeError;

/// Decodes a ROS 2 CDR message (with its encapsulation header) into `T`.
pub fn decode<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, DecodeError> {
    if bytes.len() < 4 {
        return Err(DecodeError::NoHeader(bytes.len()));
    }
    let body = &bytes[4..];
    let result = match (bytes[0], bytes[1]) {
        (0x00, 0x00) => cdr_encoding::from_bytes::<T, BigEndian>(body),
        (0x00, 0x01) => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        (a, b) => return Err(DecodeError::Encapsulation(a, b)),
    };
    result
        .map(|(value, _)| value)
        .map_err(|e| DecodeError::Cdr(e.to_string()))
}

/// Encodes a message as little-endian ROS 2 CDR with its encapsulation header.
pub fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    encode_with::<T, LittleEndian>(value, [0x00, 0x01, 0x00, 0x00])
}

/// Encodes a message as big-endian ROS 2 CDR (used to test both byte orders).
pub fn encode_big_endian<T: Serialize>(value: &T) -> Vec<u8> {
    encode_with::<T, BigEndian>(value, [0x00, 0x00, 0x00, 0x00])
}

fn encode_with<T: Serialize, BO: ByteOrder>(value: &T, header: [u8; 4]) -> Vec<u8> {
    let mut out = header.to_vec();
    // Serialising plain structs into a Vec cannot fail.
    cdr_encoding::to_writer::<T, BO, _>(&mut out, value).expect("CDR encoding into a Vec");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::ros::msg::*;

    fn image(data: &[u8]) -> Image<'_> {
        Image {
            header: Header {
                stamp: Time { sec: 3, nanosec: 7 },
                frame_id: "cam".into(),
            },
            height: 2,
            width: 3,
            encoding: "16UC1".into(),
            is_bigendian: 0,
            step: 6,
            data,
        }
    }

    #[test]
    fn image_round_trips_in_both_byte_orders() {
        let data: Vec<u8> = (0..12).collect();
        let img = image(&data);
        for bytes in [encode(&img), encode_big_endian(&img)] {
            let back: Image = decode(&bytes).unwrap();
            assert_eq!(back, img);
            back.validate().unwrap();
        }
        // Little endian: header, then u32 sec at offset 4 holds 3.
        let le = encode(&img);
        assert_eq!(&le[..8], &[0, 1, 0, 0, 3, 0, 0, 0]);
        let be = encode_big_endian(&img);
        assert_eq!(&be[..8], &[0, 0, 0, 0, 0, 0, 0, 3]);
    }

    #[test]
    fn alignment_counts_from_after_the_encapsulation_header() {
        // Vector3 after a header with frame_id "a": stamp (8) + len (4) + "a\0" (2) = 14 -> pad to 16.
        let t = TransformStamped {
            header: Header {
                stamp: Time::default(),
                frame_id: "a".into(),
            },
            child_frame_id: String::new(),
            transform: Transform::default(),
        };
        let bytes = encode(&TfMessage {
            transforms: vec![t.clone()],
        });
        let back: TfMessage = decode(&bytes).unwrap();
        assert_eq!(back.transforms[0], t);
    }

    #[test]
    fn short_image_is_rejected_with_sizes() {
        let data = [0u8; 5];
        let err = image(&data).validate().unwrap_err().to_string();
        assert!(err.contains("5 bytes") && err.contains("12 bytes"), "{err}");
    }

    #[test]
    fn unknown_encoding_and_bad_header_are_errors() {
        let data = [0u8; 12];
        let mut img = image(&data);
        img.encoding = "weird".into();
        assert!(
            img.validate()
                .unwrap_err()
                .to_string()
                .contains("unknown image encoding")
        );
        assert_eq!(decode::<StringMsg>(&[0, 1]), Err(DecodeError::NoHeader(2)));
        assert!(matches!(
            decode::<StringMsg>(&[0, 9, 0, 0, 1, 0, 0, 0]),
            Err(DecodeError::Encapsulation(0, 9))
        ));
        // A sequence length that runs past the buffer is an error, not an allocation.
        assert!(matches!(
            decode::<StringMsg>(&[0, 1, 0, 0, 0xff, 0xff, 0xff, 0x7f]),
            Err(DecodeError::Cdr(_))
        ));
    }

    #[test]
    fn camera_info_rejects_nan_intrinsics() {
        let mut ci = CameraInfo {
            k: [500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0],
            ..Default::default()
        };
        ci.validate().unwrap();
        ci.k[2] = f64::NAN;
        assert!(ci.validate().is_err());
        let back: CameraInfo = decode(&encode(&ci)).unwrap();
        assert!(back.k[2].is_nan());
    }
}
