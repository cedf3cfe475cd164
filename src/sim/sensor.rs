//! Depth sensors and where rigs put them: the sensor models the renderer imitates (their
//! intrinsics, range and how they measure depth, which decides their artefacts), the
//! distribution of camera poses rigs have, and the `--camera` choice between them
//! ([`CameraChoice`]). `docs/simulation.md` ("Cameras and sensors") gives every parameter's source.
//!
//! The renderer ([`super::camera`]) reads a [`Sensor`] from the camera; this module only
//! describes sensors and draws poses.

use std::path::Path;

use parry3d::math::{Pose, Rotation, Vector};
use rand::Rng;
use serde::Deserialize;

use super::SimError;
use crate::log::Intrinsics;

/// How a sensor measures depth, with the parameters its artefacts depend on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Principle {
    /// The simulator's render before 2026-12-17 (Nguyen noise, millimetres, edge dropout, no
    /// materials or shadows): the `xtion-rig` camera, kept so old logs regenerate byte for byte.
    Legacy,
    /// A projected speckle pattern seen by one camera `baseline_m` to the side of the projector
    /// (Kinect v1, PrimeSense, Xtion): Nguyen's axial noise, disparity measured in steps of
    /// `disparity_step_px` pixels, the projector's shadow beside occluding edges.
    StructuredLight {
        baseline_m: f32,
        disparity_step_px: f32,
    },
    /// Two infrared cameras `baseline_m` apart, matched with a projected texture (RealSense
    /// D4xx): RMS error z^2 x `subpixel_px` / (f x b), no depth where the second camera is
    /// occluded, foreground fattening and flying pixels at depth edges.
    ActiveStereo { baseline_m: f32, subpixel_px: f32 },
    /// Time of flight (Azure Kinect): axial sigma `sigma_m + sigma_per_m x z`, mixed (flying)
    /// pixels between the two depths at an edge, no projector shadow.
    TimeOfFlight { sigma_m: f32, sigma_per_m: f32 },
}

/// A depth sensor: the image it gives and how it measures.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensor {
    /// Its name (`d435-640`, ...), or the TOML file it was read from.
    pub name: String,
    /// The depth image's pinhole, as the log records it.
    pub k: Intrinsics,
    /// Nearest and furthest depth with a reading (metres).
    pub range_m: (f32, f32),
    /// Focal length (pixels) of the image the disparity is measured in: the depth imager's own,
    /// which differs from `k.fx` where depth is aligned to the colour camera.
    pub native_fx: f32,
    pub principle: Principle,
}

fn pinhole(width: u32, height: u32, fx: f64, fy: f64, cx: f64, cy: f64) -> Intrinsics {
    Intrinsics {
        width,
        height,
        fx,
        fy,
        cx,
        cy,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        frame_id: "camera".into(),
    }
}

/// The D4xx stereo model: 50 mm (D435) or 55 mm (D415) baseline, subpixel 0.08.
fn realsense(baseline_m: f32) -> Principle {
    Principle::ActiveStereo {
        baseline_m,
        subpixel_px: 0.08,
    }
}

/// The named sensors `--camera` knows (besides `xtion-rig` and `any`); the sources of every
/// figure are in `docs/simulation.md`.
pub const SENSORS: [&str; 8] = [
    "primesense",
    "d435-640",
    "d435-1280",
    "d435-aligned-640",
    "d435-aligned-1280",
    "d415-640",
    "d415-1280",
    "azure-kinect-nfov",
];

impl Sensor {
    /// The camera the simulator always had: an Xtion at VGA with the legacy render.
    pub fn xtion_legacy() -> Self {
        Sensor {
            name: "xtion-rig".into(),
            k: Intrinsics::xtion(),
            range_m: (0.35, 3.5),
            native_fx: 570.3422,
            principle: Principle::Legacy,
        }
    }

    /// A named sensor ([`SENSORS`]).
    pub fn named(name: &str) -> Option<Self> {
        let d435 = realsense(0.05);
        let d415 = realsense(0.055);
        let (k, range_m, native_fx, principle) = match name {
            "primesense" => (
                Intrinsics::xtion(),
                (0.5, 3.5),
                570.3422,
                Principle::StructuredLight {
                    baseline_m: 0.075,
                    disparity_step_px: 0.125,
                },
            ),
            "d435-640" => (
                pinhole(640, 480, 384.2, 384.2, 319.5, 236.4),
                (0.2, 3.0),
                384.2,
                d435,
            ),
            "d435-1280" => (
                pinhole(1280, 720, 638.0, 638.0, 639.5, 359.5),
                (0.28, 3.0),
                638.0,
                d435,
            ),
            "d435-aligned-640" => (
                pinhole(640, 480, 616.6, 616.8, 318.5, 241.2),
                (0.2, 3.0),
                384.2,
                d435,
            ),
            "d435-aligned-1280" => (
                pinhole(1280, 720, 921.0, 921.0, 642.0, 359.0),
                (0.28, 3.0),
                638.0,
                d435,
            ),
            "d415-640" => (
                pinhole(640, 480, 605.0, 605.0, 319.5, 239.5),
                (0.3, 3.0),
                605.0,
                d415,
            ),
            "d415-1280" => (
                pinhole(1280, 720, 1004.6, 1004.6, 639.5, 359.5),
                (0.45, 3.0),
                1004.6,
                d415,
            ),
            "azure-kinect-nfov" => (
                pinhole(640, 576, 504.0, 504.0, 321.5, 285.0),
                (0.5, 3.86),
                504.0,
                Principle::TimeOfFlight {
                    sigma_m: 0.0005,
                    sigma_per_m: 0.0005,
                },
            ),
            _ => return None,
        };
        Some(Sensor {
            name: name.into(),
            k,
            range_m,
            native_fx,
            principle,
        })
    }

    /// Axial noise sigma (metres) at depth `z` on a matte surface.
    pub fn sigma(&self, z: f32) -> f32 {
        match self.principle {
            Principle::Legacy | Principle::StructuredLight { .. } => super::camera::noise_sigma(z),
            Principle::ActiveStereo {
                baseline_m,
                subpixel_px,
            } => (z * z * subpixel_px / (self.native_fx * baseline_m)).max(0.0005),
            Principle::TimeOfFlight {
                sigma_m,
                sigma_per_m,
            } => sigma_m + sigma_per_m * z,
        }
    }

    /// Where the second viewpoint stands in the optical frame (the projector, or the stereo
    /// pair's second camera), if the sensor has one: a point it cannot see has no depth.
    pub fn second_viewpoint(&self) -> Option<Vector> {
        match self.principle {
            Principle::StructuredLight { baseline_m, .. }
            | Principle::ActiveStereo { baseline_m, .. } => Some(Vector::new(baseline_m, 0.0, 0.0)),
            Principle::Legacy | Principle::TimeOfFlight { .. } => None,
        }
    }

    /// Depth `z` as the sensor reports it: on its disparity grid where it has one, then in
    /// millimetres (the 16UC1 unit).
    pub fn quantise(&self, z: f32) -> f32 {
        let z = match self.principle {
            Principle::StructuredLight {
                baseline_m,
                disparity_step_px,
            } => {
                let fb = self.native_fx * baseline_m;
                let d = ((fb / z) / disparity_step_px).round() * disparity_step_px;
                if d > 0.0 { fb / d } else { z }
            }
            _ => z,
        };
        (z * 1000.0).round() / 1000.0
    }
}

/// A surface's optical material, drawn per object and scene: what it does to active depth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Material {
    /// Diffuse, bright enough: only noise and edges.
    Matte,
    /// Dark (black plastic, dark fabric): the pattern or the echo comes back weak, so depth is
    /// lost in patches, more at range and at oblique angles.
    Dark,
    /// Glossy (glazed ceramic, metal, varnish): saturates where the surface faces the sensor and
    /// reflects the pattern away where it turns from it, as the glossy rim of a bowl does.
    Glossy,
}

impl Material {
    /// Draws a material: matte 70%, dark 15%, glossy 15% (our choice; `docs/simulation.md`).
    pub fn draw(rng: &mut impl Rng) -> Self {
        match rng.random_range(0.0..1.0) {
            x if x < 0.7 => Material::Matte,
            x if x < 0.85 => Material::Dark,
            _ => Material::Glossy,
        }
    }

    /// Probability that a patch of this material seen at depth `z` with ray-normal cosine `cos`
    /// gives no reading.
    pub fn loss(self, z: f32, cos: f32) -> f32 {
        let cos = cos.abs();
        match self {
            Material::Matte => 0.0,
            Material::Dark => (0.15 + 0.2 * z + 0.4 * (1.0 - cos)).min(0.9),
            Material::Glossy => {
                if cos > 0.97 {
                    0.85
                } else if cos < 0.5 {
                    0.6
                } else {
                    0.05
                }
            }
        }
    }
}

/// Where rigs put the camera, relative to the point it looks at on the table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigDistribution {
    /// Distance from the camera to the point it looks at on the table (metres), raised to the
    /// sensor's nearest reading plus [`OBJECT_REACH_M`], so the top of a tall object looked at
    /// from straight above stays in range (a rig is set up so).
    pub distance_m: (f32, f32),
    /// Angle between the optical axis and the table's normal (degrees).
    pub tilt_deg: (f32, f32),
    /// Uniform jitter of the look-at point on the table around the workspace's object (metres).
    pub look_jitter_m: f32,
    /// Uniform roll about the optical axis, either way (degrees).
    pub roll_deg: f32,
}

impl Default for RigDistribution {
    fn default() -> Self {
        RigDistribution {
            distance_m: (0.3, 1.1),
            tilt_deg: (0.0, 70.0),
            look_jitter_m: 0.05,
            roll_deg: 15.0,
        }
    }
}

/// How far above the table the tallest object reaches (metres; the built-in ones 0.22 m).
pub const OBJECT_REACH_M: f32 = 0.25;

/// The optical frame (z forward, x right, y down) at `eye` looking at `target`, its image's
/// up side towards `up` (any vector not along the view), turned by `roll` radians about z.
pub fn look_at_pose(eye: Vector, target: Vector, up: Vector, roll: f32) -> Option<Pose> {
    let z = (target - eye).try_normalize()?;
    let x = z.cross(up).try_normalize()?;
    let y = z.cross(x);
    let rot = Rotation::from_mat3(&parry3d::math::Matrix::from_cols(x, y, z));
    Some(Pose::from_parts(eye, rot * Rotation::from_rotation_z(roll)))
}

impl RigDistribution {
    /// Draws a pose for `sensor` looking at about `target` (on the table).
    pub fn draw(&self, sensor: &Sensor, target: Vector, rng: &mut impl Rng) -> Pose {
        let lo = self.distance_m.0.max(sensor.range_m.0 + OBJECT_REACH_M);
        let hi = self.distance_m.1.max(lo + 0.01);
        let distance = rng.random_range(lo..hi);
        let tilt = rng
            .random_range(self.tilt_deg.0..=self.tilt_deg.1)
            .to_radians();
        let azimuth = rng.random_range(0.0..std::f32::consts::TAU);
        let jitter = self.look_jitter_m;
        let at = Vector::new(
            target.x + rng.random_range(-jitter..=jitter),
            target.y + rng.random_range(-jitter..=jitter),
            0.0,
        );
        let roll = rng
            .random_range(-self.roll_deg..=self.roll_deg)
            .to_radians();
        let away = Vector::new(azimuth.cos(), azimuth.sin(), 0.0);
        let eye = at + distance * (tilt.sin() * away + tilt.cos() * Vector::Z);
        // Image up: away from the camera's foot across the table, so a camera looking straight
        // down still has one.
        let up = (Vector::Z * tilt.sin() - away * tilt.cos()).normalize();
        look_at_pose(eye, at, up, roll).expect("the view is never along up")
    }
}

/// Which camera a trial or a dataset renders with (`--camera`).
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)] // made once per command
pub enum CameraChoice {
    /// `xtion-rig`: the fixed Xtion 0.75 m above the table at x = 0.1 m looking at (0.5, 0, 0),
    /// with the legacy render; the only camera before 2026-12-17.
    Rig,
    /// `any`: per scene, one of the named sensors ([`SENSORS`]) at a pose from the rig
    /// distribution.
    Any,
    /// One sensor (by name or from a TOML file) at a pose from the rig distribution, or at the
    /// pose the file fixes.
    Sensor { sensor: Sensor, pose: Option<Pose> },
}

/// A camera TOML file (`--camera FILE.toml`; `docs/simulation.md`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    sensor: SensorEntry,
    pose: Option<PoseEntry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SensorEntry {
    /// A named sensor whose measuring principle and range the file's camera has.
    like: String,
    width: Option<u32>,
    height: Option<u32>,
    fx: Option<f64>,
    fy: Option<f64>,
    cx: Option<f64>,
    cy: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseEntry {
    /// The optical centre in the base frame (metres).
    eye: [f32; 3],
    /// The point on or above the table it looks at.
    look_at: [f32; 3],
    #[serde(default)]
    roll_deg: f32,
}

/// Largest image side a camera file may give (pixels).
pub const MAX_SIDE: u32 = 4096;

impl CameraChoice {
    /// Parses `--camera`: `xtion-rig`, `any`, a sensor name, or a path to a TOML file.
    pub fn parse(text: &str) -> Result<Self, SimError> {
        match text {
            "xtion-rig" => return Ok(CameraChoice::Rig),
            "any" => return Ok(CameraChoice::Any),
            _ => {}
        }
        if let Some(sensor) = Sensor::named(text) {
            return Ok(CameraChoice::Sensor { sensor, pose: None });
        }
        let path = Path::new(text);
        if path.extension().is_some_and(|e| e == "toml") || path.exists() {
            return Self::from_file(path);
        }
        Err(SimError::file(
            path,
            format!(
                "unknown camera (xtion-rig, any, {}, or a .toml file)",
                SENSORS.join(", ")
            ),
        ))
    }

    /// Reads a camera TOML file: a sensor `like` a named one with its own intrinsics, and an
    /// optional fixed pose.
    pub fn from_file(path: &Path) -> Result<Self, SimError> {
        let at = |problem: String| SimError::file(path, problem);
        let text = std::fs::read_to_string(path).map_err(|e| at(format!("cannot read: {e}")))?;
        let file: CameraFile =
            toml::from_str(&text).map_err(|e| at(format!("invalid camera file: {e}")))?;
        let s = file.sensor;
        let mut sensor = Sensor::named(&s.like).ok_or_else(|| {
            at(format!(
                "sensor.like = {:?} names no known sensor (one of {})",
                s.like,
                SENSORS.join(", ")
            ))
        })?;
        let k = &mut sensor.k;
        let (w, h) = (s.width.unwrap_or(k.width), s.height.unwrap_or(k.height));
        if !(1..=MAX_SIDE).contains(&w) || !(1..=MAX_SIDE).contains(&h) {
            return Err(at(format!(
                "resolution {w}x{h}: each side must be 1 to {MAX_SIDE} pixels"
            )));
        }
        // Intrinsics given for another resolution scale with it, unless the file gives them.
        let scale = w as f64 / k.width as f64;
        let (fx, fy) = (s.fx.unwrap_or(k.fx * scale), s.fy.unwrap_or(k.fy * scale));
        for (what, f) in [("fx", fx), ("fy", fy)] {
            if !(f.is_finite() && f > 0.0) {
                return Err(at(format!(
                    "focal length {what} = {f}: it must be a positive number of pixels"
                )));
            }
        }
        let (cx, cy) = (
            s.cx.unwrap_or((w as f64 - 1.0) / 2.0),
            s.cy.unwrap_or((h as f64 - 1.0) / 2.0),
        );
        if !(cx.is_finite() && cy.is_finite()) {
            return Err(at(format!("principal point ({cx}, {cy}) is not finite")));
        }
        if s.width.is_some() && s.fx.is_some() {
            sensor.native_fx *= (fx / k.fx) as f32;
        }
        *k = pinhole(w, h, fx, fy, cx, cy);
        sensor.name = path.display().to_string();
        let pose = match file.pose {
            None => None,
            Some(p) => Some(fixed_pose(&p).map_err(at)?),
        };
        Ok(CameraChoice::Sensor { sensor, pose })
    }

    /// The name `--camera` was given (a file's path for a file).
    pub fn name(&self) -> String {
        match self {
            CameraChoice::Rig => "xtion-rig".into(),
            CameraChoice::Any => "any".into(),
            CameraChoice::Sensor { sensor, .. } => sensor.name.clone(),
        }
    }
}

/// A camera file's fixed pose, refused when it cannot see the table in front of it.
fn fixed_pose(p: &PoseEntry) -> Result<Pose, String> {
    let (eye, at) = (Vector::from(p.eye), Vector::from(p.look_at));
    if !(eye.is_finite() && at.is_finite() && p.roll_deg.is_finite()) {
        return Err("pose: eye, look_at and roll_deg must be finite".into());
    }
    if eye.z <= 0.0 {
        return Err(format!(
            "pose: the eye is at z = {} m, on or under the table top (z = 0)",
            eye.z
        ));
    }
    let dir = at - eye;
    if dir.z >= 0.0 || dir.length() < 1e-3 {
        return Err(format!(
            "pose: looking from {:?} at {:?} looks away from the table (the view must point down)",
            p.eye, p.look_at
        ));
    }
    // Image up: the world's up, or along x when looking straight down.
    let up = if dir.normalize().z < -0.999 {
        Vector::X
    } else {
        Vector::Z
    };
    look_at_pose(eye, at, up, p.roll_deg.to_radians())
        .ok_or_else(|| "pose: eye and look_at are the same point".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn every_named_sensor_parses_and_has_a_sane_pinhole() {
        for name in SENSORS {
            let CameraChoice::Sensor { sensor, pose } = CameraChoice::parse(name).unwrap() else {
                panic!("{name}");
            };
            assert!(pose.is_none());
            assert_eq!(sensor.name, name);
            let k = &sensor.k;
            // Horizontal field of view between 50 and 95 degrees.
            let fov = 2.0 * (k.width as f64 / 2.0 / k.fx).atan().to_degrees();
            assert!((50.0..95.0).contains(&fov), "{name}: {fov}");
            assert!(sensor.range_m.0 < 0.6 && sensor.range_m.1 > 2.0);
            // Noise at 1 m: a few millimetres, more at 2 m.
            let (s1, s2) = (sensor.sigma(1.0), sensor.sigma(2.0));
            assert!(
                (0.0005..0.006).contains(&s1) && s2 > s1,
                "{name}: {s1} {s2}"
            );
        }
        assert_eq!(CameraChoice::parse("xtion-rig").unwrap(), CameraChoice::Rig);
        assert_eq!(CameraChoice::parse("any").unwrap(), CameraChoice::Any);
        let e = CameraChoice::parse("kinect-9").unwrap_err().to_string();
        assert!(e.contains("kinect-9") && e.contains("d435-640"), "{e}");
    }

    #[test]
    fn structured_light_depth_falls_on_its_disparity_grid() {
        let s = Sensor::named("primesense").unwrap();
        let mut seen: Vec<f32> = (0..200)
            .map(|i| s.quantise(0.95 + i as f32 * 0.0005))
            .collect();
        seen.dedup();
        // Steps of z^2 x 0.125 / (570 x 0.075), about 2.9 mm at 1 m: about 35 values over 10 cm.
        assert!((25..=45).contains(&seen.len()), "{}", seen.len());
        let step = z_step(&seen);
        assert!((0.0022..0.0036).contains(&step), "{step}");
        // A stereo camera's depth is only rounded to millimetres.
        let d = Sensor::named("d435-640").unwrap();
        assert_eq!(d.quantise(1.0004), 1.0);
    }

    fn z_step(values: &[f32]) -> f32 {
        (values[values.len() - 1] - values[0]) / (values.len() - 1) as f32
    }

    #[test]
    fn rig_poses_keep_to_the_distribution_and_see_the_target() {
        let rig = RigDistribution::default();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let target = Vector::new(0.5, 0.0, 0.0);
        for name in SENSORS {
            let sensor = Sensor::named(name).unwrap();
            for _ in 0..50 {
                let pose = rig.draw(&sensor, target, &mut rng);
                let axis = pose.rotation * Vector::Z;
                let tilt = (-axis.z).acos().to_degrees();
                assert!(tilt <= 70.01, "{tilt}");
                // The optical axis meets the table within the jitter of the target.
                let t = -pose.translation.z / axis.z;
                let hit = pose.translation + t * axis;
                assert!((hit - target).abs().max_element() <= 0.0501, "{hit:?}");
                let lo = (sensor.range_m.0 + OBJECT_REACH_M).max(0.3);
                assert!((lo..=1.11).contains(&t), "{name}: distance {t}");
            }
        }
    }

    fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn camera_files_give_intrinsics_and_poses_and_refuse_what_no_rig_has() {
        let dir = tempfile::tempdir().unwrap();
        let good = write(
            dir.path(),
            "rig.toml",
            "[sensor]\nlike = \"d435-aligned-1280\"\nwidth = 1280\nheight = 720\nfx = 921.0\nfy = 921.0\ncx = 642.0\ncy = 359.0\n\
             [pose]\neye = [0.0, 0.0, 0.5]\nlook_at = [0.4, 0.0, 0.0]\n",
        );
        let CameraChoice::Sensor { sensor, pose } =
            CameraChoice::parse(good.to_str().unwrap()).unwrap()
        else {
            panic!()
        };
        assert_eq!((sensor.k.width, sensor.k.fx), (1280, 921.0));
        let pose = pose.unwrap();
        let axis = pose.rotation * Vector::Z;
        assert!((axis - Vector::new(0.4, 0.0, -0.5).normalize()).length() < 1e-5);
        // Image x is to the right of the view: -y for a camera looking along +x.
        assert!((pose.rotation * Vector::X - Vector::new(0.0, -1.0, 0.0)).length() < 1e-5);
        for (name, text, needle) in [
            (
                "f.toml",
                "[sensor]\nlike = \"d435-640\"\nfx = 0.0\n",
                "focal length fx",
            ),
            (
                "r.toml",
                "[sensor]\nlike = \"d435-640\"\nwidth = 5000\n",
                "resolution 5000x480",
            ),
            (
                "a.toml",
                "[sensor]\nlike = \"d435-640\"\n[pose]\neye = [0.0, 0.0, 0.5]\nlook_at = [0.5, 0.0, 0.8]\n",
                "looks away from the table",
            ),
            (
                "u.toml",
                "[sensor]\nlike = \"d435-640\"\n[pose]\neye = [0.0, 0.0, -0.2]\nlook_at = [0.5, 0.0, -0.8]\n",
                "under the table",
            ),
            (
                "l.toml",
                "[sensor]\nlike = \"kinect-9\"\n",
                "names no known sensor",
            ),
            (
                "x.toml",
                "[sensor]\nlike = \"d435-640\"\nzoom = 2\n",
                "invalid camera file",
            ),
        ] {
            let p = write(dir.path(), name, text);
            let e = CameraChoice::parse(p.to_str().unwrap())
                .unwrap_err()
                .to_string();
            assert!(e.contains(name) && e.contains(needle), "{e}");
        }
        let missing = dir.path().join("none.toml");
        let e = CameraChoice::parse(missing.to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("none.toml") && e.contains("cannot read"), "{e}");
    }
}
