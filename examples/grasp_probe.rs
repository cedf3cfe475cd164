//! Two probes of which grasps can hold in the simulator's execution test (`docs/simulation.md`,
//! "Pinching a wall square to it"):
//!
//! - `cargo run --release --example grasp_probe -- oracle [VIEWS] [CLASS]`: per class, on VIEWS
//!   isolated views of every built-in object (2 by default), how many views have some candidate of
//!   the level set ([`candidates::Spec::default`]) that holds, and how many have one when the same
//!   candidates are also pitched by +-0.25 and +-0.5 rad.
//! - `cargo run --release --example grasp_probe -- rim [OBJECT]`: rim pinches of a built-in mug
//!   (`mug_03` by default) at five places around its rim and two depths, the closing axis radial and
//!   turned off radial by 0.05-0.4 rad: the execution test's verdict and the observed-scene judge's.

use std::collections::BTreeMap;

use graspcaps::{
    dataset,
    grasp::{
        candidates::{self, Candidate},
        gripper::{Grasp, Gripper},
    },
    sim::{execution, objects},
};
use parry3d::math::Vector;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("oracle") => {
            let views = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(2);
            oracle(views, args.get(2).map(String::as_str))
        }
        Some("rim") => rim(args.get(1).map_or("mug_03", String::as_str)),
        _ => anyhow::bail!("usage: grasp_probe oracle [VIEWS] [CLASS] | rim [OBJECT]"),
    }
}

fn oracle(views: usize, only: Option<&str>) -> anyhow::Result<()> {
    let objs = objects::builtin_catalog();
    let spec = dataset::Spec::default();
    let g = Gripper::default();
    // Per class: views, views some level candidate holds in, views some level or pitched one does.
    let mut table: BTreeMap<String, [usize; 3]> = BTreeMap::new();
    for (i, o) in objs.iter().enumerate() {
        if only.is_some_and(|c| c != o.class) {
            continue;
        }
        for k in 0..views {
            let mut rng = ChaCha8Rng::seed_from_u64(1000 + (i * 100 + k) as u64);
            let v = dataset::first_view(o, &spec.camera, &mut rng)?;
            let observed = dataset::observed(&v);
            let holds = |c: &Candidate| {
                dataset::execute_candidate(&observed, &v.scene, v.target, &v.points, c)
                    .unwrap_or(false)
            };
            let level = candidates::generate(&g, &v.points, &spec.candidates, &mut rng);
            let level_holds = level.iter().any(holds);
            let pitched_holds = level_holds
                || level.iter().any(|c| {
                    let pitches = [0.25f32, -0.25, 0.5, -0.5];
                    candidates::pitched_within_reach(
                        c.rotation,
                        pitches,
                        spec.candidates.max_upward,
                    )
                    .any(|rotation| holds(&Candidate { rotation, ..*c }))
                });
            let row = table.entry(v.class().to_string()).or_default();
            row[0] += 1;
            row[1] += level_holds as usize;
            row[2] += pitched_holds as usize;
        }
    }
    println!("class views level_holds level_or_pitched_holds");
    for (class, [n, level, pitched]) in &table {
        println!("{class} {n} {level} {pitched}");
    }
    Ok(())
}

fn rim(id: &str) -> anyhow::Result<()> {
    let objs = objects::builtin_catalog();
    let o = objs
        .iter()
        .find(|o| o.id == id)
        .ok_or_else(|| anyhow::anyhow!("no built-in object {id}"))?;
    let spec = dataset::Spec::default();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let v = dataset::first_view(o, &spec.camera, &mut rng)?;
    let observed = dataset::observed(&v);
    let placed = &v.scene.objects[v.target];
    let (lo, hi) = o.mesh.bounds();
    let g = Gripper::default();
    // The middle of the 5 mm wall, from the body's extent across y (the handle sticks out along x).
    let radius = 0.5 * (hi.y - lo.y) - 0.0025;
    println!("around_deg depth_m off_radial_rad test capacity judge judge_score");
    for around in [90.0f32, 135.0, 180.0, 225.0, 270.0] {
        let a = around.to_radians();
        for depth in [0.01f32, 0.02] {
            for off in [0.0f32, 0.05, 0.1, 0.15, 0.2, 0.4] {
                let local = Vector::new(
                    radius * a.cos(),
                    radius * a.sin(),
                    hi.z - depth + g.finger_depth / 2.0,
                );
                // Closing along the radius: gripper y = (sin yaw, -cos yaw, 0) = (cos a, sin a, 0).
                let yaw = a.cos().atan2(-a.sin()) + off;
                let rotation = (placed.pose.rotation * candidates::rotation(yaw, 0.0)).normalize();
                let position = placed.pose.transform_point(local);
                let grasp = Grasp {
                    point: position,
                    position,
                    rotation,
                    width: 0.03,
                    quality: 0.0,
                };
                let e = execution::execute(&g, &v.scene, v.target, &grasp);
                let j = observed.judge_at(grasp.pose(), grasp.width);
                println!(
                    "{around} {depth} {off} {:?} {:.2} {:?} {:.2}",
                    e.outcome, e.capacity, j.reason, j.score
                );
            }
        }
    }
    Ok(())
}
