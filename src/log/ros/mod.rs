//! The wire formats of ROS messages, decoded without a ROS install: ROS 2 CDR ([`cdr`]) and
//! ROS 1 ([`ros1`], as `mcap convert` stores it), both into the same types ([`msg`]); depth
//! images, raw or compressed, into metres ([`depth`]). This module is the dispatcher above them:
//! [`decode_wire`] picks the format by a channel's message encoding.

pub mod cdr;
pub mod depth;
pub mod msg;
pub mod ros1;

use serde::{Deserialize, Serialize};

pub use msg::*;

/// The wire formats messages are decoded from, by a channel's message encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Wire {
    /// ROS 2 CDR (`cdr`).
    Cdr,
    /// ROS 1 (`ros1`).
    Ros1,
}

impl Wire {
    pub fn of(message_encoding: &str) -> Option<Wire> {
        match message_encoding {
            "cdr" => Some(Wire::Cdr),
            "ros1" => Some(Wire::Ros1),
            _ => None,
        }
    }
}

/// Decodes a message of either wire format into `T`.
pub fn decode_wire<'a, T>(wire: Wire, bytes: &'a [u8]) -> Result<T, DecodeError>
where
    T: Deserialize<'a> + ros1::Ros1<'a>,
{
    match wire {
        Wire::Cdr => cdr::decode(bytes),
        Wire::Ros1 => ros1::decode(bytes),
    }
}

/// Decodes and validates a message of a known schema, so a log can be checked message by message.
/// Returns `None` for schemas this module does not know.
pub fn validate_known(
    wire: Wire,
    schema_name: &str,
    bytes: &[u8],
) -> Option<Result<(), DecodeError>> {
    let r = match &*schema::canonical(schema_name) {
        schema::IMAGE => decode_wire::<Image>(wire, bytes).and_then(|m| m.validate()),
        schema::CAMERA_INFO => decode_wire::<CameraInfo>(wire, bytes).and_then(|m| m.validate()),
        schema::JOINT_STATE => decode_wire::<JointState>(wire, bytes).and_then(|m| m.validate()),
        schema::TF_MESSAGE => decode_wire::<TfMessage>(wire, bytes).and_then(|m| m.validate()),
        schema::STRING => decode_wire::<StringMsg>(wire, bytes).map(|_| ()),
        schema::POINT_CLOUD2 => decode_wire::<PointCloud2>(wire, bytes).and_then(|m| m.validate()),
        schema::COMPRESSED_IMAGE => decode_wire::<CompressedImage>(wire, bytes).map(|_| ()),
        _ => return None,
    };
    Some(r)
}
