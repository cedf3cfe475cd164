//! One full frame of the review UI's attempt view (depth frame, both cloud projections with the
//! gripper outline, the gripper trace and the numbers) rendered into a 160x48 buffer. Goal: under
//! 10 ms. (The review keeps at most `DISPLAY_POINTS`, 512, of a prediction's cloud.)

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use graspcaps::{
    log::{ReadOptions, TrialLog},
    replay::AttemptReplay,
    review::{
        app::{Action, App, Screen},
        ui,
    },
};
use ratatui::{Terminal, backend::TestBackend};

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("isolated.mcap");
    std::fs::copy(
        concat!(env!("CARGO_MANIFEST_DIR"), "/trials/isolated.mcap"),
        &log,
    )
    .unwrap();
    let mut app = App::new(vec![TrialLog::open(&log, &ReadOptions::default()).unwrap()]);
    let r = app.current().unwrap();
    let points: Vec<[f32; 3]> = (0..3000)
        .map(|k| {
            [
                0.5 + 0.00003 * k as f32,
                0.02 * ((k % 50) as f32 / 50.0 - 0.5),
                0.0001 * (k / 50) as f32,
            ]
        })
        .collect();
    let fitness: Vec<f32> = (0..3000).map(|k| (k % 97) as f32 / 97.0).collect();
    app.predicted(
        r.log,
        r.attempt,
        AttemptReplay {
            attempt: 1,
            predicted_class: Some("box".into()),
            votes: vec![("box".into(), 8)],
            grasp: Some(graspcaps::grasp::ChosenGrasp {
                position: [0.5, 0.0, 0.05],
                orientation_xyzw: [1.0, 0.0, 0.0, 0.0],
                position_camera: [0.0, 0.0, 0.7],
                width: 0.05,
                quality: 0.7,
                frame: "base_link".into(),
                fallback_rank: 0,
                predicted_hold: true,
                judged_score: 0.5,
            }),
            problem: None,
            ms: 1.0,
            points,
            fitness,
            ..Default::default()
        },
    );
    app.apply(Action::Show(Screen::Attempt));
    app.load_depth();
    let mut terminal = Terminal::new(TestBackend::new(160, 48)).unwrap();
    c.bench_function("attempt_view_frame_160x48", |b| {
        b.iter(|| {
            terminal
                .draw(|f| {
                    black_box(ui::draw(f, &app));
                })
                .unwrap();
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
