//! The shipped models from Rust: tract matches the outputs export.py recorded with onnxruntime,
//! the metadata carries the contract, and broken model files fail with clear errors.

use crate::common::root;

use graspcaps::{
    model::{Geometry, Model, Options},
    perception::prepare::{self, Prepared},
};
use safetensors::SafeTensors;

fn floats(st: &SafeTensors, name: &str) -> Vec<f32> {
    st.tensor(name)
        .unwrap()
        .data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect()
}

/// The fixture's `points` as clouds of 1024.
fn read_clouds(fixture: &std::path::Path) -> Vec<Vec<[f32; 3]>> {
    let bytes = std::fs::read(fixture).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    floats(&st, "points")
        .chunks_exact(1024 * 3)
        .map(|c| c.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect())
        .collect()
}

fn parity(model: &str, fixture: &str) {
    let m = Model::load(&root().join("models").join(model)).unwrap();
    assert_eq!(m.meta.classes.len(), 8);
    assert_eq!(m.meta.classes[0], "box");
    assert_eq!(m.meta.properties["quaternion_order"], "x,y,z,w");
    assert_eq!(m.meta.properties["width_unit"], "m");
    let fixture = root().join("tests/data/model").join(fixture);
    let clouds = read_clouds(&fixture);
    let bytes = std::fs::read(&fixture).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    // A geometry model: the geometry export.py fed, which replay's own computation from the
    // views' points, centre and scale must reproduce.
    let geometry: Option<Vec<Geometry>> = m.geometry.then(|| {
        let fed: Vec<Geometry> = floats(&st, "geometry")
            .chunks_exact(6)
            .map(|g| g.try_into().unwrap())
            .collect();
        let (centre, scale) = (floats(&st, "centre"), floats(&st, "scale"));
        for (i, cloud) in clouds.iter().enumerate() {
            let prep = Prepared {
                points: cloud.clone(),
                source: (0..cloud.len()).collect(),
                centre: centre[i * 3..i * 3 + 3].try_into().unwrap(),
                scale: scale[i],
            };
            let ours = prepare::geometry(&prep, None);
            for (a, b) in ours.iter().zip(&fed[i]) {
                assert!(
                    (a - b).abs() <= 1e-5 * b.abs().max(1.0),
                    "{model}: geometry {ours:?} against {:?}",
                    fed[i]
                );
            }
        }
        fed
    });
    assert!(
        m.geometry || st.tensor("geometry").is_err(),
        "{model}: the fixture has a geometry the model does not take"
    );
    let run = |m: &Model, clouds: &[Vec<[f32; 3]>], geometry: Option<&[Geometry]>| {
        m.run_with(clouds, geometry).unwrap()
    };
    // The whole batch at once, one cloud at a time, and passes of at most two (the automatic
    // split of large batches) must all match.
    let batch = run(&m, &clouds, geometry.as_deref());
    let single: Vec<_> = clouds
        .iter()
        .enumerate()
        .map(|(i, c)| {
            run(
                &m,
                std::slice::from_ref(c),
                geometry.as_ref().map(|g| &g[i..i + 1]),
            )
            .remove(0)
        })
        .collect();
    let options = Options {
        max_batch: 2,
        ..Options::default()
    };
    let split = run(
        &Model::load_with(&root().join("models").join(model), options).unwrap(),
        &clouds,
        geometry.as_deref(),
    );
    assert_eq!(split.len(), clouds.len());
    // Stock tract (its own TopK and Reduce), run only where a cloud differs from onnxruntime:
    // whether our ops do too.
    let stock = std::cell::OnceCell::new();
    let stock = || {
        stock.get_or_init(|| {
            let options = Options {
                stock_ops: true,
                ..Options::default()
            };
            run(
                &Model::load_with(&root().join("models").join(model), options).unwrap(),
                &clouds,
                geometry.as_deref(),
            )
        })
    };
    /// One cloud's outputs, in the fixture's order and layout.
    fn outputs(p: &graspcaps::model::Prediction) -> [(&'static str, Vec<f32>); 5] {
        [
            ("scores", p.scores.clone()),
            (
                "quaternion",
                p.quaternion.iter().flatten().copied().collect(),
            ),
            ("quality", p.quality.clone()),
            ("width", p.width.clone()),
            (
                "reconstruction",
                p.reconstruction.iter().flatten().copied().collect(),
            ),
        ]
    }
    let worst = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f32, f32::max)
    };
    let n = clouds.len();
    // The fixture's outputs, one slice of each per cloud.
    let expected: Vec<Vec<f32>> = outputs(&batch[0])
        .iter()
        .map(|(name, _)| floats(&st, name))
        .collect();
    for preds in [&batch, &single, &split] {
        assert_eq!(preds.len(), n);
        // Per cloud, the worst difference from onnxruntime over every output.
        let mut off = Vec::new();
        for (c, pred) in preds.iter().enumerate() {
            let mut cloud_worst = 0.0f32;
            for ((name, values), expected) in outputs(pred).into_iter().zip(&expected) {
                let per = expected.len() / n;
                assert_eq!(values.len(), per, "{model} {name}");
                cloud_worst = cloud_worst.max(worst(&values, &expected[c * per..(c + 1) * per]));
            }
            if cloud_worst > 1e-4 {
                off.push((c, cloud_worst));
            }
        }
        // A cloud may differ where the k-NN of a layer meets a near-tie that tract's rounding
        // decides otherwise than onnxruntime's (the neighbour swaps, and the difference spreads
        // through the layers after it): then stock tract must give our numbers, and most
        // clouds must still match onnxruntime.
        assert!(
            2 * off.len() < n,
            "{model}: clouds {off:?} differ from onnxruntime by more than 1e-4"
        );
        for &(c, _) in &off {
            for ((name, ours), (_, theirs)) in
                outputs(&preds[c]).into_iter().zip(outputs(&stock()[c]))
            {
                let d = worst(&ours, &theirs);
                assert!(
                    d <= 1e-5,
                    "{model} cloud {c} {name}: differs from onnxruntime, and from stock tract by {d}"
                );
            }
        }
    }
}

#[test]
fn graspcaps_matches_onnxruntime() {
    parity("graspcaps.onnx", "graspcaps-parity.safetensors");
}

#[test]
fn baseline_matches_onnxruntime() {
    parity("baseline.onnx", "baseline-parity.safetensors");
}

#[test]
fn broken_model_files_fail_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let missing = Model::load(&dir.path().join("none.onnx"))
        .err()
        .unwrap()
        .to_string();
    assert!(
        missing.contains("none.onnx") && missing.contains("cannot read"),
        "{missing}"
    );

    let junk = dir.path().join("junk.onnx");
    std::fs::write(&junk, b"\x08\x07this is not protobuf at all \xff\xff\xff").unwrap();
    let e = Model::load(&junk).err().unwrap().to_string();
    assert!(e.contains("junk.onnx"), "{e}");

    // Truncated: the first half of a real model.
    let real = std::fs::read(root().join("models/graspcaps.onnx")).unwrap();
    let cut = dir.path().join("cut.onnx");
    std::fs::write(&cut, &real[..real.len() / 2]).unwrap();
    let e = Model::load(&cut).err().unwrap().to_string();
    assert!(
        e.contains("cut.onnx") && (e.contains("not an ONNX model") || e.contains("does not load")),
        "{e}"
    );
}

#[test]
fn a_model_without_the_contract_or_with_the_wrong_input_is_refused() {
    // A tiny valid ONNX graph (Identity on a [1, 5] input) without graspcaps metadata.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("identity.onnx");
    std::fs::write(&path, include_bytes!("data/model/identity.onnx")).unwrap();
    let e = Model::load(&path).err().unwrap().to_string();
    assert!(e.contains("not a graspcaps model"), "{e}");
    // The same graph with the metadata but the wrong input shape.
    let path = dir.path().join("identity-tagged.onnx");
    std::fs::write(&path, include_bytes!("data/model/identity-tagged.onnx")).unwrap();
    let e = Model::load(&path).err().unwrap().to_string();
    assert!(
        e.contains("does not accept points [1, 1024, 3]") || e.contains("outputs"),
        "{e}"
    );
    // A contract other than the pipeline's: the error names the file and what differs.
    let path = dir.path().join("identity-random-order.onnx");
    std::fs::write(
        &path,
        include_bytes!("data/model/identity-random-order.onnx"),
    )
    .unwrap();
    let e = Model::load(&path).err().unwrap().to_string();
    assert!(
        e.contains("identity-random-order.onnx")
            && e.contains("graspcaps.point_order is \"random\"")
            && e.contains("morton-10bit-xyz"),
        "{e}"
    );
}

#[test]
fn the_geometry_input_needs_its_contract_and_its_values() {
    // The shipped GraspCaps takes the segment geometry; the baseline does not.
    let path = root().join("models/graspcaps.onnx");
    let m = Model::load(&path).unwrap();
    assert!(m.geometry);
    assert!(
        !Model::load(&root().join("models/baseline.onnx"))
            .unwrap()
            .geometry
    );
    // Run without it: the error names the file and what is missing.
    let clouds = read_clouds(&root().join("tests/data/model/graspcaps-parity.safetensors"));
    let e = m.run(&clouds[..1]).err().unwrap().to_string();
    assert!(
        e.contains("graspcaps.onnx") && e.contains("segment geometry"),
        "{e}"
    );
    let e = m
        .run_with(&clouds[..2], Some(&[[0.0; 6]]))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("2 clouds but 1 geometries"), "{e}");
    // The same graph whose metadata no longer names the geometry (the key renamed in place, so
    // the protobuf stays valid): refused, naming the key.
    let mut bytes = std::fs::read(&path).unwrap();
    let key = b"graspcaps.geometry";
    let mut renamed = 0;
    for i in 0..bytes.len() - key.len() {
        if &bytes[i..i + key.len()] == key {
            bytes[i + key.len() - 1] = b'x';
            renamed += 1;
        }
    }
    assert!(renamed >= 1);
    let dir = tempfile::tempdir().unwrap();
    let untagged = dir.path().join("untagged.onnx");
    std::fs::write(&untagged, &bytes).unwrap();
    let e = Model::load(&untagged).err().unwrap().to_string();
    assert!(
        e.contains("untagged.onnx") && e.contains("graspcaps.geometry") && e.contains("missing"),
        "{e}"
    );
}

/// Each k-NN fused into one `KnnTopk` gives every output bit for bit as the plan that scores
/// every pair into a matrix and selects from it (the parity fixture's clouds and jittered copies
/// of them, so many rows have near ties), and the plan's multiply-add count is the same.
#[test]
fn fused_knn_gives_the_unfused_outputs_bit_for_bit() {
    use rand::{Rng, SeedableRng};
    for (model, fixture) in [
        ("graspcaps.onnx", "graspcaps-parity.safetensors"),
        ("baseline.onnx", "baseline-parity.safetensors"),
    ] {
        let path = root().join("models").join(model);
        let fused = Model::load(&path).unwrap();
        let unfused = Model::load_with(
            &path,
            Options {
                unfused_knn: true,
                ..Options::default()
            },
        )
        .unwrap();
        let mut clouds = read_clouds(&root().join("tests/data/model").join(fixture));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for i in 0..5 {
            let s: f32 = [1e-4, 1e-3, 1e-2, 3e-2, 5e-2][i];
            let base = clouds[i % 3].clone();
            clouds.push(
                base.iter()
                    .map(|p| p.map(|v| v + s * (rng.random::<f32>() - 0.5)))
                    .collect(),
            );
        }
        let geometry: Option<Vec<Geometry>> = fused.geometry.then(|| {
            (0..clouds.len())
                .map(|i| [0.1, 0.0, 0.1, 0.03, 0.02, -2.5 - 0.1 * i as f32])
                .collect()
        });
        let a = fused.run_with(&clouds, geometry.as_deref()).unwrap();
        let b = unfused.run_with(&clouds, geometry.as_deref()).unwrap();
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "{model}");
        assert_eq!(fused.fmas(8).unwrap(), unfused.fmas(8).unwrap(), "{model}");
        let ops = |m: &Model| -> Vec<String> {
            m.profile(&clouds[..1], geometry.as_ref().map(|g| &g[..1]), 0)
                .unwrap()
                .into_iter()
                .map(|n| n.op)
                .collect()
        };
        let (with, without) = (ops(&fused), ops(&unfused));
        assert_eq!(without.iter().filter(|o| *o == "KnnTopk").count(), 0);
        if graspcaps::model::fast::fuses_here() {
            assert_eq!(
                with.iter().filter(|o| *o == "KnnTopk").count(),
                4,
                "{model}: {with:?}"
            );
            assert_eq!(
                with.iter().filter(|o| *o == "SelectTopk").count(),
                0,
                "{model}"
            );
        }
    }
}
