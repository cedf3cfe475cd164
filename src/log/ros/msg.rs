//! The ROS message types trial logs carry (the same types whichever wire format they were read
//! from), their schema names and `ros2msg` definitions, and their checks.

use serde::{Deserialize, Serialize};

pub use crate::log::types::DecodeError;
use crate::log::types::Intrinsics;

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
    /// The info a recorder writes for a pinhole camera with intrinsics `k` (and its distortion
    /// model and coefficients), in optical frame `frame`: K, the identity R, and P = [K | 0].
    pub fn pinhole(k: &Intrinsics, frame: &str) -> CameraInfo {
        let (fx, fy, cx, cy) = (k.fx, k.fy, k.cx, k.cy);
        CameraInfo {
            header: Header {
                stamp: Time::default(),
                frame_id: frame.into(),
            },
            height: k.height,
            width: k.width,
            distortion_model: k.distortion_model.clone(),
            d: k.d.clone(),
            k: [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            ..Default::default()
        }
    }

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

impl TransformStamped {
    /// `child` in `parent` at `t_ns`: translation `xyz` (metres), rotation `xyzw`.
    pub fn new(parent: &str, child: &str, t_ns: u64, xyz: [f64; 3], xyzw: [f64; 4]) -> Self {
        TransformStamped {
            header: Header {
                stamp: Time::from_ns(t_ns),
                frame_id: parent.into(),
            },
            child_frame_id: child.into(),
            transform: Transform {
                translation: Vector3 {
                    x: xyz[0],
                    y: xyz[1],
                    z: xyz[2],
                },
                rotation: Quaternion {
                    x: xyzw[0],
                    y: xyzw[1],
                    z: xyzw[2],
                    w: xyzw[3],
                },
            },
        }
    }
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
