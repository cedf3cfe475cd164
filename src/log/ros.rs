//! ROS message types that trial logs carry, decoded without a ROS install: from ROS 2 CDR here,
//! from ROS 1's wire format in [`super::ros1`] ([`decode_wire`] picks by the channel's encoding).
//!
//! CDR as ROS 2 writes it: a 4-byte encapsulation header (`00 00` big endian, `00 01` little
//! endian, then two option bytes), after which primitives are aligned to their own size counted
//! from the end of that header. Decoding borrows large byte arrays (image and cloud data) from the
//! message buffer, so validating a log never copies its images.

use byteorder::{BigEndian, ByteOrder, LittleEndian};
use serde::{Deserialize, Serialize, de::DeserializeOwned};

/// Schema names (ROS 2 style) this module decodes.
pub mod schema {
    pub const IMAGE: &str = "sensor_msgs/msg/Image";
    pub const CAMERA_INFO: &str = "sensor_msgs/msg/CameraInfo";
    pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
    pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
    pub const STRING: &str = "std_msgs/msg/String";
    pub const POINT_CLOUD2: &str = "sensor_msgs/msg/PointCloud2";
    pub const COMPRESSED_IMAGE: &str = "sensor_msgs/msg/CompressedImage";

    /// A schema name in the ROS 2 style: ROS 1's `sensor_msgs/Image` is `sensor_msgs/msg/Image`.
    pub fn canonical(name: &str) -> std::borrow::Cow<'_, str> {
        match name.split_once('/') {
            Some((pkg, ty)) if !ty.contains('/') && !pkg.is_empty() => {
                format!("{pkg}/msg/{ty}").into()
            }
            _ => name.into(),
        }
    }
}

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
    T: Deserialize<'a> + super::ros1::Ros1<'a>,
{
    match wire {
        Wire::Cdr => decode(bytes),
        Wire::Ros1 => super::ros1::decode(bytes),
    }
}

/// Why a message could not be decoded or failed validation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error("CDR payload of {0} bytes is shorter than its 4-byte encapsulation header")]
    NoHeader(usize),
    #[error(
        "unsupported CDR encapsulation 0x{0:02x}{1:02x} (only plain CDR, big or little endian)"
    )]
    Encapsulation(u8, u8),
    #[error("CDR decode failed: {0}")]
    Cdr(String),
    #[error("{0}")]
    Invalid(String),
}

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

/// Decodes an owned value (no borrowed fields).
pub fn decode_owned<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    decode::<T>(bytes)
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

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    pub fn from_ns(ns: u64) -> Self {
        Time {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
    pub fn as_ns(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `sensor_msgs/msg/Image`; `data` borrows from the message buffer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Image<'a> {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub encoding: String,
    pub is_bigendian: u8,
    pub step: u32,
    #[serde(borrow, with = "serde_bytes")]
    pub data: &'a [u8],
}

/// Image encodings of `sensor_msgs/image_encodings.hpp` with their bytes per pixel.
pub fn bytes_per_pixel(encoding: &str) -> Option<u32> {
    let n = match encoding {
        "mono8" | "8UC1" | "8SC1" | "bayer_rggb8" | "bayer_bggr8" | "bayer_gbrg8"
        | "bayer_grbg8" => 1,
        "mono16" | "16UC1" | "16SC1" | "8UC2" | "8SC2" | "yuv422" | "uyvy" | "yuyv"
        | "yuv422_yuy2" | "bayer_rggb16" | "bayer_bggr16" | "bayer_gbrg16" | "bayer_grbg16" => 2,
        "rgb8" | "bgr8" | "8UC3" | "8SC3" => 3,
        "rgba8" | "bgra8" | "32FC1" | "32SC1" | "8UC4" | "8SC4" | "16UC2" | "16SC2" => 4,
        "rgb16" | "bgr16" | "16UC3" | "16SC3" => 6,
        "rgba16" | "bgra16" | "32FC2" | "32SC2" | "64FC1" | "16UC4" | "16SC4" => 8,
        "32FC3" | "32SC3" => 12,
        "32FC4" | "32SC4" | "64FC2" => 16,
        "64FC3" => 24,
        "64FC4" => 32,
        _ => return None,
    };
    Some(n)
}

impl Image<'_> {
    /// Checks the encoding is known and that `data` holds `step * height` bytes with
    /// `step >= width * bytes_per_pixel`.
    pub fn validate(&self) -> Result<(), DecodeError> {
        let bpp = bytes_per_pixel(&self.encoding).ok_or_else(|| {
            DecodeError::Invalid(format!("unknown image encoding {:?}", self.encoding))
        })?;
        let min_step = self.width as u64 * bpp as u64;
        if (self.step as u64) < min_step {
            return Err(DecodeError::Invalid(format!(
                "image step {} is smaller than width {} x {} bytes per pixel ({})",
                self.step, self.width, bpp, self.encoding
            )));
        }
        let need = self.step as u64 * self.height as u64;
        if self.data.len() as u64 != need {
            return Err(DecodeError::Invalid(format!(
                "image data has {} bytes but step {} x height {} = {} bytes",
                self.data.len(),
                self.step,
                self.height,
                need
            )));
        }
        Ok(())
    }
}

/// `sensor_msgs/msg/CompressedImage`, as image_transport's `compressed` and `compressedDepth`
/// plugins write it; `format` says how `data` is compressed (see [`super::depth`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage<'a> {
    pub header: Header,
    pub format: String,
    #[serde(borrow, with = "serde_bytes")]
    pub data: &'a [u8],
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RegionOfInterest {
    pub x_offset: u32,
    pub y_offset: u32,
    pub height: u32,
    pub width: u32,
    pub do_rectify: bool,
}

/// `sensor_msgs/msg/CameraInfo`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CameraInfo {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub distortion_model: String,
    pub d: Vec<f64>,
    pub k: [f64; 9],
    pub r: [f64; 9],
    pub p: [f64; 12],
    pub binning_x: u32,
    pub binning_y: u32,
    pub roi: RegionOfInterest,
}

impl CameraInfo {
    /// Checks that the intrinsics are finite and usable (positive focal lengths).
    pub fn validate(&self) -> Result<(), DecodeError> {
        if self.k.iter().chain(&self.d).any(|v| !v.is_finite()) {
            return Err(DecodeError::Invalid(
                "camera intrinsics K or D contain NaN or infinity".into(),
            ));
        }
        if self.k[0] <= 0.0 || self.k[4] <= 0.0 {
            return Err(DecodeError::Invalid(format!(
                "camera focal lengths fx={} fy={} must be positive",
                self.k[0], self.k[4]
            )));
        }
        Ok(())
    }
    pub fn fx(&self) -> f64 {
        self.k[0]
    }
    pub fn fy(&self) -> f64 {
        self.k[4]
    }
    pub fn cx(&self) -> f64 {
        self.k[2]
    }
    pub fn cy(&self) -> f64 {
        self.k[5]
    }
}

/// `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

impl JointState {
    pub fn validate(&self) -> Result<(), DecodeError> {
        if self.position.len() != self.name.len() {
            return Err(DecodeError::Invalid(format!(
                "joint state names {} joints but has {} positions",
                self.name.len(),
                self.position.len()
            )));
        }
        Ok(())
    }
    /// The position of the named joint, when present and finite.
    pub fn position_of(&self, joint: &str) -> Option<f64> {
        let i = self.name.iter().position(|n| n == joint)?;
        self.position.get(i).copied().filter(|v| v.is_finite())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}

impl TfMessage {
    pub fn validate(&self) -> Result<(), DecodeError> {
        for t in &self.transforms {
            let tr = &t.transform;
            let v = [
                tr.translation.x,
                tr.translation.y,
                tr.translation.z,
                tr.rotation.x,
                tr.rotation.y,
                tr.rotation.z,
                tr.rotation.w,
            ];
            if v.iter().any(|x| !x.is_finite()) {
                return Err(DecodeError::Invalid(format!(
                    "transform {} -> {} is not finite",
                    t.header.frame_id, t.child_frame_id
                )));
            }
            let n = (tr.rotation.x.powi(2)
                + tr.rotation.y.powi(2)
                + tr.rotation.z.powi(2)
                + tr.rotation.w.powi(2))
            .sqrt();
            if (n - 1.0).abs() > 1e-3 {
                return Err(DecodeError::Invalid(format!(
                    "transform {} -> {} has a rotation of norm {n:.4}, not a unit quaternion",
                    t.header.frame_id, t.child_frame_id
                )));
            }
        }
        Ok(())
    }
}

/// `std_msgs/msg/String`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StringMsg {
    pub data: String,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PointField {
    pub name: String,
    pub offset: u32,
    pub datatype: u8,
    pub count: u32,
}

/// `sensor_msgs/msg/PointCloud2`; `data` borrows from the message buffer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointCloud2<'a> {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub fields: Vec<PointField>,
    pub is_bigendian: bool,
    pub point_step: u32,
    pub row_step: u32,
    #[serde(borrow, with = "serde_bytes")]
    pub data: &'a [u8],
    pub is_dense: bool,
}

impl PointCloud2<'_> {
    pub fn validate(&self) -> Result<(), DecodeError> {
        let need = self.row_step as u64 * self.height as u64;
        if (self.row_step as u64) < self.point_step as u64 * self.width as u64
            || self.data.len() as u64 != need
        {
            return Err(DecodeError::Invalid(format!(
                "point cloud data has {} bytes but row_step {} x height {} = {need} (point_step {}, width {})",
                self.data.len(),
                self.row_step,
                self.height,
                self.point_step,
                self.width
            )));
        }
        Ok(())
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

/// `ros2msg` schema texts for the messages the recorder writes, with their dependencies, in the
/// layout `ros2 bag record` uses, so independent readers (e.g. `mcap-ros2-support`) can decode them.
pub mod definitions {
    const SEP: &str =
        "================================================================================\n";
    const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
    const HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";

    fn with_deps(main: &str, deps: &[&str]) -> String {
        let mut s = main.to_string();
        for d in deps {
            s.push_str(SEP);
            s.push_str(d);
        }
        s
    }

    pub fn image() -> String {
        with_deps(
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
            &[HEADER, TIME],
        )
    }
    pub fn camera_info() -> String {
        with_deps(
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi\n",
            &[
                HEADER,
                TIME,
                "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
            ],
        )
    }
    pub fn joint_state() -> String {
        with_deps(
            "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
            &[HEADER, TIME],
        )
    }
    pub fn tf_message() -> String {
        with_deps(
            "geometry_msgs/TransformStamped[] transforms\n",
            &[
                "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
                HEADER,
                TIME,
                "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
                "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n",
                "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
            ],
        )
    }
    pub fn string() -> String {
        "string data\n".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
