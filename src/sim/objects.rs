//! The simulated household objects: eight shape classes, procedural meshes with varied
//! dimensions (the built-in catalog of 90 objects), and user meshes (OBJ or STL) listed in a small
//! catalog file.
//!
//! Meshes are in the object's own frame: z up, resting on z = 0 when upright, centred on the z
//! axis. Triangles wind counter-clockwise seen from outside (outward normals), which parry needs
//! to tell inside from outside.

use std::{
    path::{Path, PathBuf},
    sync::Arc,
};

use parry3d::{
    math::{Pose, Rotation, Vector},
    shape::{Ball, Cuboid, Cylinder, TriMesh, TriMeshBuilderError, TriMeshFlags},
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use super::SimError;
use crate::{
    classes::{CLASSES, class_index},
    geom,
    sets::{join, root},
};

/// A triangle mesh as vertex and index buffers.
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    pub vertices: Vec<Vector>,
    pub indices: Vec<[u32; 3]>,
}

impl Mesh {
    fn from_parts((vertices, indices): (Vec<Vector>, Vec<[u32; 3]>)) -> Self {
        Mesh { vertices, indices }
    }

    /// Moves every vertex by a pose.
    pub fn transformed(mut self, pose: &Pose) -> Self {
        for v in &mut self.vertices {
            *v = pose.transform_point(*v);
        }
        self
    }

    /// Appends another mesh.
    pub fn merge(mut self, other: Mesh) -> Self {
        let base = self.vertices.len() as u32;
        self.vertices.extend(other.vertices);
        self.indices.extend(
            other
                .indices
                .into_iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
        self
    }

    /// Axis-aligned bounds (min, max).
    pub fn bounds(&self) -> (Vector, Vector) {
        geom::bounds(self.vertices.iter().copied())
    }

    /// Signed volume (positive when triangles face outward).
    pub fn signed_volume(&self) -> f32 {
        self.indices
            .iter()
            .map(|t| {
                let (a, b, c) = (
                    self.vertices[t[0] as usize],
                    self.vertices[t[1] as usize],
                    self.vertices[t[2] as usize],
                );
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    /// The centre of the enclosed volume (object frame; the centre of mass at uniform density),
    /// from the signed tetrahedra the triangles make with the origin. `None` when the mesh
    /// encloses no volume.
    pub fn centroid(&self) -> Option<Vector> {
        let (mut v, mut m) = (0.0f64, [0.0f64; 3]);
        for t in &self.indices {
            let [a, b, c] = t.map(|i| {
                let p = self.vertices[i as usize];
                nalgebra::Vector3::new(p.x as f64, p.y as f64, p.z as f64)
            });
            let dv = a.dot(&b.cross(&c)) / 6.0;
            let s = (a + b + c) * (dv / 4.0);
            v += dv;
            m = [m[0] + s.x, m[1] + s.y, m[2] + s.z];
        }
        (v.abs() > 1e-12)
            .then(|| Vector::new((m[0] / v) as f32, (m[1] / v) as f32, (m[2] / v) as f32))
    }

    /// Edges that belong to one triangle only (0 for a closed surface), vertices matched by
    /// position to the micrometre (OBJ and STL files repeat vertices).
    pub fn open_edges(&self) -> usize {
        let key = |i: u32| position_key(self.vertices[i as usize]);
        let mut count: std::collections::HashMap<([i64; 3], [i64; 3]), u32> =
            std::collections::HashMap::new();
        for t in &self.indices {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                let (ka, kb) = (key(a), key(b));
                if ka != kb {
                    *count
                        .entry(if ka < kb { (ka, kb) } else { (kb, ka) })
                        .or_default() += 1;
                }
            }
        }
        count.values().filter(|n| **n == 1).count()
    }

    /// The mesh's connected parts: triangles joined where they share a vertex, vertices matched
    /// by position to the micrometre (a mug's wall and each bar of its handle, a spoon's handle
    /// and head). Each part keeps only the vertices its triangles use.
    pub fn parts(&self) -> Vec<Mesh> {
        let mut parent: Vec<usize> = (0..self.indices.len()).collect();
        let mut first_at: std::collections::HashMap<[i64; 3], usize> =
            std::collections::HashMap::new();
        for (t, tri) in self.indices.iter().enumerate() {
            for &v in tri {
                let other = *first_at
                    .entry(position_key(self.vertices[v as usize]))
                    .or_insert(t);
                join(&mut parent, t, other);
            }
        }
        let mut part_of: std::collections::HashMap<usize, usize> = std::collections::HashMap::new();
        let mut parts: Vec<(Mesh, std::collections::HashMap<u32, u32>)> = Vec::new();
        for (t, tri) in self.indices.iter().enumerate() {
            let r = root(&mut parent, t);
            let k = *part_of.entry(r).or_insert_with(|| {
                parts.push(Default::default());
                parts.len() - 1
            });
            let (mesh, index) = &mut parts[k];
            let tri = tri.map(|v| {
                *index.entry(v).or_insert_with(|| {
                    mesh.vertices.push(self.vertices[v as usize]);
                    mesh.vertices.len() as u32 - 1
                })
            });
            mesh.indices.push(tri);
        }
        parts.into_iter().map(|(m, _)| m).collect()
    }

    /// The parry mesh (with pseudo-normals, so points can be tested for being inside).
    pub fn to_trimesh(&self) -> Result<TriMesh, TriMeshBuilderError> {
        let flags = TriMeshFlags::ORIENTED
            | TriMeshFlags::MERGE_DUPLICATE_VERTICES
            | TriMeshFlags::DELETE_DEGENERATE_TRIANGLES;
        TriMesh::with_flags(self.vertices.clone(), self.indices.clone(), flags)
    }
}

/// A vertex's position to the micrometre, for matching the vertices OBJ and STL files repeat.
fn position_key(v: Vector) -> [i64; 3] {
    [v.x, v.y, v.z].map(|c| (c * 1e6).round() as i64)
}

/// A box of full size `x, y, z`, resting on z = 0.
pub fn cuboid(x: f32, y: f32, z: f32) -> Mesh {
    Mesh::from_parts(Cuboid::new(Vector::new(x / 2.0, y / 2.0, z / 2.0)).to_trimesh())
        .transformed(&Pose::from_translation(Vector::new(0.0, 0.0, z / 2.0)))
}

/// An upright cylinder of radius `r` and height `h`, resting on z = 0.
pub fn cylinder(r: f32, h: f32) -> Mesh {
    // parry's cylinder axis is y; stand it on z.
    let up = Pose::from_parts(
        Vector::new(0.0, 0.0, h / 2.0),
        Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2),
    );
    Mesh::from_parts(Cylinder::new(h / 2.0, r).to_trimesh(32)).transformed(&up)
}

/// A sphere of radius `r`, resting on z = 0.
pub fn sphere(r: f32) -> Mesh {
    Mesh::from_parts(Ball::new(r).to_trimesh(24, 16))
        .transformed(&Pose::from_translation(Vector::new(0.0, 0.0, r)))
}

/// A surface of revolution about z of a closed profile `(r, z)` that starts and ends on the axis
/// and runs counter-clockwise in the (r, z) half-plane (out along the bottom, up, back along the top).
pub fn lathe(profile: &[(f32, f32)], segments: u32) -> Mesh {
    let mut m = Mesh::default();
    let mut ring_start = Vec::new();
    for &(r, z) in profile {
        ring_start.push(m.vertices.len() as u32);
        if r <= 0.0 {
            m.vertices.push(Vector::new(0.0, 0.0, z));
        } else {
            for j in 0..segments {
                let a = j as f32 / segments as f32 * std::f32::consts::TAU;
                m.vertices.push(Vector::new(r * a.cos(), r * a.sin(), z));
            }
        }
    }
    let at = |i: usize, j: u32| -> u32 {
        if profile[i].0 <= 0.0 {
            ring_start[i]
        } else {
            ring_start[i] + j % segments
        }
    };
    for i in 0..profile.len() - 1 {
        let (ra, rb) = (profile[i].0, profile[i + 1].0);
        for j in 0..segments {
            let (a, b, c, d) = (at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j));
            if ra > 0.0 {
                m.indices.push([a, b, c]);
            }
            if rb > 0.0 {
                m.indices.push([a, c, d]);
            }
        }
    }
    m
}

/// A mug's body without its handle: a cup of outer radius `r`, height `h` and wall and floor
/// thickness `t`, standing on z = 0.
pub fn mug_body(r: f32, h: f32, t: f32) -> Mesh {
    lathe(
        &[
            (0.0, 0.0),
            (r, 0.0),
            (r, h),
            (r - t, h),
            (r - t, t),
            (0.0, t),
        ],
        32,
    )
}

/// One built-in or user object.
#[derive(Debug, Clone)]
pub struct ObjectModel {
    pub id: String,
    pub class: String,
    pub mesh: Mesh,
    /// Where it came from: `builtin` or the mesh file.
    pub source: String,
    /// Density of its material (kg/m^3): the class's ([`crate::classes::DENSITY`]) or the
    /// catalogue's.
    pub density: f32,
    /// Its optical material when the catalogue fixes one; else drawn per scene
    /// ([`super::camera::materials`]).
    pub material: Option<super::sensor::Material>,
}

impl ObjectModel {
    /// An object of `class` at the class's default density.
    pub fn new(id: String, class: String, mesh: Mesh, source: String) -> Self {
        let density = crate::classes::density(&class).unwrap_or(1000.0);
        ObjectModel {
            id,
            class,
            mesh,
            source,
            density,
            material: None,
        }
    }

    /// Mass (kg): the mesh's volume times the density.
    pub fn mass(&self) -> f32 {
        self.mesh.signed_volume().abs() * self.density
    }

    /// Centre of mass in the object's frame (uniform density; the bounds' centre for a mesh that
    /// encloses nothing).
    pub fn centre_of_mass(&self) -> Vector {
        self.mesh.centroid().unwrap_or_else(|| {
            let (lo, hi) = self.mesh.bounds();
            (lo + hi) / 2.0
        })
    }

    /// The class an observer names the object by when it lies at `rotation` (its frame in the
    /// world): its catalogue class, except for the two cylinder classes, which say how a cylinder
    /// lies, as in the paper (a standing cylinder is grasped from the side, a lying one from
    /// above). A cylinder whose axis is within 45 degrees of vertical is a `vertical_cylinder`,
    /// else a `horizontal_cylinder`, whichever class the catalogue gives it: a can that fell over
    /// in a pile is a horizontal cylinder. The axis, in the object's frame: z for a vertical
    /// cylinder; for a horizontal one, x or y, whichever the mesh is longer along. Objects placed
    /// upright ([`crate::sim::scene::isolated`]) keep their catalogue class.
    pub fn class_as_placed(&self, rotation: Rotation) -> &str {
        let axis = match self.class.as_str() {
            "vertical_cylinder" => Vector::Z,
            "horizontal_cylinder" => {
                let (lo, hi) = self.mesh.bounds();
                if hi.x - lo.x > hi.y - lo.y {
                    Vector::X
                } else {
                    Vector::Y
                }
            }
            _ => return &self.class,
        };
        if (rotation * axis).z.abs() >= std::f32::consts::FRAC_1_SQRT_2 {
            "vertical_cylinder"
        } else {
            "horizontal_cylinder"
        }
    }
}

/// An object ready for ray casting and collision checks.
pub struct SolidObject {
    pub model: Arc<ObjectModel>,
    pub shape: TriMesh,
    /// The model's mass (kg) and centre of mass (object frame), computed once: the execution
    /// test weighs every grasp that reaches its wrench stage.
    pub mass: f32,
    pub centre_of_mass: Vector,
}

impl SolidObject {
    pub fn new(model: Arc<ObjectModel>) -> Result<Self, SimError> {
        let shape = model.mesh.to_trimesh().map_err(|e| SimError::Object {
            id: model.id.clone(),
            problem: format!("bad mesh: {e:?}"),
        })?;
        let (mass, centre_of_mass) = (model.mass(), model.centre_of_mass());
        Ok(SolidObject {
            model,
            shape,
            mass,
            centre_of_mass,
        })
    }
}

fn procedural(class: &str, rng: &mut impl Rng) -> Mesh {
    let plate = rng.random_bool(0.5);
    let mut u = |lo: f32, hi: f32| rng.random_range(lo..hi);
    match class {
        "box" => cuboid(u(0.04, 0.075), u(0.05, 0.12), u(0.05, 0.15)),
        "vertical_cylinder" => cylinder(u(0.02, 0.035), u(0.12, 0.22)),
        "horizontal_cylinder" => {
            let (r, l) = (u(0.02, 0.035), u(0.12, 0.2));
            let lying = Pose::from_parts(
                Vector::new(0.0, 0.0, r),
                Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2),
            ) * Pose::from_translation(Vector::new(0.0, 0.0, -l / 2.0));
            cylinder(r, l).transformed(&lying)
        }
        "sphere" => sphere(u(0.025, 0.038)),
        "cutlery" => {
            let (len, w, t) = (u(0.1, 0.13), u(0.012, 0.018), u(0.004, 0.007));
            let handle = cuboid(len, w, t).transformed(&Pose::from_translation(Vector::new(
                -len / 2.0,
                0.0,
                0.0,
            )));
            let (hl, hw) = (u(0.05, 0.07), u(0.02, 0.04));
            let head = cuboid(hl, hw, t * 1.2).transformed(&Pose::from_translation(Vector::new(
                hl / 2.0,
                0.0,
                0.0,
            )));
            handle.merge(head)
        }
        "flat" => {
            if plate {
                // A plate: a flat dish whose rim wall rises steeply, so a gripper can pinch it
                // from above with one finger in the dish.
                let (r, h, t) = (u(0.08, 0.12), u(0.015, 0.025), 0.005);
                lathe(
                    &[
                        (0.0, 0.0),
                        (r - 0.004, 0.0),
                        (r, h),
                        (r - t, h),
                        (r - t - 0.004, t),
                        (0.0, t),
                    ],
                    32,
                )
            } else {
                // A book, phone or tablet lying flat, narrow enough across to be picked from
                // above (a wider one can only be slid to the table's edge).
                cuboid(u(0.12, 0.2), u(0.05, 0.072), u(0.015, 0.035))
            }
        }
        "mug" => {
            let (r, h, t) = (u(0.035, 0.045), u(0.08, 0.11), 0.005);
            let body = mug_body(r, h, t);
            let (reach, hh, ht) = (u(0.02, 0.03), h * 0.6, 0.01);
            let bar = |len: f32, x: f32, z: f32, vertical: bool| {
                let m = if vertical {
                    cuboid(ht, ht, len)
                } else {
                    cuboid(len, ht, ht)
                };
                m.transformed(&Pose::from_translation(Vector::new(x, 0.0, z)))
            };
            let x0 = r - t / 2.0;
            body.merge(bar(reach, x0 + reach / 2.0, h * 0.75, false))
                .merge(bar(reach, x0 + reach / 2.0, h * 0.75 - hh, false))
                .merge(bar(hh + ht, x0 + reach, h * 0.75 - hh - ht / 2.0, true))
        }
        "bowl" => {
            let (r, h, t) = (u(0.06, 0.09), u(0.04, 0.07), 0.005);
            let mut profile = vec![(0.0, 0.0)];
            let n = 8;
            for k in 0..=n {
                let a = k as f32 / n as f32 * std::f32::consts::FRAC_PI_2;
                profile.push((r * 0.45 + r * 0.55 * a.sin(), h * (1.0 - a.cos())));
            }
            for k in (0..=n).rev() {
                let a = k as f32 / n as f32 * std::f32::consts::FRAC_PI_2;
                profile.push((
                    (r * 0.45 + r * 0.55 * a.sin() - t).max(0.001),
                    h * (1.0 - a.cos()) + t,
                ));
            }
            profile.push((0.0, t));
            lathe(&profile, 32)
        }
        other => unreachable!("unknown class {other}"),
    }
}

/// Smallest extent of a catalog object along any axis (metres).
pub const MIN_EXTENT: f32 = 0.002;
/// Largest extent of a catalog object along any axis (metres): a mesh in millimetres by mistake
/// is a thousand times larger.
pub const MAX_EXTENT: f32 = 1.0;
/// Smallest volume a catalog object's mesh must enclose (cubic metres; 0.1 cm^3).
pub const MIN_VOLUME: f32 = 1e-7;

/// How many built-in objects each class has (90 in all, as in the paper).
pub const PER_CLASS: [usize; 8] = [12, 12, 11, 11, 11, 11, 11, 11];

/// The built-in catalog: procedural objects of every class with varied dimensions. The same
/// every time (its own fixed seed), so object ids name the same shapes everywhere.
pub fn builtin_catalog() -> Vec<Arc<ObjectModel>> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x6772_6173_7063_6170);
    let mut out = Vec::new();
    for (class, n) in CLASSES.iter().zip(PER_CLASS) {
        for k in 0..n {
            out.push(Arc::new(ObjectModel::new(
                format!("{class}_{:02}", k + 1),
                class.to_string(),
                procedural(class, &mut rng),
                "builtin".into(),
            )));
        }
    }
    out
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CatalogFile {
    #[serde(rename = "object", default)]
    objects: Vec<CatalogEntry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CatalogEntry {
    id: String,
    class: String,
    mesh: PathBuf,
    /// Multiplies the mesh's coordinates (e.g. 0.001 for millimetre meshes).
    #[serde(default = "one")]
    scale: f32,
    /// Density of the material (kg/m^3); the class's default when neither this nor `mass` is given.
    density: Option<f32>,
    /// Mass of the object (kg), instead of a density.
    mass: Option<f32>,
    /// Its optical material (matte, dark or glossy), drawn per scene when not given.
    material: Option<super::sensor::Material>,
}

fn one() -> f32 {
    1.0
}

/// Loads user objects from a TOML catalog:
///
/// ```toml
/// [[object]]
/// id = "my_mug"
/// class = "mug"          # one of the eight classes
/// mesh = "meshes/mug.stl" # OBJ or STL, relative to the catalog file
/// scale = 0.001          # optional
/// density = 2400.0       # optional, kg/m^3 (the class's default otherwise; see classes::DENSITY)
/// mass = 0.35            # optional, kg, instead of a density
/// material = "glossy"    # optional: matte, dark or glossy (drawn per scene otherwise)
/// ```
///
/// Meshes are re-centred on the z axis and set on z = 0.
pub fn load_catalog(path: &Path) -> Result<Vec<Arc<ObjectModel>>, SimError> {
    let at = |problem: String| SimError::file(path, problem);
    let text = std::fs::read_to_string(path).map_err(|e| at(format!("cannot read: {e}")))?;
    let file: CatalogFile =
        toml::from_str(&text).map_err(|e| at(format!("invalid catalog: {e}")))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut out = Vec::new();
    for e in file.objects {
        if class_index(&e.class).is_none() {
            return Err(at(format!(
                "object {}: unknown class {:?} (one of {})",
                e.id,
                e.class,
                CLASSES.join(", ")
            )));
        }
        if e.density.is_some() && e.mass.is_some() {
            return Err(at(format!(
                "object {}: give density or mass, not both",
                e.id
            )));
        }
        let given = [("density", e.density), ("mass", e.mass)];
        if let Some((what, v)) = given.into_iter().find_map(|(what, v)| {
            v.filter(|v| !(v.is_finite() && *v > 0.0))
                .map(|v| (what, v))
        }) {
            return Err(at(format!(
                "object {}: {what} must be a positive number, not {v}",
                e.id
            )));
        }
        let mesh_path = dir.join(&e.mesh);
        let mut mesh = load_mesh(&mesh_path)?;
        for v in &mut mesh.vertices {
            *v *= e.scale;
        }
        let (lo, hi) = mesh.bounds();
        let size = hi - lo;
        let in_file =
            |problem: String| SimError::file(&mesh_path, format!("object {}: {problem}", e.id));
        if size.min_element() < MIN_EXTENT {
            return Err(in_file(format!(
                "degenerate mesh: {:.1} x {:.1} x {:.1} mm after scale {} (a flat or tiny object; is the scale right?)",
                size.x * 1e3,
                size.y * 1e3,
                size.z * 1e3,
                e.scale
            )));
        }
        if size.max_element() > MAX_EXTENT {
            return Err(in_file(format!(
                "mesh of {:.2} x {:.2} x {:.2} m after scale {}: larger than a metre, no object a gripper takes (is it in millimetres? scale = 0.001)",
                size.x, size.y, size.z, e.scale
            )));
        }
        let open = mesh.open_edges();
        if open > 0 {
            return Err(in_file(format!(
                "degenerate mesh: not a closed surface ({open} edges belong to one triangle only)"
            )));
        }
        let volume = mesh.signed_volume();
        if volume.abs() < MIN_VOLUME {
            return Err(in_file(format!(
                "degenerate mesh: it encloses {:.3} cm^3 (not a closed surface?)",
                volume.abs() * 1e6
            )));
        }
        if volume < 0.0 {
            // Wound clockwise seen from outside (inside out): the same surface, turned outwards.
            for t in &mut mesh.indices {
                t.swap(1, 2);
            }
        }
        let shift = Vector::new(-(lo.x + hi.x) / 2.0, -(lo.y + hi.y) / 2.0, -lo.z);
        let mesh = mesh.transformed(&Pose::from_translation(shift));
        let mut model = ObjectModel::new(
            e.id.clone(),
            e.class.clone(),
            mesh,
            mesh_path.display().to_string(),
        );
        if let Some(d) = e.density {
            model.density = d;
        }
        model.material = e.material;
        if let Some(m) = e.mass {
            // The volume is at least MIN_VOLUME (checked above).
            model.density = m / model.mesh.signed_volume().abs();
        }
        let model = Arc::new(model);
        SolidObject::new(Arc::clone(&model))
            .map_err(|err| SimError::file(&mesh_path, err.to_string()))?;
        out.push(model);
    }
    Ok(out)
}

/// Reads an OBJ or STL mesh.
pub fn load_mesh(path: &Path) -> Result<Mesh, SimError> {
    let at = |problem: String| SimError::file(path, problem);
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let mesh = match ext.as_str() {
        "obj" => {
            let (models, _) = tobj::load_obj(
                path,
                &tobj::LoadOptions {
                    triangulate: true,
                    single_index: true,
                    ..Default::default()
                },
            )
            .map_err(|e| at(format!("cannot read OBJ: {e}")))?;
            let mut mesh = Mesh::default();
            for m in models {
                let part = Mesh {
                    vertices: m
                        .mesh
                        .positions
                        .chunks_exact(3)
                        .map(|p| geom::vector([p[0], p[1], p[2]]))
                        .collect(),
                    indices: m
                        .mesh
                        .indices
                        .chunks_exact(3)
                        .map(|t| [t[0], t[1], t[2]])
                        .collect(),
                };
                mesh = mesh.merge(part);
            }
            mesh
        }
        "stl" => {
            let mut f = std::fs::File::open(path).map_err(|e| at(format!("cannot open: {e}")))?;
            let stl = stl_io::read_stl(&mut f).map_err(|e| at(format!("cannot read STL: {e}")))?;
            Mesh {
                vertices: stl
                    .vertices
                    .iter()
                    .map(|v| Vector::new(v[0], v[1], v[2]))
                    .collect(),
                indices: stl
                    .faces
                    .iter()
                    .map(|f| {
                        [
                            f.vertices[0] as u32,
                            f.vertices[1] as u32,
                            f.vertices[2] as u32,
                        ]
                    })
                    .collect(),
            }
        }
        other => {
            return Err(at(format!(
                "unsupported mesh format {other:?} (OBJ or STL)"
            )));
        }
    };
    if mesh.indices.is_empty() {
        return Err(at("mesh has no triangles".into()));
    }
    if mesh.vertices.iter().any(|v| !v.is_finite()) {
        return Err(at("mesh has non-finite vertices".into()));
    }
    let n = mesh.vertices.len() as u32;
    if mesh.indices.iter().flatten().any(|i| *i >= n) {
        return Err(at("mesh indexes a vertex that does not exist".into()));
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinders_are_named_by_how_they_lie_and_the_rest_by_the_catalogue() {
        let cat = builtin_catalog();
        let first = |class: &str| cat.iter().find(|o| o.class == class).unwrap().clone();
        let (standing, lying, mug) = (
            first("vertical_cylinder"),
            first("horizontal_cylinder"),
            first("mug"),
        );
        let upright = Rotation::from_rotation_z(0.7);
        let on_side = Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2);
        let tilted = |deg: f32| Rotation::from_rotation_y(deg.to_radians());
        // As modelled (and at any yaw), each keeps its catalogue class.
        assert_eq!(standing.class_as_placed(upright), "vertical_cylinder");
        assert_eq!(lying.class_as_placed(upright), "horizontal_cylinder");
        // A standing can knocked over lies; the lying one stood on its end stands.
        assert_eq!(standing.class_as_placed(on_side), "horizontal_cylinder");
        assert_eq!(lying.class_as_placed(on_side), "vertical_cylinder");
        // The boundary is 45 degrees of tilt.
        assert_eq!(standing.class_as_placed(tilted(40.0)), "vertical_cylinder");
        assert_eq!(
            standing.class_as_placed(tilted(50.0)),
            "horizontal_cylinder"
        );
        // Other classes do not depend on the pose.
        for r in [upright, on_side, tilted(50.0)] {
            assert_eq!(mug.class_as_placed(r), "mug");
        }
    }

    #[test]
    fn catalog_has_ninety_objects_of_eight_classes_facing_outwards() {
        let cat = builtin_catalog();
        assert_eq!(cat.len(), 90);
        for class in CLASSES {
            assert!(
                cat.iter().filter(|o| o.class == class).count() >= 11,
                "{class}"
            );
        }
        for o in &cat {
            let v = o.mesh.signed_volume();
            assert!(v > 0.0, "{} has volume {v}", o.id);
            assert_eq!(o.mesh.open_edges(), 0, "{} is a closed surface", o.id);
            let (lo, hi) = o.mesh.bounds();
            assert!(lo.z.abs() < 1e-4, "{} rests on z=0 ({})", o.id, lo.z);
            assert!(
                hi.z < 0.3 && (hi - lo).max_element() < 0.3,
                "{} is hand-sized",
                o.id
            );
            SolidObject::new(o.clone()).unwrap();
        }
        // Same ids, same shapes, every time.
        assert_eq!(builtin_catalog()[17].mesh.vertices, cat[17].mesh.vertices);
    }

    #[test]
    fn a_mesh_splits_into_its_connected_parts_even_when_its_vertices_repeat() {
        let a = cuboid(0.02, 0.02, 0.02);
        let b = cuboid(0.01, 0.01, 0.03).transformed(&Pose::from_translation(Vector::X * 0.05));
        let parts = a.clone().merge(b.clone()).parts();
        assert_eq!(parts.len(), 2);
        for (part, whole) in parts.iter().zip([&a, &b]) {
            assert_eq!(part.indices.len(), whole.indices.len());
            assert!((part.signed_volume() - whole.signed_volume()).abs() < 1e-9);
        }
        // Every triangle with vertices of its own, as an STL file stores them: still one part.
        let soup = Mesh {
            vertices: a
                .indices
                .iter()
                .flat_map(|t| t.map(|i| a.vertices[i as usize]))
                .collect(),
            indices: (0..a.indices.len() as u32)
                .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
                .collect(),
        };
        assert_eq!(soup.parts().len(), 1);
        assert!(Mesh::default().parts().is_empty());
        let mug = builtin_catalog()
            .into_iter()
            .find(|o| o.class == "mug")
            .unwrap();
        assert!(
            mug.mesh.parts().len() > 1,
            "a mug's handle is apart from its wall"
        );
    }

    #[test]
    fn lathe_cylinder_volume_matches_geometry() {
        let m = lathe(&[(0.0, 0.0), (0.05, 0.0), (0.05, 0.1), (0.0, 0.1)], 64);
        let exact = std::f32::consts::PI * 0.05 * 0.05 * 0.1;
        assert!(
            (m.signed_volume() - exact).abs() / exact < 0.01,
            "{}",
            m.signed_volume()
        );
        let c = cylinder(0.05, 0.1);
        assert!(
            (c.signed_volume() - exact).abs() / exact < 0.02,
            "{}",
            c.signed_volume()
        );
    }

    #[test]
    fn user_catalog_loads_stl_and_obj_and_rejects_bad_entries() {
        let dir = tempfile::tempdir().unwrap();
        let m = cuboid(50.0, 40.0, 30.0); // millimetres
        let tris: Vec<stl_io::Triangle> = m
            .indices
            .iter()
            .map(|t| {
                let v = |i: u32| {
                    let p = m.vertices[i as usize];
                    stl_io::Vertex::new([p.x, p.y, p.z])
                };
                stl_io::Triangle {
                    normal: stl_io::Normal::new([0.0, 0.0, 0.0]),
                    vertices: [v(t[0]), v(t[1]), v(t[2])],
                }
            })
            .collect();
        let mut f = std::fs::File::create(dir.path().join("b.stl")).unwrap();
        stl_io::write_stl(&mut f, tris.iter()).unwrap();
        let mut obj = String::new();
        for v in &m.vertices {
            obj.push_str(&format!("v {} {} {}\n", v.x, v.y, v.z + 100.0));
        }
        for t in &m.indices {
            obj.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
        }
        std::fs::write(dir.path().join("b.obj"), obj).unwrap();
        let cat = dir.path().join("catalog.toml");
        std::fs::write(&cat, "[[object]]\nid = \"tea\"\nclass = \"box\"\nmesh = \"b.stl\"\nscale = 0.001\n[[object]]\nid = \"tea2\"\nclass = \"box\"\nmesh = \"b.obj\"\nscale = 0.001\n").unwrap();
        let objs = load_catalog(&cat).unwrap();
        assert_eq!(objs.len(), 2);
        for o in &objs {
            let (lo, hi) = o.mesh.bounds();
            assert!(
                lo.z.abs() < 1e-6 && (hi.x - lo.x - 0.05).abs() < 1e-5,
                "{}: {lo:?} {hi:?}",
                o.id
            );
        }
        std::fs::write(
            &cat,
            "[[object]]\nid = \"x\"\nclass = \"teapot\"\nmesh = \"b.stl\"\n",
        )
        .unwrap();
        assert!(
            load_catalog(&cat)
                .unwrap_err()
                .to_string()
                .contains("unknown class \"teapot\"")
        );
        // Degenerate meshes: a flat one, an open one, and an inside-out one (turned outwards).
        let write_obj = |name: &str, m: &Mesh| {
            let mut obj = String::new();
            for v in &m.vertices {
                obj.push_str(&format!("v {} {} {}\n", v.x, v.y, v.z));
            }
            for t in &m.indices {
                obj.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
            }
            std::fs::write(dir.path().join(name), obj).unwrap();
            std::fs::write(
                &cat,
                format!("[[object]]\nid = \"d\"\nclass = \"box\"\nmesh = \"{name}\"\n"),
            )
            .unwrap();
            load_catalog(&cat)
        };
        let e = write_obj("flat.obj", &cuboid(0.05, 0.04, 0.0005)).unwrap_err();
        assert!(
            e.to_string().contains("flat.obj") && e.to_string().contains("degenerate mesh"),
            "{e}"
        );
        let mut open = cuboid(0.05, 0.04, 0.03);
        open.indices.truncate(6);
        let e = write_obj("open.obj", &open).unwrap_err();
        assert!(
            e.to_string().contains("open.obj") && e.to_string().contains("not a closed surface"),
            "{e}"
        );
        let mut inside_out = cuboid(0.05, 0.04, 0.03);
        for t in &mut inside_out.indices {
            t.swap(1, 2);
        }
        let o = write_obj("inside_out.obj", &inside_out).unwrap();
        assert!(o[0].mesh.signed_volume() > 0.0);
        // A mug in millimetres given without its scale.
        let e = write_obj("mm.obj", &cuboid(50.0, 40.0, 30.0))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("mm.obj")
                && e.contains("larger than a metre")
                && e.contains("scale = 0.001"),
            "{e}"
        );
        // A material: fixed by the entry, or an error naming the file for an unknown one.
        std::fs::write(&cat, "[[object]]\nid = \"g\"\nclass = \"box\"\nmesh = \"b.stl\"\nscale = 0.001\nmaterial = \"glossy\"\n").unwrap();
        assert_eq!(
            load_catalog(&cat).unwrap()[0].material,
            Some(super::super::sensor::Material::Glossy)
        );
        std::fs::write(&cat, "[[object]]\nid = \"g\"\nclass = \"box\"\nmesh = \"b.stl\"\nscale = 0.001\nmaterial = \"shiny\"\n").unwrap();
        let e = load_catalog(&cat).unwrap_err().to_string();
        assert!(e.contains("catalog.toml") && e.contains("shiny"), "{e}");
        std::fs::write(dir.path().join("bad.stl"), b"solid x\nfacet normal").unwrap();
        assert!(
            load_mesh(&dir.path().join("bad.stl"))
                .unwrap_err()
                .to_string()
                .contains("bad.stl")
        );
    }

    #[test]
    fn catalogue_objects_weigh_by_density_or_mass_and_bad_values_name_the_entry() {
        let dir = tempfile::tempdir().unwrap();
        let m = cuboid(0.05, 0.04, 0.1);
        let mut obj = String::new();
        for v in &m.vertices {
            obj.push_str(&format!("v {} {} {}\n", v.x, v.y, v.z));
        }
        for t in &m.indices {
            obj.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
        }
        std::fs::write(dir.path().join("b.obj"), obj).unwrap();
        let cat = dir.path().join("catalog.toml");
        let load = |extra: &str| {
            std::fs::write(
                &cat,
                format!("[[object]]\nid = \"tea\"\nclass = \"box\"\nmesh = \"b.obj\"\n{extra}"),
            )
            .unwrap();
            load_catalog(&cat)
        };
        let volume = 0.05 * 0.04 * 0.1;
        let default = load("").unwrap();
        assert!((default[0].mass() - volume * crate::classes::DENSITY[0]).abs() < 1e-4);
        let dense = load("density = 1000.0\n").unwrap();
        assert!(
            (dense[0].mass() - volume * 1000.0).abs() < 1e-4,
            "{}",
            dense[0].mass()
        );
        let weighed = load("mass = 0.3\n").unwrap();
        assert!(
            (weighed[0].mass() - 0.3).abs() < 1e-4,
            "{}",
            weighed[0].mass()
        );
        for (extra, says) in [
            (
                "density = 0.0\n",
                "density must be a positive number, not 0",
            ),
            (
                "density = -2.0\n",
                "density must be a positive number, not -2",
            ),
            (
                "density = nan\n",
                "density must be a positive number, not NaN",
            ),
            ("mass = 0.0\n", "mass must be a positive number, not 0"),
            (
                "mass = 1.0\ndensity = 5.0\n",
                "give density or mass, not both",
            ),
        ] {
            let e = load(extra).unwrap_err().to_string();
            assert!(
                e.contains("catalog.toml") && e.contains("object tea") && e.contains(says),
                "{extra}: {e}"
            );
        }
    }

    #[test]
    fn bulk_densities_match_the_builtin_catalogue() {
        // The observed-scene judge weighs objects by crate::classes::BULK_DENSITY: mass over
        // the bounding box's volume of the built-in objects of each class.
        let cat = builtin_catalog();
        for (k, class) in CLASSES.iter().enumerate() {
            let (mut m, mut v) = (0.0, 0.0);
            for o in cat.iter().filter(|o| o.class == *class) {
                let (lo, hi) = o.mesh.bounds();
                let s = hi - lo;
                m += o.mass();
                v += s.x * s.y * s.z;
            }
            let bulk = m / v;
            let table = crate::classes::BULK_DENSITY[k];
            assert!(
                (bulk - table).abs() < 0.05 * table,
                "{class}: {bulk:.0} kg/m^3 against {table}"
            );
        }
    }
}
