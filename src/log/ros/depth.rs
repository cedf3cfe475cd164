//! Depth frames into metres: a raw `sensor_msgs/msg/Image` (`16UC1` millimetres or `32FC1`
//! metres, [`DepthImage::from_ros`]) and compressed ones (`sensor_msgs/msg/CompressedImage`) as
//! ROS image_transport writes them ([`DepthImage::from_compressed`]).
//!
//! A compressed frame's `format` string says which:
//! - `"16UC1; compressedDepth png"`, `"...; compressedDepth rvl"`, or a bare `"16UC1;
//!   compressedDepth"` (PNG, as Humble and Iron write it): `data` is a 12-byte ConfigHeader
//!   (int32 format, float32 depthQuantA and depthQuantB, little endian), then a 16-bit greyscale
//!   PNG of millimetres, or for RVL u32 columns, u32 rows and the RVL stream.
//! - `"32FC1; compressedDepth ..."`: the same, but the 16-bit values are quantised inverse
//!   depth, `d = A / (v - B)` metres, 0 = no reading.
//! - `"16UC1; png compressed ..."` (the plain `compressed` transport): `data` is the PNG itself.
//!
//! JPEG cannot hold 16-bit depth; it and any other format are errors naming the format. Sizes
//! are checked against [`MAX_PIXELS`] before anything is allocated. [`rvl`] is the codec of
//! Wilson's "Fast Lossless Depth Image Compression" (2017).

use std::io::Cursor;

use super::msg::{CompressedImage, DecodeError, Image};
use crate::log::types::DepthImage;

fn invalid(problem: String) -> DecodeError {
    DecodeError::Invalid(problem)
}

/// The most pixels a compressed depth frame may claim (4096 x 4096).
pub const MAX_PIXELS: u64 = 1 << 24;

const CONFIG_HEADER: usize = 12;
const PNG_SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";

/// How a compressed frame's `data` is laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// ConfigHeader + 16-bit PNG (`compressedDepth png`, or bare `compressedDepth`).
    DepthPng,
    /// ConfigHeader + columns, rows, RVL stream (`compressedDepth rvl`).
    DepthRvl,
    /// A 16-bit PNG without header (the `compressed` transport).
    Png,
}

/// What a `format` string names: the image encoding and the layout of `data`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Format {
    pub encoding: String,
    pub layout: Layout,
}

/// Parses image_transport's `format` string.
pub fn parse_format(format: &str) -> Result<Format, DecodeError> {
    let (encoding, rest) = match format.split_once(';') {
        Some((e, r)) => (e.trim(), r.trim()),
        // No ';' at all: compressedDepth's decoders take it as PNG.
        None => ("16UC1", "compressedDepth png"),
    };
    let words: Vec<&str> = rest.split_whitespace().collect();
    let layout = match words.as_slice() {
        ["compressedDepth"] | ["compressedDepth", "png"] => Layout::DepthPng,
        ["compressedDepth", "rvl"] => Layout::DepthRvl,
        ["png", "compressed", ..] | ["png"] => Layout::Png,
        _ => {
            return Err(invalid(format!(
                "compressed depth format {format:?} is not supported (expected compressedDepth png/rvl, or png compressed)"
            )));
        }
    };
    let encoding = if encoding.is_empty() {
        "16UC1"
    } else {
        encoding
    };
    match (encoding, layout) {
        ("16UC1" | "mono16", _) | ("32FC1", Layout::DepthPng | Layout::DepthRvl) => {}
        _ => {
            return Err(invalid(format!(
                "compressed depth format {format:?}: encoding {encoding:?} is not a depth encoding this layout holds (16UC1, or 32FC1 in compressedDepth)"
            )));
        }
    }
    Ok(Format {
        encoding: encoding.to_string(),
        layout,
    })
}

/// The cheap check made when a log is opened: a supported format and data that can hold it.
pub fn check(img: &CompressedImage<'_>) -> Result<Format, DecodeError> {
    let f = parse_format(&img.format)?;
    let need = match f.layout {
        Layout::DepthPng => CONFIG_HEADER + PNG_SIGNATURE.len(),
        Layout::DepthRvl => CONFIG_HEADER + 8,
        Layout::Png => PNG_SIGNATURE.len(),
    };
    if img.data.len() < need {
        return Err(invalid(format!(
            "compressed depth ({}) has {} bytes of data, fewer than the {need} its format needs",
            img.format,
            img.data.len()
        )));
    }
    Ok(f)
}

fn le_f32(b: &[u8]) -> f32 {
    f32::from_le_bytes(b.try_into().expect("4 bytes"))
}
fn le_u32(b: &[u8]) -> u32 {
    u32::from_le_bytes(b.try_into().expect("4 bytes"))
}

fn check_size(width: u64, height: u64) -> Result<(), DecodeError> {
    if width == 0 || height == 0 {
        return Err(invalid(format!("empty depth image ({width} x {height})")));
    }
    if width * height > MAX_PIXELS {
        return Err(invalid(format!(
            "depth image of {width} x {height} pixels is larger than the {MAX_PIXELS} pixels allowed"
        )));
    }
    Ok(())
}

/// Decodes a 16-bit greyscale PNG: (width, height, values).
pub fn decode_png16(data: &[u8]) -> Result<(u32, u32, Vec<u16>), DecodeError> {
    let mut decoder = png::Decoder::new_with_limits(
        Cursor::new(data),
        png::Limits {
            bytes: (MAX_PIXELS * 2) as usize + (1 << 20),
        },
    );
    decoder.set_transformations(png::Transformations::IDENTITY);
    let mut reader = decoder
        .read_info()
        .map_err(|e| invalid(format!("PNG: {e}")))?;
    let info = reader.info();
    let (w, h) = (info.width, info.height);
    if (info.color_type, info.bit_depth) != (png::ColorType::Grayscale, png::BitDepth::Sixteen) {
        return Err(invalid(format!(
            "PNG of {w} x {h} is {:?} {:?}-bit; depth needs 16-bit greyscale",
            info.color_type, info.bit_depth as u8
        )));
    }
    check_size(w as u64, h as u64)?;
    let mut buf = vec![0u8; w as usize * h as usize * 2];
    reader
        .next_frame(&mut buf)
        .map_err(|e| invalid(format!("PNG: {e}")))?;
    // PNG samples are big endian.
    let values = buf
        .chunks_exact(2)
        .map(|p| u16::from_be_bytes([p[0], p[1]]))
        .collect();
    Ok((w, h, values))
}

/// Encodes 16-bit greyscale values as a PNG (the simulator's and the tests' compressed frames).
pub fn encode_png16(width: u32, height: u32, values: &[u16]) -> Vec<u8> {
    assert_eq!(values.len(), width as usize * height as usize);
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, width, height);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Sixteen);
    enc.set_compression(png::Compression::Fast);
    let mut w = enc.write_header().expect("PNG header into a Vec");
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_be_bytes()).collect();
    w.write_image_data(&bytes).expect("PNG data into a Vec");
    w.finish().expect("PNG end into a Vec");
    out
}

impl DepthImage {
    /// Converts a validated ROS image (`16UC1` millimetres or `32FC1` metres) to metres.
    /// Everything [`DepthImage::from_ros`] checks, without converting a pixel: a raw image that
    /// passes always decodes.
    pub fn check_ros(img: &Image<'_>) -> Result<(), DecodeError> {
        img.validate()?;
        let (w, h) = (img.width, img.height);
        if w == 0 || h == 0 {
            // Also keeps `chunks_exact` in `from_ros` from a zero step (found by fuzzing).
            return Err(invalid(format!("empty depth image ({w} x {h})")));
        }
        match img.encoding.as_str() {
            "16UC1" | "mono16" | "32FC1" => Ok(()),
            other => Err(invalid(format!(
                "depth encoding {other:?} is not supported (expected 16UC1 or 32FC1)"
            ))),
        }
    }

    pub fn from_ros(img: &Image<'_>, stamp_ns: u64) -> Result<Self, DecodeError> {
        Self::check_ros(img)?;
        let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
        let mut depth = Vec::with_capacity(w * h);
        let big = img.is_bigendian != 0;
        match img.encoding.as_str() {
            "16UC1" | "mono16" => {
                for row in img.data.chunks_exact(step).take(h) {
                    for px in row[..w * 2].chunks_exact(2) {
                        let mm = if big {
                            u16::from_be_bytes([px[0], px[1]])
                        } else {
                            u16::from_le_bytes([px[0], px[1]])
                        };
                        depth.push(if mm == 0 {
                            f32::NAN
                        } else {
                            mm as f32 / 1000.0
                        });
                    }
                }
            }
            "32FC1" => {
                for row in img.data.chunks_exact(step).take(h) {
                    for px in row[..w * 4].chunks_exact(4) {
                        let b = [px[0], px[1], px[2], px[3]];
                        let m = if big {
                            f32::from_be_bytes(b)
                        } else {
                            f32::from_le_bytes(b)
                        };
                        depth.push(if m.is_finite() && m > 0.0 {
                            m
                        } else {
                            f32::NAN
                        });
                    }
                }
            }
            other => {
                return Err(invalid(format!(
                    "depth encoding {other:?} is not supported (expected 16UC1 or 32FC1)"
                )));
            }
        }
        Ok(DepthImage {
            width: img.width,
            height: img.height,
            frame_id: img.header.frame_id.clone(),
            stamp_ns,
            depth_m: depth,
        })
    }
}

impl DepthImage {
    /// Decodes a compressed depth frame to metres (0 and NaN readings become NaN).
    pub fn from_compressed(img: &CompressedImage<'_>, stamp_ns: u64) -> Result<Self, DecodeError> {
        let f = check(img)?;
        let d = img.data;
        let (w, h, values) = match f.layout {
            Layout::Png => decode_png16(d)?,
            Layout::DepthPng => decode_png16(&d[CONFIG_HEADER..])?,
            Layout::DepthRvl => {
                let body = &d[CONFIG_HEADER..];
                let (w, h) = (le_u32(&body[..4]), le_u32(&body[4..8]));
                check_size(w as u64, h as u64)?;
                // image_transport's own check: RVL packs at best 4 pixels per byte here, so
                // more than 5 per byte of data is a corrupt size.
                if w as u64 * h as u64 > d.len() as u64 * 5 {
                    return Err(invalid(format!(
                        "RVL image claims {w} x {h} pixels from {} bytes of data",
                        d.len()
                    )));
                }
                let v = rvl::decode(&body[8..], w as usize * h as usize)?;
                (w, h, v)
            }
        };
        let depth_m = if f.encoding == "32FC1" {
            let (a, b) = (le_f32(&d[4..8]), le_f32(&d[8..12]));
            values
                .iter()
                .map(|&v| {
                    let m = if v == 0 { f32::NAN } else { a / (v as f32 - b) };
                    if m.is_finite() && m > 0.0 {
                        m
                    } else {
                        f32::NAN
                    }
                })
                .collect()
        } else {
            values
                .iter()
                .map(|&mm| {
                    if mm == 0 {
                        f32::NAN
                    } else {
                        mm as f32 / 1000.0
                    }
                })
                .collect()
        };
        Ok(DepthImage {
            width: w,
            height: h,
            frame_id: img.header.frame_id.clone(),
            stamp_ns,
            depth_m,
        })
    }
}

/// compressedDepth's 32FC1 quantisation, `v = A / d + B` with `A = z0 (z0 + 1)` and
/// `B = 1 - A / depth_max` (image_transport's defaults z0 = 100, depth_max = 10 m).
pub fn inverse_depth_params(z0: f32, depth_max: f32) -> (f32, f32) {
    let a = z0 * (z0 + 1.0);
    (a, 1.0 - a / depth_max)
}

/// `data` of a compressedDepth message: the ConfigHeader, then the payload.
pub fn with_config_header(quant: (f32, f32), payload: &[u8]) -> Vec<u8> {
    let mut out = 0i32.to_le_bytes().to_vec();
    out.extend_from_slice(&quant.0.to_le_bytes());
    out.extend_from_slice(&quant.1.to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// RVL: runs of zeros and non-zeros, each non-zero value as the zigzagged difference from the
/// previous non-zero one, all as variable-length nibbles (3 bits of value and a continuation bit,
/// low bits first), eight to a little-endian u32 word with the first in the top bits.
pub mod rvl {
    use super::{DecodeError, invalid};

    /// Reads nibbles from little-endian u32 words, the first nibble in the top bits.
    struct Nibbles<'a> {
        words: &'a [u8],
        word: u32,
        left: u32,
    }

    impl Nibbles<'_> {
        #[inline(always)]
        fn next(&mut self) -> Option<u32> {
            if self.left == 0 {
                let (w, rest) = self.words.split_first_chunk::<4>()?;
                self.word = u32::from_le_bytes(*w);
                self.words = rest;
                self.left = 8;
            }
            let n = self.word >> 28;
            self.word <<= 4;
            self.left -= 1;
            Some(n)
        }

        /// One variable-length value; `None` when the stream ends inside it or it is longer
        /// than 32 bits.
        #[inline(always)]
        fn value(&mut self) -> Option<u32> {
            let n = self.next()?;
            if n & 8 == 0 {
                return Some(n);
            }
            let (mut v, mut shift) = ((n & 7) as u64, 3);
            loop {
                let n = self.next()?;
                v |= ((n & 7) as u64) << shift;
                if n & 8 == 0 {
                    return u32::try_from(v).ok();
                }
                shift += 3;
                if shift > 30 {
                    return None;
                }
            }
        }
    }

    /// Decodes `pixels` values; a stream that runs out or overruns is an error.
    pub fn decode(stream: &[u8], pixels: usize) -> Result<Vec<u16>, DecodeError> {
        let mut nib = Nibbles {
            words: stream,
            word: 0,
            left: 0,
        };
        let cut = |at: usize| {
            invalid(format!(
                "RVL stream ends or breaks off at pixel {at} of {pixels}"
            ))
        };
        let mut out = vec![0u16; pixels];
        let (mut at, mut prev) = (0usize, 0u16);
        while at < pixels {
            let zeros = nib.value().ok_or_else(|| cut(at))? as usize;
            let nonzeros = nib.value().ok_or_else(|| cut(at))? as usize;
            if zeros + nonzeros > pixels - at {
                return Err(invalid(format!(
                    "RVL run of {} pixels at pixel {at} overruns the {pixels} of the image",
                    zeros + nonzeros
                )));
            }
            at += zeros; // already zero
            for px in &mut out[at..at + nonzeros] {
                let u = nib.value().ok_or_else(|| cut(at))?;
                let delta = ((u >> 1) as i32) ^ -((u & 1) as i32);
                prev = (prev as i32).wrapping_add(delta) as u16;
                *px = prev;
            }
            at += nonzeros;
        }
        Ok(out)
    }

    struct Writer {
        out: Vec<u8>,
        word: u32,
        used: u32,
    }

    impl Writer {
        fn value(&mut self, mut v: u32) {
            loop {
                let mut n = v & 7;
                v >>= 3;
                if v != 0 {
                    n |= 8;
                }
                self.word = (self.word << 4) | n;
                self.used += 1;
                if self.used == 8 {
                    self.out.extend_from_slice(&self.word.to_le_bytes());
                    (self.word, self.used) = (0, 0);
                }
                if v == 0 {
                    break;
                }
            }
        }
    }

    /// Encodes values as an RVL stream.
    pub fn encode(values: &[u16]) -> Vec<u8> {
        let mut w = Writer {
            out: Vec::new(),
            word: 0,
            used: 0,
        };
        let mut prev: i32 = 0;
        let mut i = 0;
        while i < values.len() {
            let zeros = values[i..].iter().take_while(|&&v| v == 0).count();
            i += zeros;
            let nonzeros = values[i..].iter().take_while(|&&v| v != 0).count();
            w.value(zeros as u32);
            w.value(nonzeros as u32);
            for &v in &values[i..i + nonzeros] {
                let delta = v as i32 - prev;
                w.value(((delta << 1) ^ (delta >> 31)) as u32);
                prev = v as i32;
            }
            i += nonzeros;
        }
        if w.used > 0 {
            let last = w.word << (4 * (8 - w.used));
            w.out.extend_from_slice(&last.to_le_bytes());
        }
        w.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::ros::Header;

    fn frame<'a>(format: &str, data: &'a [u8]) -> CompressedImage<'a> {
        CompressedImage {
            header: Header::default(),
            format: format.into(),
            data,
        }
    }

    fn sample(w: usize, h: usize) -> Vec<u16> {
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                if (x / 7 + y / 5) % 4 == 0 {
                    0
                } else {
                    (400 + x * 3 + y * 2) as u16
                }
            })
            .collect()
    }

    #[test]
    fn formats_as_image_transport_writes_them() {
        let p = |f: &str| parse_format(f).map(|f| (f.encoding, f.layout));
        assert_eq!(
            p("16UC1; compressedDepth"),
            Ok(("16UC1".into(), Layout::DepthPng))
        );
        assert_eq!(
            p("16UC1; compressedDepth png"),
            Ok(("16UC1".into(), Layout::DepthPng))
        );
        assert_eq!(
            p("32FC1; compressedDepth rvl"),
            Ok(("32FC1".into(), Layout::DepthRvl))
        );
        assert_eq!(
            p("16UC1; png compressed "),
            Ok(("16UC1".into(), Layout::Png))
        );
        assert_eq!(
            p("16UC1; png compressed mono16"),
            Ok(("16UC1".into(), Layout::Png))
        );
        assert_eq!(p("compressedDepth"), Ok(("16UC1".into(), Layout::DepthPng)));
        let e = p("16UC1; jpeg compressed mono8").unwrap_err().to_string();
        assert!(e.contains("jpeg compressed"), "{e}");
        assert!(p("rgb8; compressedDepth").is_err());
        assert!(p("32FC1; png compressed ").is_err());
    }

    #[test]
    fn rvl_round_trips_and_rejects_overruns() {
        let v = sample(64, 48);
        let s = rvl::encode(&v);
        assert!(s.len() < v.len() * 2, "{} bytes", s.len());
        assert_eq!(rvl::decode(&s, v.len()).unwrap(), v);
        // Large jumps (zigzag of a negative delta), all zeros, all non-zeros.
        for v in [vec![65535, 1, 65535, 0, 0, 7], vec![0; 100], vec![9; 33]] {
            assert_eq!(rvl::decode(&rvl::encode(&v), v.len()).unwrap(), v);
        }
        assert!(rvl::decode(&s[..s.len() / 2], v.len()).is_err());
        assert!(
            rvl::decode(&s, v.len() - 1)
                .unwrap_err()
                .to_string()
                .contains("overruns")
        );
        assert!(rvl::decode(&[0xff; 16], 10).is_err());
    }

    #[test]
    fn every_layout_decodes_to_the_millimetre() {
        let (w, h) = (40u32, 30u32);
        let v = sample(w as usize, h as usize);
        let png = encode_png16(w, h, &v);
        let mut rvl_payload = w.to_le_bytes().to_vec();
        rvl_payload.extend_from_slice(&h.to_le_bytes());
        rvl_payload.extend_from_slice(&rvl::encode(&v));
        let cases = [
            (
                "16UC1; compressedDepth",
                with_config_header((0.0, 0.0), &png),
            ),
            (
                "16UC1; compressedDepth rvl",
                with_config_header((0.0, 0.0), &rvl_payload),
            ),
            ("16UC1; png compressed ", png.clone()),
        ];
        for (format, data) in &cases {
            let img = DepthImage::from_compressed(&frame(format, data), 5).unwrap();
            assert_eq!((img.width, img.height, img.stamp_ns), (w, h, 5));
            for (d, &mm) in img.depth_m.iter().zip(&v) {
                if mm == 0 {
                    assert!(d.is_nan(), "{format}");
                } else {
                    assert!((d * 1000.0 - mm as f32).abs() < 0.01, "{format}: {d} {mm}");
                }
            }
        }
    }

    #[test]
    fn inverse_depth_of_32fc1_decodes_within_its_quantisation() {
        let (a, b) = inverse_depth_params(100.0, 10.0);
        let metres = [0.3f32, 0.55, 1.0, 2.5, 0.0];
        let q: Vec<u16> = metres
            .iter()
            .map(|&d| {
                if d > 0.0 {
                    (a / d + b).round() as u16
                } else {
                    0
                }
            })
            .collect();
        let data = with_config_header((a, b), &encode_png16(5, 1, &q));
        let img =
            DepthImage::from_compressed(&frame("32FC1; compressedDepth png", &data), 0).unwrap();
        for (got, want) in img.depth_m.iter().zip(metres) {
            if want == 0.0 {
                assert!(got.is_nan());
            } else {
                // One quantisation step at d is d^2 / A: under 1 mm up to 3 m.
                assert!((got - want).abs() < 1e-3, "{got} {want}");
            }
        }
    }

    #[test]
    fn bad_data_is_an_error_naming_the_problem() {
        let e = DepthImage::from_compressed(&frame("16UC1; compressedDepth", &[]), 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("0 bytes of data"), "{e}");
        let mut huge = vec![0u8; 12];
        huge.extend_from_slice(&u32::MAX.to_le_bytes());
        huge.extend_from_slice(&u32::MAX.to_le_bytes());
        let e = DepthImage::from_compressed(&frame("16UC1; compressedDepth rvl", &huge), 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("larger than"), "{e}");
        let e = DepthImage::from_compressed(&frame("16UC1; png compressed", &[0x89; 40]), 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("PNG"), "{e}");
        // An 8-bit PNG is not depth.
        let mut eight = Vec::new();
        let mut enc = png::Encoder::new(&mut eight, 2, 2);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().unwrap();
        wr.write_image_data(&[1, 2, 3, 4]).unwrap();
        wr.finish().unwrap();
        let e = DepthImage::from_compressed(&frame("16UC1; png compressed", &eight), 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("16-bit greyscale"), "{e}");
    }
}
