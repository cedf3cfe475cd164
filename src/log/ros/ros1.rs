//! ROS 1 messages as `mcap convert` and `mcap-ros1-support` store them (channel message encoding
//! `ros1`, schema encoding `ros1msg`), read into the same types as the ROS 2 ones ([`super::msg`]).
//!
//! The wire format: little endian, no alignment or padding; strings and variable-length arrays
//! are prefixed by a u32 count (strings without a NUL); fixed arrays have no prefix; `time` is two
//! u32 (seconds, nanoseconds); `Header` is `uint32 seq, time stamp, string frame_id`. Every count
//! is checked against the bytes left before anything is allocated, and byte arrays (image data)
//! are borrowed from the message buffer. A writer ([`Writer`]) serves the tests and the fuzz seeds.

use super::msg::{
    CameraInfo, CompressedImage, DecodeError, Header, Image, JointState, PointCloud2, PointField,
    Quaternion, RegionOfInterest, StringMsg, TfMessage, Time, Transform, TransformStamped, Vector3,
};

/// A cursor over one message's bytes.
pub struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

fn short(what: &str, need: usize, at: usize, have: usize) -> DecodeError {
    DecodeError::Invalid(format!(
        "ROS 1 message ends inside {what}: {need} bytes needed at offset {at}, {} left",
        have.saturating_sub(at)
    ))
}

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Reader { buf, at: 0 }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], DecodeError> {
        if self.buf.len() - self.at < n {
            return Err(short(what, n, self.at, self.buf.len()));
        }
        let s = &self.buf[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], DecodeError> {
        Ok(self.take(N, what)?.try_into().expect("N bytes"))
    }
    pub fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.take(1, "a uint8")?[0])
    }
    pub fn bool(&mut self) -> Result<bool, DecodeError> {
        Ok(self.u8()? != 0)
    }
    pub fn u32(&mut self) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.array("a uint32")?))
    }
    pub fn f64(&mut self) -> Result<f64, DecodeError> {
        Ok(f64::from_le_bytes(self.array("a float64")?))
    }
    /// A count of elements of at least `min_size` bytes each, checked against the bytes left.
    fn count(&mut self, min_size: usize, what: &str) -> Result<usize, DecodeError> {
        let n = self.u32()? as usize;
        let left = self.buf.len() - self.at;
        if n.saturating_mul(min_size) > left {
            return Err(DecodeError::Invalid(format!(
                "ROS 1 {what} claims {n} elements at offset {} but only {left} bytes are left",
                self.at - 4
            )));
        }
        Ok(n)
    }
    pub fn bytes(&mut self) -> Result<&'a [u8], DecodeError> {
        let n = self.count(1, "uint8[]")?;
        self.take(n, "a uint8[]")
    }
    pub fn string(&mut self) -> Result<String, DecodeError> {
        let n = self.count(1, "string")?;
        let raw = self.take(n, "a string")?;
        String::from_utf8(raw.to_vec())
            .map_err(|_| DecodeError::Invalid("ROS 1 string is not UTF-8".into()))
    }
    pub fn strings(&mut self) -> Result<Vec<String>, DecodeError> {
        let n = self.count(4, "string[]")?;
        (0..n).map(|_| self.string()).collect()
    }
    pub fn f64s(&mut self) -> Result<Vec<f64>, DecodeError> {
        let n = self.count(8, "float64[]")?;
        (0..n).map(|_| self.f64()).collect()
    }
    fn f64_array<const N: usize>(&mut self) -> Result<[f64; N], DecodeError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64()?;
        }
        Ok(out)
    }
    pub fn time(&mut self) -> Result<Time, DecodeError> {
        let sec = self.u32()?;
        let nanosec = self.u32()?;
        Ok(Time {
            sec: sec as i32,
            nanosec,
        })
    }
    /// `std_msgs/Header`; its `seq` is dropped (ROS 2 has none).
    pub fn header(&mut self) -> Result<Header, DecodeError> {
        let _seq = self.u32()?;
        Ok(Header {
            stamp: self.time()?,
            frame_id: self.string()?,
        })
    }
    /// The message must end where its fields do.
    fn end(&self) -> Result<(), DecodeError> {
        if self.at != self.buf.len() {
            return Err(DecodeError::Invalid(format!(
                "ROS 1 message has {} bytes after its last field",
                self.buf.len() - self.at
            )));
        }
        Ok(())
    }
}

/// A message type readable from ROS 1's wire format.
pub trait Ros1<'a>: Sized {
    fn read(r: &mut Reader<'a>) -> Result<Self, DecodeError>;
}

/// Decodes a whole ROS 1 message; trailing bytes are an error.
pub fn decode<'a, T: Ros1<'a>>(bytes: &'a [u8]) -> Result<T, DecodeError> {
    let mut r = Reader::new(bytes);
    let v = T::read(&mut r)?;
    r.end()?;
    Ok(v)
}

impl<'a> Ros1<'a> for Image<'a> {
    fn read(r: &mut Reader<'a>) -> Result<Self, DecodeError> {
        Ok(Image {
            header: r.header()?,
            height: r.u32()?,
            width: r.u32()?,
            encoding: r.string()?,
            is_bigendian: r.u8()?,
            step: r.u32()?,
            data: r.bytes()?,
        })
    }
}

impl<'a> Ros1<'a> for CompressedImage<'a> {
    fn read(r: &mut Reader<'a>) -> Result<Self, DecodeError> {
        Ok(CompressedImage {
            header: r.header()?,
            format: r.string()?,
            data: r.bytes()?,
        })
    }
}

impl Ros1<'_> for CameraInfo {
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(CameraInfo {
            header: r.header()?,
            height: r.u32()?,
            width: r.u32()?,
            distortion_model: r.string()?,
            d: r.f64s()?,
            k: r.f64_array()?,
            r: r.f64_array()?,
            p: r.f64_array()?,
            binning_x: r.u32()?,
            binning_y: r.u32()?,
            roi: RegionOfInterest {
                x_offset: r.u32()?,
                y_offset: r.u32()?,
                height: r.u32()?,
                width: r.u32()?,
                do_rectify: r.bool()?,
            },
        })
    }
}

impl Ros1<'_> for JointState {
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(JointState {
            header: r.header()?,
            name: r.strings()?,
            position: r.f64s()?,
            velocity: r.f64s()?,
            effort: r.f64s()?,
        })
    }
}

impl Ros1<'_> for TfMessage {
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        // Header (4 + 8 + 4), child frame (4) and transform (7 x 8) at least.
        let n = r.count(76, "geometry_msgs/TransformStamped[]")?;
        let mut transforms = Vec::with_capacity(n);
        for _ in 0..n {
            let header = r.header()?;
            let child_frame_id = r.string()?;
            let t = r.f64_array::<7>()?;
            transforms.push(TransformStamped {
                header,
                child_frame_id,
                transform: Transform {
                    translation: Vector3 {
                        x: t[0],
                        y: t[1],
                        z: t[2],
                    },
                    rotation: Quaternion {
                        x: t[3],
                        y: t[4],
                        z: t[5],
                        w: t[6],
                    },
                },
            });
        }
        Ok(TfMessage { transforms })
    }
}

impl Ros1<'_> for StringMsg {
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(StringMsg { data: r.string()? })
    }
}

impl<'a> Ros1<'a> for PointCloud2<'a> {
    fn read(r: &mut Reader<'a>) -> Result<Self, DecodeError> {
        let header = r.header()?;
        let height = r.u32()?;
        let width = r.u32()?;
        let n = r.count(13, "sensor_msgs/PointField[]")?;
        let mut fields = Vec::with_capacity(n);
        for _ in 0..n {
            fields.push(PointField {
                name: r.string()?,
                offset: r.u32()?,
                datatype: r.u8()?,
                count: r.u32()?,
            });
        }
        Ok(PointCloud2 {
            header,
            height,
            width,
            fields,
            is_bigendian: r.bool()?,
            point_step: r.u32()?,
            row_step: r.u32()?,
            data: r.bytes()?,
            is_dense: r.bool()?,
        })
    }
}

/// Writes ROS 1 messages (for tests and fuzz seeds; logs from real rigs come from ROS 1 tools).
#[derive(Default)]
pub struct Writer {
    pub out: Vec<u8>,
}

impl Writer {
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.out.push(v);
        self
    }
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.out.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.out.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn bytes(&mut self, v: &[u8]) -> &mut Self {
        self.u32(v.len() as u32);
        self.out.extend_from_slice(v);
        self
    }
    pub fn string(&mut self, v: &str) -> &mut Self {
        self.bytes(v.as_bytes())
    }
    pub fn header(&mut self, seq: u32, h: &Header) -> &mut Self {
        self.u32(seq)
            .u32(h.stamp.sec as u32)
            .u32(h.stamp.nanosec)
            .string(&h.frame_id)
    }
    pub fn image(&mut self, img: &Image<'_>) -> &mut Self {
        self.header(0, &img.header)
            .u32(img.height)
            .u32(img.width)
            .string(&img.encoding)
            .u8(img.is_bigendian)
            .u32(img.step)
            .bytes(img.data)
    }
    pub fn joint_state(&mut self, js: &JointState) -> &mut Self {
        self.header(0, &js.header).u32(js.name.len() as u32);
        for n in &js.name {
            self.string(n);
        }
        for v in [&js.position, &js.velocity, &js.effort] {
            self.u32(v.len() as u32);
            for x in v {
                self.f64(*x);
            }
        }
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> Header {
        Header {
            stamp: Time {
                sec: 12,
                nanosec: 34,
            },
            frame_id: "camera_depth_optical_frame".into(),
        }
    }

    #[test]
    fn image_and_joint_state_round_trip() {
        let data: Vec<u8> = (0..24).collect();
        let img = Image {
            header: header(),
            height: 2,
            width: 6,
            encoding: "16UC1".into(),
            is_bigendian: 0,
            step: 12,
            data: &data,
        };
        let mut w = Writer::default();
        w.image(&img);
        // seq, stamp, frame id without a NUL: no padding anywhere.
        assert_eq!(w.out.len(), 4 + 8 + 4 + 26 + 4 + 4 + 4 + 5 + 1 + 4 + 4 + 24);
        let back: Image = decode(&w.out).unwrap();
        assert_eq!(back, img);
        assert!(std::ptr::eq(
            back.data.as_ptr(),
            w.out[w.out.len() - 24..].as_ptr()
        ));
        let js = JointState {
            header: header(),
            name: vec!["fr3_finger_joint1".into(), "fr3_finger_joint2".into()],
            position: vec![0.02, 0.0175],
            velocity: vec![],
            effort: vec![],
        };
        let mut w = Writer::default();
        w.joint_state(&js);
        assert_eq!(decode::<JointState>(&w.out).unwrap(), js);
    }

    #[test]
    fn counts_beyond_the_message_are_errors_before_allocating() {
        let mut w = Writer::default();
        w.header(0, &header()).u32(u32::MAX);
        let e = decode::<JointState>(&w.out).unwrap_err().to_string();
        assert!(e.contains("claims 4294967295 elements"), "{e}");
        let mut w = Writer::default();
        w.string("x").u8(0);
        let e = decode::<StringMsg>(&w.out).unwrap_err().to_string();
        assert!(e.contains("1 bytes after its last field"), "{e}");
        assert!(decode::<TfMessage>(&[1, 0, 0]).is_err());
    }
}
