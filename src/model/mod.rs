//! The GraspCaps network from Rust: loads an exported ONNX file with `tract-onnx`, reads the
//! model contract from its metadata, and runs batches of prepared clouds (with each cloud's
//! segment geometry for a model whose metadata names that second input). The ONNX file is parsed
//! once; an optimised plan is built per batch size on first use and reused. In that plan tract's
//! `TopK` and its single-axis max and sum are replaced by faster ops ([`fast`]) unless
//! [`Options::stock_ops`] asks otherwise, and matrix products run on a thread pool of
//! [`Options::threads`] (tract's own default is one). `docs/model.md` has the measurements behind
//! the constants below.

pub mod fast;

use std::{
    collections::HashMap,
    path::{Path, PathBuf},
    sync::{Arc, Mutex},
};

use tract_linalg::multithread::{Executor, multithread_tract_scope};
use tract_onnx::{prelude::*, tract_hir::internal::DimLike};

use crate::perception::prepare::{GEOMETRY, POINTS};

/// What the pipeline feeds a model and reads from it, as its metadata must say
/// (`docs/model.md`): key, the start the value must have, and what this graspcaps does.
const CONTRACT: [(&str, &str, &str); 4] = [
    (
        "point_order",
        "morton-10bit-xyz",
        "orders points by their 10-bit Morton code (morton-10bit-xyz)",
    ),
    (
        "normalisation",
        "centre (mean x, mean y, (min z + max z) / 2)",
        "centres on (mean x, mean y, (min z + max z) / 2) and divides by the largest coordinate",
    ),
    (
        "quaternion_order",
        "x,y,z,w",
        "reads quaternions as x,y,z,w",
    ),
    ("width_unit", "m", "reads widths in metres (m)"),
];

/// Checks a model's metadata against [`CONTRACT`], its output names and its classes; `contract`
/// makes the error of what differs.
fn check_contract(
    properties: &HashMap<String, String>,
    classes: &[String],
    contract: impl Fn(String) -> ModelError,
) -> Result<(), ModelError> {
    for (key, start, what) in CONTRACT {
        match properties.get(key) {
            Some(v) if v.starts_with(start) && (key != "width_unit" || v == start) => {}
            Some(v) => {
                return Err(contract(format!(
                    "model contract differs: graspcaps.{key} is \"{v}\", but this graspcaps {what}"
                )));
            }
            None => {
                return Err(contract(format!(
                    "model contract incomplete: no graspcaps.{key} in the metadata (this graspcaps {what})"
                )));
            }
        }
    }
    let names: Vec<&str> = OUTPUTS.iter().map(|(n, _)| *n).collect();
    if let Some(found) = names_differ(properties, "outputs", &names) {
        return Err(contract(format!(
            "model contract differs: graspcaps.outputs is {found}, but this graspcaps reads {names:?}"
        )));
    }
    let mut seen = std::collections::HashSet::new();
    if classes.is_empty() || classes.iter().any(|c| c.is_empty() || !seen.insert(c)) {
        return Err(contract(format!(
            "model contract differs: graspcaps.classes {classes:?} must be distinct, non-empty names"
        )));
    }
    Ok(())
}

/// `None` when metadata entry `key` is the JSON list `names`; else the entry as found ("missing"
/// when there is none), for the caller's error.
fn names_differ(properties: &HashMap<String, String>, key: &str, names: &[&str]) -> Option<String> {
    let found: Option<Vec<String>> = properties
        .get(key)
        .and_then(|v| serde_json::from_str(v).ok());
    if found.is_some_and(|f| f.iter().map(String::as_str).eq(names.iter().copied())) {
        None
    } else {
        Some(properties.get(key).map_or("missing".into(), |v| v.clone()))
    }
}

/// What went wrong with a model file: which file, at which stage, and what.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The file cannot be read, is not ONNX, or tract cannot load or plan its graph.
    #[error("{}: {problem}", path.display())]
    Load { path: PathBuf, problem: String },
    /// Its metadata does not carry this graspcaps' contract (`docs/model.md`).
    #[error("{}: {problem}", path.display())]
    Contract { path: PathBuf, problem: String },
    /// A pass failed: the inputs do not fit the model, or tract failed.
    #[error("{}: {problem}", path.display())]
    Run { path: PathBuf, problem: String },
}

impl ModelError {
    /// The model file.
    pub fn path(&self) -> &Path {
        match self {
            ModelError::Load { path, .. }
            | ModelError::Contract { path, .. }
            | ModelError::Run { path, .. } => path,
        }
    }
}

/// The contract and figures stored in the model's metadata.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModelMeta {
    pub arch: String,
    pub preset: String,
    pub classes: Vec<String>,
    pub test_accuracy: Option<f64>,
    pub test_grasp_accuracy: Option<f64>,
    /// Every `graspcaps.*` metadata entry, without the prefix.
    pub properties: HashMap<String, String>,
}

/// One network output for one cloud.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Per-class score (capsule norm or probability).
    pub scores: Vec<f32>,
    /// Per point: unit quaternion x, y, z, w.
    pub quaternion: Vec<[f32; 4]>,
    pub quality: Vec<f32>,
    /// Per point, metres.
    pub width: Vec<f32>,
    pub reconstruction: Vec<[f32; 3]>,
}

impl Prediction {
    pub fn class(&self) -> usize {
        self.scores
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or(0, |(i, _)| i)
    }
}

type Plan = Arc<TypedRunnableModel>;

/// How plans are built and run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Options {
    /// Keep tract's own `TopK` and `Reduce` (the baseline for [`fast`]).
    pub stock_ops: bool,
    /// Keep each k-NN as a score product and a [`fast::SelectTopk`] instead of one
    /// [`fast::KnnTopk`] (the same neighbours; the peer the fusion is measured against).
    pub unfused_knn: bool,
    /// Threads a pass runs on (tract's matrix products and our ops); 0 = automatic: one per
    /// core, except one for a pass whose largest intermediate tensor stays under
    /// [`SMALL_PASS`] bytes; 1 = tract's single thread.
    pub threads: usize,
    /// Most clouds per forward pass (larger batches run as several equal passes); 0 = as many
    /// as keep the largest intermediate tensor of a pass within [`PASS_BUDGET`] bytes.
    pub max_batch: usize,
}

/// Bytes the largest intermediate tensor of one forward pass may take when `max_batch` is
/// automatic: a paper-size export's 4 MiB k-NN score matrices per cloud run 8 permutations as two
/// passes of 4, the shipped `cpu`-preset models' (256 KiB per cloud) as one.
pub const PASS_BUDGET: usize = 16 << 20;

/// With automatic threads, a pass whose largest intermediate tensor stays under this many bytes
/// runs on one thread: waking the pool costs more than it saves.
pub const SMALL_PASS: usize = 1 << 20;

/// mimalloc's `mi_option_purge_delay` (its position in mimalloc.h's `mi_option_e`; the Rust
/// bindings name only some of the options).
const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// For a process whose global allocator is mimalloc: keep freed memory for reuse instead of
/// handing it back to the OS after mimalloc's default 10 ms, so the large tensors of the next
/// forward pass land on pages already mapped (no fresh page faults, which the kernel zeroes). Peak
/// memory is unchanged; it is just not returned while the process runs. Harmless under another
/// allocator (it sets an option of a library that is then unused).
///
/// # Safety
/// mimalloc's option setters are not thread safe: call this first thing in `main`, before any
/// other thread runs.
pub unsafe fn keep_freed_memory() {
    // SAFETY: the caller guarantees no other thread reads mimalloc's options meanwhile; -1 is
    // a valid purge delay ("never purge", mimalloc.h).
    unsafe { libmimalloc_sys::mi_option_set(MI_OPTION_PURGE_DELAY, -1) };
}

/// Splits `batch` clouds into the fewest passes of at most `max` (at least 1), as equal as
/// possible: the sizes of the passes, in order.
pub fn passes(batch: usize, max: usize) -> Vec<usize> {
    if batch == 0 {
        return Vec::new();
    }
    let n = batch.div_ceil(max.max(1));
    (0..n)
        .map(|i| batch / n + usize::from(i < batch % n))
        .collect()
}

/// Time one node of a plan took per pass ([`Model::profile`]).
#[derive(Debug, Clone)]
pub struct NodeTime {
    pub name: String,
    pub op: String,
    /// The node's first output fact (type and shape).
    pub output: String,
    pub seconds: f64,
}

/// A loaded model.
pub struct Model {
    path: PathBuf,
    parsed: InferenceModel,
    plans: Mutex<HashMap<usize, Plan>>,
    options: Options,
    /// The plan's thread pool, when a pass may use more than one thread.
    pool: Option<Executor>,
    /// Bytes of the largest intermediate tensor of a one-cloud pass.
    largest_per_cloud: usize,
    pub meta: ModelMeta,
    /// SHA-256 of the file, naming this model in caches.
    pub sha256: String,
    /// Most clouds per forward pass ([`Options::max_batch`], resolved).
    pub max_batch: usize,
    /// The model takes the segment geometry `geometry [batch, 6]` beside the points
    /// ([`crate::perception::prepare::geometry`]; its metadata's `graspcaps.geometry` names them).
    pub geometry: bool,
}

/// The segment geometry of one cloud ([`GEOMETRY`]).
pub type Geometry = [f32; GEOMETRY.len()];

const OUTPUTS: [(&str, usize); 5] = [
    ("scores", 0),
    ("quaternion", 4),
    ("quality", 1),
    ("width", 1),
    ("reconstruction", 3),
];

/// Threads a plan may use: `Options::threads`, where 0 means one per core.
fn threads(options: Options) -> usize {
    match options.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    }
}

impl Model {
    /// Loads and checks a model file: it must parse, carry the graspcaps contract, and accept
    /// `points [batch, 1024, 3]`.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        Self::load_with(path, Options::default())
    }

    /// [`Model::load`] with plan options.
    pub fn load_with(path: &Path, options: Options) -> Result<Self, ModelError> {
        let err = |problem: String| ModelError::Load {
            path: path.to_path_buf(),
            problem,
        };
        let contract = |problem: String| ModelError::Contract {
            path: path.to_path_buf(),
            problem,
        };
        let bytes = std::fs::read(path).map_err(|e| err(format!("cannot read: {e}")))?;
        let sha256 = {
            use sha2::Digest;
            format!("{:x}", sha2::Sha256::digest(&bytes))
        };
        let onnx = tract_onnx::onnx();
        let proto = onnx
            .proto_model_for_read(&mut bytes.as_slice())
            .map_err(|e| err(format!("not an ONNX model: {e}")))?;
        let parsed = onnx
            .model_for_proto_model(&proto)
            .map_err(|e| err(format!("ONNX graph does not load: {e}")))?;
        let mut properties = HashMap::new();
        for entry in &proto.metadata_props {
            if let Some(k) = entry.key.strip_prefix("graspcaps.") {
                properties.insert(k.to_string(), entry.value.clone());
            }
        }
        if properties.get("format").map(String::as_str) != Some("graspcaps-model-1") {
            return Err(contract(
                "not a graspcaps model: metadata graspcaps.format is not graspcaps-model-1".into(),
            ));
        }
        let classes: Vec<String> = properties
            .get("classes")
            .and_then(|c| serde_json::from_str(c).ok())
            .ok_or_else(|| {
                contract("metadata graspcaps.classes is missing or not a JSON list".into())
            })?;
        check_contract(&properties, &classes, contract)?;
        let inputs = parsed
            .input_outlets()
            .map_err(|e| err(format!("ONNX graph has no inputs: {e}")))?
            .len();
        let geometry = match inputs {
            1 => false,
            2 => {
                if let Some(found) = names_differ(&properties, "geometry", &GEOMETRY) {
                    return Err(contract(format!(
                        "model contract differs: a second input needs graspcaps.geometry {GEOMETRY:?}, but it is {found}"
                    )));
                }
                true
            }
            n => {
                return Err(contract(format!(
                    "model has {n} inputs; this graspcaps feeds points [batch, {POINTS}, 3] and, where the metadata names it, the segment geometry"
                )));
            }
        };
        let num = |k: &str| properties.get(k).and_then(|v| v.parse().ok());
        let meta = ModelMeta {
            arch: properties.get("arch").cloned().unwrap_or_default(),
            preset: properties.get("preset").cloned().unwrap_or_default(),
            test_accuracy: num("test_accuracy"),
            test_grasp_accuracy: num("test_grasp_accuracy"),
            classes,
            properties,
        };
        let mut model = Model {
            path: path.to_path_buf(),
            parsed,
            plans: Mutex::new(HashMap::new()),
            options,
            pool: match threads(options) {
                1 => None,
                n => Some(Executor::multithread(n)),
            },
            largest_per_cloud: 1,
            meta,
            sha256,
            max_batch: options.max_batch,
            geometry,
        };
        let one = model.plan(1)?;
        // The largest tensor a node computes (constants, the weights, excluded).
        model.largest_per_cloud = one
            .model()
            .nodes()
            .iter()
            .flat_map(|n| &n.outputs)
            .filter(|o| o.fact.konst.is_none())
            .filter_map(|o| {
                let shape = o.fact.shape.as_concrete()?;
                Some(shape.iter().product::<usize>() * o.fact.datum_type.size_of())
            })
            .max()
            .unwrap_or(1)
            .max(1);
        if model.max_batch == 0 {
            model.max_batch = (PASS_BUDGET / model.largest_per_cloud).max(1);
        }
        Ok(model)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A pass that failed (see [`ModelError::Run`]).
    fn error(&self, problem: String) -> ModelError {
        ModelError::Run {
            path: self.path.clone(),
            problem,
        }
    }

    /// A plan that tract could not make (see [`ModelError::Load`]).
    fn load_error(&self, problem: String) -> ModelError {
        ModelError::Load {
            path: self.path.clone(),
            problem,
        }
    }

    /// The executor a pass over `batch` clouds runs under ([`Options::threads`]).
    fn executor(&self, batch: usize) -> Executor {
        match &self.pool {
            Some(pool)
                if self.options.threads != 0 || batch * self.largest_per_cloud >= SMALL_PASS =>
            {
                pool.clone()
            }
            _ => Executor::SingleThread,
        }
    }

    fn plan(&self, batch: usize) -> Result<Plan, ModelError> {
        if let Some(p) = self.plans.lock().expect("plan cache").get(&batch) {
            return Ok(Arc::clone(p));
        }
        let mut parsed = self
            .parsed
            .clone()
            .with_input_fact(0, f32::fact([batch, POINTS, 3]).into());
        if self.geometry {
            parsed = parsed
                .and_then(|m| m.with_input_fact(1, f32::fact([batch, GEOMETRY.len()]).into()));
        }
        let typed = parsed
            .and_then(|m| m.into_typed())
            .and_then(|m| {
                if self.options.stock_ops {
                    m.into_optimized()
                } else {
                    fast::into_optimized_with(m, !self.options.unfused_knn)
                }
            })
            .map_err(|e| {
                self.load_error(format!(
                    "model does not accept points [{batch}, {POINTS}, 3]: {e:#}"
                ))
            })?;
        let outputs = typed
            .output_outlets()
            .map_err(|e| self.load_error(e.to_string()))?
            .to_vec();
        if outputs.len() != OUTPUTS.len() {
            return Err(self.load_error(format!(
                "model has {} outputs, expected {}",
                outputs.len(),
                OUTPUTS.len()
            )));
        }
        for (outlet, (name, last)) in outputs.iter().zip(OUTPUTS) {
            let fact = typed
                .outlet_fact(*outlet)
                .map_err(|e| self.load_error(e.to_string()))?;
            let shape: Vec<Option<usize>> = fact.shape.iter().map(|d| d.to_usize().ok()).collect();
            let expected: Vec<Option<usize>> = match name {
                "scores" => vec![Some(batch), Some(self.meta.classes.len())],
                _ if last == 1 => vec![Some(batch), Some(POINTS)],
                _ => vec![Some(batch), Some(POINTS), Some(last)],
            };
            if shape != expected {
                return Err(self.load_error(format!(
                    "output {name} has shape {shape:?}, expected {expected:?}"
                )));
            }
        }
        let plan = typed
            .into_runnable()
            .map_err(|e| self.load_error(e.to_string()))?;
        self.plans
            .lock()
            .expect("plan cache")
            .insert(batch, Arc::clone(&plan));
        Ok(plan)
    }

    /// Runs the network on prepared clouds (each [`POINTS`] normalised points in canonical order),
    /// in passes of at most [`Model::max_batch`]. A model that takes the segment geometry
    /// ([`Model::geometry`]) needs [`Model::run_with`].
    pub fn run(&self, clouds: &[Vec<[f32; 3]>]) -> Result<Vec<Prediction>, ModelError> {
        self.run_with(clouds, None)
    }

    /// [`Model::run`] with each cloud's segment geometry, which a model without the geometry
    /// input does not read.
    pub fn run_with(
        &self,
        clouds: &[Vec<[f32; 3]>],
        geometry: Option<&[Geometry]>,
    ) -> Result<Vec<Prediction>, ModelError> {
        let geometry = match geometry {
            Some(g) if g.len() != clouds.len() => {
                return Err(self.error(format!(
                    "{} clouds but {} geometries",
                    clouds.len(),
                    g.len()
                )));
            }
            _ if !self.geometry => None,
            None => {
                return Err(self.error(
                    "the model takes the segment geometry beside the points (graspcaps.geometry), and none was given".into(),
                ));
            }
            g => g,
        };
        let mut out = Vec::with_capacity(clouds.len());
        let mut start = 0;
        for n in passes(clouds.len(), self.max_batch) {
            let range = start..start + n;
            out.extend(self.run_pass(&clouds[range.clone()], geometry.map(|g| &g[range]))?);
            start += n;
        }
        Ok(out)
    }

    /// The input tensors: `points [clouds, POINTS, 3]` (every cloud must have [`POINTS`] points)
    /// and, for a geometry model, `geometry [clouds, 6]`.
    fn inputs(
        &self,
        clouds: &[Vec<[f32; 3]>],
        geometry: Option<&[Geometry]>,
    ) -> Result<TVec<TValue>, ModelError> {
        if let Some(c) = clouds.iter().find(|c| c.len() != POINTS) {
            return Err(self.error(format!(
                "a cloud has {} points, the model takes {POINTS}",
                c.len()
            )));
        }
        let flat: Vec<f32> = clouds.iter().flatten().flatten().copied().collect();
        let points = Tensor::from_shape(&[clouds.len(), POINTS, 3], &flat)
            .map_err(|e| self.error(e.to_string()))?;
        let mut out = tvec!(points.into());
        if self.geometry {
            let flat: Vec<f32> = match geometry {
                Some(g) => g.iter().flatten().copied().collect(),
                None => vec![0.0; clouds.len() * GEOMETRY.len()],
            };
            let g = Tensor::from_shape(&[clouds.len(), GEOMETRY.len()], &flat)
                .map_err(|e| self.error(e.to_string()))?;
            out.push(g.into());
        }
        Ok(out)
    }

    /// The multiply-adds of a pass over `batch` clouds as tract's cost model counts them in the
    /// plan (its matrix products, mostly): the arithmetic a pass cannot do without, for
    /// `benches/inference.rs`'s floor.
    pub fn fmas(&self, batch: usize) -> Result<u64, ModelError> {
        use tract_onnx::tract_core::ops::Cost;
        let plan = self.plan(batch)?;
        let model = plan.model();
        let mut total = 0u64;
        for node in model.nodes() {
            let facts = model
                .node_input_facts(node.id)
                .map_err(|e| self.load_error(e.to_string()))?;
            let costs = node
                .op
                .cost(&facts)
                .map_err(|e| self.load_error(e.to_string()))?;
            for (cost, n) in costs {
                if matches!(cost, Cost::FMA(_)) {
                    total += n.to_usize().map_err(|e| self.load_error(e.to_string()))? as u64;
                }
            }
        }
        Ok(total)
    }

    /// Times every node of the plan for one pass over `clouds`, summed over `runs` passes (after
    /// one untimed pass), slowest first: where a forward pass spends its time, for performance
    /// work (`examples/profile_ops.rs`). A geometry model takes each cloud's `geometry`.
    pub fn profile(
        &self,
        clouds: &[Vec<[f32; 3]>],
        geometry: Option<&[Geometry]>,
        runs: usize,
    ) -> Result<Vec<NodeTime>, ModelError> {
        let input = self.inputs(clouds, geometry)?;
        let plan = self.plan(clouds.len())?;
        let mut times = vec![std::time::Duration::ZERO; plan.model().nodes().len()];
        for run in 0..=runs {
            let mut state = tract_onnx::tract_core::internal::SimpleState::new(&plan)
                .map_err(|e| self.error(e.to_string()))?;
            multithread_tract_scope(self.executor(clouds.len()), || {
                state.run_plan_with_eval(input.clone(), |ctx, st, node, inputs| {
                    let t = std::time::Instant::now();
                    let out = tract_onnx::tract_core::plan::eval(ctx, st, node, inputs);
                    if run > 0 {
                        times[node.id] += t.elapsed();
                    }
                    out
                })
            })
            .map_err(|e| self.error(format!("inference failed: {e}")))?;
        }
        let mut nodes: Vec<NodeTime> = plan
            .model()
            .nodes()
            .iter()
            .map(|n| NodeTime {
                name: n.name.clone(),
                op: n.op.name().to_string(),
                output: n
                    .outputs
                    .first()
                    .map(|o| format!("{:?}", o.fact))
                    .unwrap_or_default(),
                seconds: times[n.id].as_secs_f64() / runs.max(1) as f64,
            })
            .collect();
        nodes.sort_by(|a, b| b.seconds.total_cmp(&a.seconds));
        Ok(nodes)
    }

    /// One forward pass over all of `clouds`.
    fn run_pass(
        &self,
        clouds: &[Vec<[f32; 3]>],
        geometry: Option<&[Geometry]>,
    ) -> Result<Vec<Prediction>, ModelError> {
        let batch = clouds.len();
        if batch == 0 {
            return Ok(Vec::new());
        }
        let input = self.inputs(clouds, geometry)?;
        let plan = self.plan(batch)?;
        let out = multithread_tract_scope(self.executor(batch), || plan.run(input))
            .map_err(|e| self.error(format!("inference failed: {e}")))?;
        let view = |i: usize| -> Result<Vec<f32>, ModelError> {
            Ok(out[i]
                .to_plain_array_view::<f32>()
                .map_err(|e| self.error(e.to_string()))?
                .iter()
                .copied()
                .collect())
        };
        let (scores, quat, quality, width, recon) =
            (view(0)?, view(1)?, view(2)?, view(3)?, view(4)?);
        let nc = self.meta.classes.len();
        Ok((0..batch)
            .map(|b| Prediction {
                scores: scores[b * nc..(b + 1) * nc].to_vec(),
                quaternion: quat[b * POINTS * 4..(b + 1) * POINTS * 4]
                    .chunks_exact(4)
                    .map(|q| [q[0], q[1], q[2], q[3]])
                    .collect(),
                quality: quality[b * POINTS..(b + 1) * POINTS].to_vec(),
                width: width[b * POINTS..(b + 1) * POINTS].to_vec(),
                reconstruction: recon[b * POINTS * 3..(b + 1) * POINTS * 3]
                    .chunks_exact(3)
                    .map(|p| [p[0], p[1], p[2]])
                    .collect(),
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_are_few_and_even() {
        assert_eq!(passes(0, 4), Vec::<usize>::new());
        assert_eq!(passes(8, 4), [4, 4]);
        assert_eq!(passes(8, 64), [8]);
        assert_eq!(passes(9, 4), [3, 3, 3]);
        assert_eq!(passes(5, 0), [1, 1, 1, 1, 1]);
        for batch in 1..20 {
            for max in 1..10 {
                let p = passes(batch, max);
                assert_eq!(p.iter().sum::<usize>(), batch);
                assert!(p.iter().all(|n| (1..=max).contains(n)));
                assert_eq!(p.len(), batch.div_ceil(max));
            }
        }
    }

    /// The shipped models' k-NN top-ks and gathers-then-max all take our ops (one each per
    /// EdgeConv), so the parity tests run through them.
    #[test]
    fn shipped_models_take_the_fast_ops() {
        for name in ["graspcaps.onnx", "baseline.onnx"] {
            let path = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("models")
                .join(name);
            let unfused = Options {
                unfused_knn: true,
                ..Options::default()
            };
            // Fused where the k-NN's scores can be the plan's to the bit (x86_64 with FMA).
            let fused = fast::fuses_here();
            for (options, knn) in [(Options::default(), fused), (unfused, false)] {
                let model = Model::load_with(&path, options).unwrap();
                let plan = model.plan(2).unwrap();
                let typed = plan.model();
                let count = |op: &str| typed.nodes().iter().filter(|n| n.op.name() == op).count();
                let case = format!("{name}, k-NN fused: {knn}");
                assert_eq!(count("KnnTopk"), if knn { 4 } else { 0 }, "{case}");
                assert_eq!(count("SelectTopk"), if knn { 0 } else { 4 }, "{case}");
                assert_eq!(count("GatherMax"), 4, "{case}");
                assert_eq!(count("TopK") + count("Gather"), 0, "{case}");
                assert_eq!(
                    count("WholeConcat"),
                    if knn { 0 } else { 8 } + 1 + usize::from(model.geometry),
                    "{case}: 4 x 2 k-NN operands (unless fused), the MLP input and the geometry beside the embedding"
                );
                // Only the max over the neighbours reads the k-NN indices, so none are sorted.
                let sorted = typed
                    .nodes()
                    .iter()
                    .filter_map(|n| n.op_as::<fast::SelectTopk>())
                    .filter(|t| t.sorted)
                    .count();
                assert_eq!(sorted, 0, "{case}");
            }
        }
    }

    #[test]
    fn small_passes_run_on_one_thread_unless_threads_are_set() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/graspcaps.onnx");
        let single = |m: &Model, batch| matches!(m.executor(batch), Executor::SingleThread);
        let auto = Model::load(&path).unwrap();
        // The shipped model's largest tensor per cloud: 256 x 256 floats (the k-NN scores
        // unfused, the shared MLP's output either way).
        assert_eq!(auto.largest_per_cloud, 256 * 256 * 4);
        assert!(single(&auto, 1));
        assert_eq!(single(&auto, 8), threads(auto.options) == 1);
        let two = Options {
            threads: 2,
            ..Options::default()
        };
        let two = Model::load_with(&path, two).unwrap();
        assert!(!single(&two, 1));
        let one = Options {
            threads: 1,
            ..Options::default()
        };
        assert!(single(&Model::load_with(&path, one).unwrap(), 8));
    }
}
