//! Snapshots of every review screen with ratatui's TestBackend on the sample trials, and the
//! labelling flow through the App (journal written, statistics updated, undo and redo).

use std::path::PathBuf;

use graspcaps::{
    labels::journal::{self, Verdict},
    log::{ReadOptions, TrialLog},
    replay::AttemptReplay,
    review::{
        app::{Action, App, Screen},
        ui,
    },
};
use ratatui::{Terminal, backend::TestBackend};

/// Copies of the sample trials in a temporary folder (labels are written next to the logs).
fn app() -> (App, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let mut logs = Vec::new();
    for name in ["isolated.mcap", "pile.mcap"] {
        let to = dir.path().join(name);
        std::fs::copy(
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("trials")
                .join(name),
            &to,
        )
        .unwrap();
        logs.push(TrialLog::open(&to, &ReadOptions::default()).unwrap());
    }
    let mut app = App::new(logs);
    app.messages.clear();
    (app, dir)
}

/// A fixed prediction, so snapshots do not depend on the shipped model's weights.
fn fake_predictions(app: &mut App) {
    let classes = graspcaps::classes::CLASSES;
    for (i, r) in app.rows.clone().into_iter().enumerate() {
        let class = classes[i % classes.len()].to_string();
        let points: Vec<[f32; 3]> = (0..200)
            .map(|k| {
                [
                    0.5 + 0.0002 * k as f32,
                    0.01 * ((k % 10) as f32 - 5.0) / 5.0,
                    0.01 * (k / 20) as f32,
                ]
            })
            .collect();
        let fitness: Vec<f32> = (0..200).map(|k| k as f32 / 200.0).collect();
        // The scene the segment was cut from: the segment, a neighbour 1-2 cm beside it (in
        // view, grey) and an object 30 cm away (out of view).
        let scene: Vec<[f32; 3]> = points
            .iter()
            .copied()
            .chain((0..100).map(|k| [0.555 + 0.0001 * k as f32, 0.0, 0.0005 * k as f32]))
            .chain((0..50).map(|k| [0.8, 0.001 * k as f32, 0.02]))
            .collect();
        app.predicted(
            r.log,
            r.attempt,
            AttemptReplay {
                attempt: app.attempt(r).attempt,
                predicted_class: Some(class.clone()),
                votes: classes
                    .iter()
                    .map(|c| (c.to_string(), if *c == class { 7 } else { 0 }))
                    .chain([])
                    .collect(),
                grasp: Some(graspcaps::grasp::ChosenGrasp {
                    position: [0.51, 0.0, 0.05],
                    orientation_xyzw: [1.0, 0.0, 0.0, 0.0],
                    position_camera: [0.0, 0.1, 0.7],
                    width: 0.05,
                    quality: 0.8,
                    frame: "base_link".into(),
                    fallback_rank: 0,
                    predicted_hold: true,
                    judged_score: 0.5,
                }),
                problem: None,
                ms: 100.0,
                points,
                fitness,
                segment_points: 200,
                scene_points: scene.len(),
                segments: 3,
                scene,
                ..Default::default()
            },
        );
    }
    app.progress.total = app.rows.len();
}

fn render(app: &mut App, w: u16, h: u16) -> String {
    if app.screen == Screen::Attempt {
        app.load_depth();
    }
    let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
    t.draw(|f| {
        ui::draw(f, app);
    })
    .unwrap();
    format!("{}", t.backend())
}

#[test]
fn screens() {
    let (mut app, dir) = app();
    fake_predictions(&mut app);
    insta::assert_snapshot!("list", render(&mut app, 120, 30));
    app.apply(Action::Next);
    app.apply(Action::Open);
    let attempt = render(&mut app, 120, 36);
    assert!(
        attempt.contains("segment 200 of 350 points, 3 segments (rest grey)"),
        "{attempt}"
    );
    insta::assert_snapshot!("attempt", attempt);
    app.apply(Action::Mark(Verdict::Success));
    app.apply(Action::Show(Screen::Stats));
    insta::assert_snapshot!("stats", render(&mut app, 120, 30));
    app.apply(Action::ToggleHelp);
    insta::assert_snapshot!("help", render(&mut app, 100, 30));
    app.apply(Action::ToggleHelp);
    // The smallest supported terminal still draws every screen.
    for s in [Screen::List, Screen::Attempt, Screen::Stats] {
        app.apply(Action::Show(s));
        let text = render(&mut app, 80, 24);
        assert!(text.contains("graspcaps review"));
    }
    app.apply(Action::Show(Screen::List));
    insta::assert_snapshot!("list_80x24", render(&mut app, 80, 24));
    drop(dir);
}

#[test]
fn labelling_is_journaled_counted_and_undoable() {
    let (mut app, dir) = app();
    let before = app.summary();
    let first = app.current().unwrap();
    let recorded = app.attempt(first).outcome;
    // Label the first attempt the opposite of what was recorded: the statistics follow the label.
    let v = if recorded == Some(graspcaps::log::Outcome::Success) {
        Verdict::Failure
    } else {
        Verdict::Success
    };
    app.apply(Action::Mark(v));
    let after = app.summary();
    assert_eq!(after.outcomes_by_source.get("operator"), Some(&1));
    assert_ne!(before.overall.successes, after.overall.successes);
    // Class correction and a note.
    app.apply(Action::StartClass);
    app.apply(Action::InputChar('7'));
    app.apply(Action::StartNote);
    for c in "slipped".chars() {
        app.apply(Action::InputChar(c));
    }
    app.apply(Action::InputConfirm);
    let label = app.label(first);
    assert_eq!(label.true_class.as_deref(), Some("mug"));
    assert_eq!(label.note.as_deref(), Some("slipped"));
    // Journal on disk has all three changes, in order.
    let log = &app.logs[first.log].log;
    let loaded = journal::load(log.path(), &log.fingerprint).unwrap();
    assert_eq!(loaded.entries, 3);
    assert_eq!(loaded.labels[&1], label);
    // Undo twice: back to the bare verdict; redo once: the class again.
    app.apply(Action::Undo);
    app.apply(Action::Undo);
    assert_eq!(app.label(first).true_class, None);
    assert_eq!(app.label(first).verdict, Some(v));
    app.apply(Action::Redo);
    assert_eq!(app.label(first).true_class.as_deref(), Some("mug"));
    // Filters: unlabelled hides the labelled row; next-unlabelled skips it.
    app.apply(Action::CycleOutcomeFilter);
    assert_eq!(app.visible.len(), app.rows.len() - 1);
    app.apply(Action::CycleOutcomeFilter);
    app.apply(Action::CycleOutcomeFilter);
    app.apply(Action::CycleOutcomeFilter);
    assert_eq!(app.visible.len(), app.rows.len());
    // A second review of the same logs opens read-only and refuses to label.
    let logs: Vec<TrialLog> = app
        .logs
        .iter()
        .map(|s| TrialLog::open(s.log.path(), &ReadOptions::default()).unwrap())
        .collect();
    let mut second = App::new(logs);
    assert!(
        second.logs[0]
            .read_only
            .as_deref()
            .unwrap()
            .contains("read-only")
    );
    second.apply(Action::Mark(Verdict::Skip));
    assert_eq!(
        second
            .label(second.current().unwrap())
            .true_class
            .as_deref(),
        Some("mug")
    );
    assert_ne!(
        second.label(second.current().unwrap()).verdict,
        Some(Verdict::Skip)
    );
    drop(app);
    drop(second);
    drop(dir);
}

/// A journal that cannot be written (a full disk: the journal is /dev/full) or read (a folder
/// in its place) refuses the label, names the path, and every screen says labels are not being
/// saved until a write succeeds.
#[test]
fn labels_that_cannot_be_saved_are_shown_as_not_saved() {
    let dir = tempfile::tempdir().unwrap();
    let trials = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("trials");
    let isolated = dir.path().join("isolated.mcap");
    std::fs::copy(trials.join("isolated.mcap"), &isolated).unwrap();
    let folder = dir.path().join("folder.mcap");
    std::fs::copy(trials.join("pile.mcap"), &folder).unwrap();
    std::fs::create_dir(journal::journal_path(&folder)).unwrap();
    // A device in the journal's place is refused too, not read without end.
    let device = dir.path().join("device.mcap");
    std::fs::copy(trials.join("pile.mcap"), &device).unwrap();
    std::os::unix::fs::symlink("/dev/zero", journal::journal_path(&device)).unwrap();
    let logs = [&isolated, &folder, &device]
        .iter()
        .map(|p| TrialLog::open(p, &ReadOptions::default()).unwrap())
        .collect();
    let mut app = App::new(logs);
    assert!(app.logs[0].saving());
    assert!(!app.logs[1].saving() && !app.logs[2].saving());
    for name in ["folder.mcap.labels.jsonl", "device.mcap.labels.jsonl"] {
        assert!(
            app.messages.iter().any(|m| m.contains(name)),
            "{name}: {:?}",
            app.messages
        );
    }
    // The disk fills up: the first log's journal now appends to /dev/full.
    let full = dir.path().join("full.mcap");
    std::os::unix::fs::symlink("/dev/full", journal::journal_path(&full)).unwrap();
    let fingerprint = app.logs[0].log.fingerprint.clone();
    match journal::Writer::open(&full, &fingerprint, &mut Vec::new()).unwrap() {
        journal::Opened::Writable(w) => app.logs[0].writer = Some(w),
        journal::Opened::ReadOnly(h) => panic!("locked by {h}"),
    }
    let first = app.current().unwrap();
    assert_eq!(first.log, 0);
    app.apply(Action::Mark(Verdict::Success));
    assert_eq!(app.label(first).verdict, None, "applied although not saved");
    assert!(!app.logs[0].saving());
    let last = app.messages.last().unwrap();
    assert!(
        last.contains("full.mcap.labels.jsonl") && last.contains("not saved"),
        "{last}"
    );
    let screen = render(&mut app, 160, 30);
    assert!(
        screen.contains("LABELS NOT SAVED (3 of 3 logs)"),
        "{screen}"
    );
    // A label on a read-only log is refused too; both count for the exit status.
    let last = app.visible.len() - 1;
    app.apply(Action::Select(last));
    assert_eq!(app.current().unwrap().log, 2);
    app.apply(Action::Mark(Verdict::Failure));
    assert_eq!(app.unsaved.len(), 2, "{:?}", app.unsaved);
    assert!(app.unsaved[1].contains("device.mcap"), "{:?}", app.unsaved);
}

/// An archive's logs join the list while the operator works: the loader opens them in the
/// background (one broken among them), they are added in order, the selection stays on its
/// attempt, and the header shows how many are still being opened until all are.
#[test]
fn logs_opened_in_the_background_join_the_list_and_keep_the_selection() {
    use graspcaps::review::loader;
    let dir = tempfile::tempdir().unwrap();
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("trials");
    let mut paths = Vec::new();
    for (i, name) in ["isolated.mcap", "pile.mcap", "isolated.mcap"]
        .iter()
        .enumerate()
    {
        let to = dir.path().join(format!("{i}-{name}"));
        std::fs::copy(src.join(name), &to).unwrap();
        paths.push(to);
    }
    let broken = dir.path().join("3-broken.mcap");
    std::fs::write(&broken, b"not an mcap file").unwrap();
    paths.insert(1, broken);
    let first = TrialLog::open(&paths[0], &ReadOptions::default()).unwrap();
    let per_log: Vec<usize> = [&paths[0], &paths[2], &paths[3]]
        .iter()
        .map(|p| {
            TrialLog::open(p, &ReadOptions::default())
                .unwrap()
                .attempts
                .len()
        })
        .collect();

    let mut app = App::new(vec![first]);
    app.messages.clear();
    app.loading.total = 3;
    app.apply(Action::Next);
    app.apply(Action::Next);
    let selected = app.current().unwrap();
    let mut terminal = Terminal::new(TestBackend::new(150, 20)).unwrap();
    let mut header = |app: &App| -> String {
        terminal
            .draw(|f| {
                ui::draw(f, app);
            })
            .unwrap();
        (0..150)
            .map(|x| terminal.backend().buffer()[(x, 0)].symbol().to_string())
            .collect()
    };
    let first_header = header(&app);
    assert!(first_header.contains("opening logs 0/3"), "{first_header}");

    let l = loader::spawn(paths[1..].to_vec(), ReadOptions::default());
    let mut failed = Vec::new();
    while !app.loading.finished() {
        let (_, errors) = app.add_loaded(l.ready());
        failed.extend(errors);
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert_eq!(failed.len(), 1);
    assert!(failed[0].contains("3-broken.mcap"), "{}", failed[0]);
    assert_eq!(app.logs.len(), 3);
    assert_eq!(app.rows.len(), per_log.iter().sum::<usize>());
    let order: Vec<String> = app
        .logs
        .iter()
        .map(|l| {
            l.log
                .path()
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    assert_eq!(order, ["0-isolated.mcap", "1-pile.mcap", "2-isolated.mcap"]);
    assert_eq!(app.current(), Some(selected));
    let header = header(&app);
    assert!(!header.contains("opening logs"), "{header}");
    assert!(
        header.contains(&format!("{} attempts", app.rows.len())),
        "{header}"
    );
}

/// A prediction's object cloud is kept for display only: at most `DISPLAY_POINTS` of it, spread
/// over the whole cloud, each with its own fitness.
#[test]
fn predicted_clouds_are_thinned_for_display() {
    use graspcaps::review::app::DISPLAY_POINTS;
    let (mut app, _dir) = app();
    let r = app.current().unwrap();
    let n = 3000;
    let points: Vec<[f32; 3]> = (0..n).map(|k| [k as f32, 0.0, 0.0]).collect();
    let fitness: Vec<f32> = (0..n).map(|k| k as f32).collect();
    app.predicted(
        r.log,
        r.attempt,
        AttemptReplay {
            attempt: 1,
            predicted_class: Some("box".into()),
            votes: vec![],
            grasp: None,
            problem: None,
            ms: 1.0,
            scene: points.clone(),
            points,
            fitness,
            ..Default::default()
        },
    );
    let p = app.prediction(r).unwrap();
    assert_eq!(p.points.len(), DISPLAY_POINTS);
    assert!(p.scene.len() <= graspcaps::review::app::DISPLAY_SCENE_POINTS);
    assert!(p.points.iter().zip(&p.fitness).all(|(q, f)| q[0] == *f));
    assert_eq!(p.points[0][0], 0.0);
    assert!(p.points[DISPLAY_POINTS - 1][0] > (n - 10) as f32);
}

#[test]
fn the_scene_around_the_classified_segment_is_drawn_in_grey() {
    use ratatui::style::Color;
    let (mut app, _dir) = app();
    fake_predictions(&mut app);
    app.apply(Action::Next);
    app.apply(Action::Open);
    app.load_depth();
    let grey_cells = |app: &mut App| {
        let mut t = Terminal::new(TestBackend::new(120, 36)).unwrap();
        t.draw(|f| {
            ui::draw(f, app);
        })
        .unwrap();
        let buf = t.backend().buffer().clone();
        buf.content()
            .iter()
            .filter(|c| c.fg == Color::DarkGray && c.symbol() != " ")
            .count()
    };
    let with_scene = grey_cells(&mut app);
    // The same prediction without its scene: no grey points.
    let r = app.current().unwrap();
    let mut p = app.prediction(r).unwrap().clone();
    p.scene.clear();
    app.predicted(r.log, r.attempt, p);
    let without = grey_cells(&mut app);
    assert!(
        with_scene > without,
        "{with_scene} grey cells with the scene, {without} without"
    );
}

#[test]
fn the_attempt_view_marks_the_segment_the_robot_and_the_workspace() {
    use graspcaps::log::rig::topics::Workspace;
    use ratatui::style::Color;
    let (mut app, _dir) = app();
    fake_predictions(&mut app);
    app.apply(Action::Next);
    app.apply(Action::Open);
    app.load_depth();
    // Half-cells of the depth frame (the left half of the screen) in each colour.
    let coloured = |app: &mut App| {
        let mut t = Terminal::new(TestBackend::new(120, 36)).unwrap();
        t.draw(|f| {
            ui::draw(f, app);
        })
        .unwrap();
        let buf = t.backend().buffer().clone();
        let count = |colour: Color| {
            (2..20u16)
                .flat_map(|y| (1..59u16).map(move |x| (x, y)))
                .map(|(x, y)| {
                    let c = &buf[(x, y)];
                    (c.fg == colour) as usize + (c.bg == colour) as usize
                })
                .sum::<usize>()
        };
        let text = format!("{}", t.backend());
        (
            count(Color::White),
            count(Color::Magenta),
            count(Color::Yellow),
            text,
        )
    };
    let r = app.current().unwrap();
    let mut p = app.prediction(r).unwrap().clone();
    p.robot.clear();
    p.workspace = None;
    app.predicted(r.log, r.attempt, p.clone());
    let (segment, robot, workspace, text) = coloured(&mut app);
    assert!(segment > 0, "the segment is marked");
    assert_eq!((robot, workspace), (0, 0));
    assert!(
        !text.contains("robot:") && !text.contains("workspace"),
        "{text}"
    );
    p.robot = (0..100)
        .map(|k| [0.3 + 0.002 * k as f32, 0.1, 0.05])
        .collect();
    p.workspace = Some(Workspace {
        min: [0.3, -0.2, 0.0],
        max: [0.7, 0.2, 0.3],
    });
    app.predicted(r.log, r.attempt, p);
    let (_, robot, workspace, text) = coloured(&mut app);
    assert!(
        robot > 0 && workspace > 0,
        "robot {robot}, workspace {workspace}"
    );
    assert!(
        text.contains("robot: 100 points taken out (magenta)"),
        "{text}"
    );
    assert!(text.contains("workspace (yellow) x 0.30..0.70"), "{text}");
}

#[test]
fn two_models_predictions_are_kept_apart_and_m_switches_between_them() {
    let (mut app, dir) = app();
    let r = app.rows[0];
    let replay = |class: &str| AttemptReplay {
        attempt: app.attempt(r).attempt,
        predicted_class: Some(class.to_string()),
        ..Default::default()
    };
    let (first, second) = (replay("mug"), replay("bowl"));
    app.model_loaded(0, "models/graspcaps.onnx (graspcaps cpu)".into());
    app.model_loaded(1, "tuned/graspcaps.onnx (graspcaps cpu)".into());
    app.predicted_by(0, r.log, r.attempt, first);
    app.predicted_by(1, r.log, r.attempt, second);
    let class = |app: &App| app.prediction(r).and_then(|p| p.predicted_class.clone());
    assert_eq!(class(&app).as_deref(), Some("mug"));
    let header = |app: &mut App| render(app, 160, 10).lines().next().unwrap().to_string();
    assert!(header(&mut app).contains("model 1/2: models/graspcaps.onnx"));
    // m shows the second model's prediction of the same attempt, labels and selection kept.
    app.apply(Action::Mark(Verdict::Failure));
    let key = |c| {
        graspcaps::review::keys::action(
            &app,
            &ratatui::crossterm::event::Event::Key(ratatui::crossterm::event::KeyEvent::new(
                ratatui::crossterm::event::KeyCode::Char(c),
                ratatui::crossterm::event::KeyModifiers::NONE,
            )),
            0,
            0,
        )
    };
    let m = key('m').expect("m is bound");
    app.apply(m);
    assert_eq!(class(&app).as_deref(), Some("bowl"));
    assert_eq!(app.models.shown, 1);
    assert!(header(&mut app).contains("model 2/2: tuned/graspcaps.onnx"));
    assert_eq!(app.current(), Some(r));
    assert_eq!(app.label(r).verdict, Some(Verdict::Failure));
    // A prediction arriving for the hidden model waits for it; m again goes back.
    let r2 = app.rows[1];
    app.predicted_by(
        0,
        r2.log,
        r2.attempt,
        AttemptReplay {
            predicted_class: Some("box".into()),
            ..Default::default()
        },
    );
    assert!(app.prediction(r2).is_none());
    app.apply(Action::NextModel);
    assert_eq!(class(&app).as_deref(), Some("mug"));
    assert_eq!(
        app.prediction(r2)
            .and_then(|p| p.predicted_class.clone())
            .as_deref(),
        Some("box")
    );
    // One model: m does nothing, and the header names no model.
    let (mut one, dir2) = app_with_one_model();
    one.apply(Action::NextModel);
    assert_eq!(one.models.shown, 0);
    assert!(!header(&mut one).contains("model 1/"));
    drop((dir, dir2));
}

fn app_with_one_model() -> (App, tempfile::TempDir) {
    let (mut app, dir) = app();
    app.model_loaded(0, "models/graspcaps.onnx (graspcaps cpu)".into());
    (app, dir)
}
