//! The real-frame benchmark on three of its frames (`tests/data/real-frames/`): a glossy white
//! bowl alone at 640x480, whose near rim gives no depth; three painted bottles lying on a table
//! at 1280x720, two of them touching; and a tote at 640x480 from an SR300, whose walls must not
//! be the target, with and without its topic map; and, by perception alone, two objects that
//! came apart in pieces (a geode's hollow, a flashlight's head) and one barely above the table's
//! cut (scissors lying flat). The whole benchmark is
//! `graspcaps evaluate --real tests/data/real-frames` (and `cargo bench --bench real_frames`);
//! its figures are in `docs/perception.md`.

use std::path::{Path, PathBuf};

use graspcaps::{
    grasp::Settings,
    log::{ReadOptions, TrialLog},
    model::Model,
    real_frames, replay,
};

use crate::common::{bin, json, root};

const FRAMES: [&str; 2] = ["6dof-graspnet-white_mug", "cleargrasp-000000153"];

fn data() -> PathBuf {
    root().join("tests/data/real-frames")
}

/// A folder with `frames`' logs and masks.
fn folder(frames: &[&str]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for f in frames {
        for ext in ["mcap", "mask.png"] {
            std::fs::copy(
                data().join(format!("{f}.{ext}")),
                dir.path().join(format!("{f}.{ext}")),
            )
            .unwrap();
        }
    }
    dir
}

fn evaluate(dir: &Path) -> Result<real_frames::RealEvaluation, real_frames::RealError> {
    let model = Model::load(&root().join("models/graspcaps.onnx")).unwrap();
    real_frames::evaluate(
        dir,
        &[&model],
        &["graspcaps".into()],
        &Settings::default(),
        1,
        &|| {},
    )
}

#[test]
fn real_frames_are_cut_whole_named_and_targeted() {
    let dir = folder(&FRAMES);
    let e = evaluate(dir.path()).unwrap();
    assert_eq!(e.frames, 2);
    assert_eq!(e.objects.len(), 4);
    // The bowl stays one object across its rim's hole, and is named a bowl.
    let bowl = &e.objects[0];
    assert_eq!(
        (bowl.frame.as_str(), bowl.class.as_str()),
        (FRAMES[0], "bowl")
    );
    assert!(bowl.segment.whole, "{:?}", bowl.segment);
    assert_eq!(bowl.models[0].predicted.as_deref(), Some("bowl"));
    // The bottles: each segment against its own mask; the one lying apart is whole.
    let apart = e
        .objects
        .iter()
        .find(|o| o.name == "square bottle, lying apart")
        .unwrap();
    assert!(apart.segment.whole, "{:?}", apart.segment);
    for o in &e.objects {
        assert!(o.segment.recall > 0.8, "{}: {:?}", o.name, o.segment);
        assert!(
            o.models[0].ms > 0.0 && o.models[0].problem.is_none(),
            "{o:?}"
        );
    }
    // Without a grasp event, replay's own target is one of the marked objects in each frame.
    assert_eq!(e.targets.len(), 2);
    for t in &e.targets {
        assert!(t.models[0].ok, "{}: {:?}", t.frame, t.models[0]);
    }
    // The figures count what the table lists.
    let s = &e.summary[0];
    assert_eq!(s.isolated_named.attempts, 1);
    assert_eq!(s.clutter_named.attempts, 3);
    // A right name counts as the object's own only on a segment mostly in its mask.
    let clutter = || e.objects.iter().filter(|o| o.frame == FRAMES[1]);
    let right = |o: &&real_frames::ObjectScore| o.models[0].right;
    assert_eq!(
        s.clutter_named.successes as usize,
        clutter().filter(right).count()
    );
    assert_eq!(
        s.clutter_named_own.successes as usize,
        clutter()
            .filter(right)
            .filter(|o| o.segment.precision >= real_frames::OWN_SEGMENT)
            .count()
    );
    assert_eq!(s.targets_on_objects.successes, 2);
    assert_eq!(e.isolated_whole.successes, 1);
    let sizes: Vec<(u32, u32)> = s.timing.iter().map(|t| (t.width, t.height)).collect();
    assert_eq!(sizes, [(640, 480), (1280, 720)]);
    let text = e.text();
    assert!(
        text.contains("white bowl") && text.contains("time per attempt 1280x720"),
        "{text}"
    );
}

/// The segment replay classifies for attempt `attempt` of `frame` (its grasp event marks the
/// object), scored against the frame's mask: perception alone, no network.
fn segment_of(frame: &str, attempt: u32) -> real_frames::Coverage {
    first_candidate(frame, attempt, true)
}

/// The first candidate target of attempt `attempt` of `frame` (with its grasp event, or as a log
/// without one would give it), scored against the mask of the attempt's object.
fn first_candidate(frame: &str, attempt: u32, with_event: bool) -> real_frames::Coverage {
    let path = data().join(format!("{frame}.mcap"));
    let options = ReadOptions {
        topics: real_frames::topics_beside(&path).unwrap(),
        ..ReadOptions::default()
    };
    let log = TrialLog::open(&path, &options).unwrap();
    let a = log.attempts.iter().find(|a| a.attempt == attempt).unwrap();
    let depth = log.depth_image(a).unwrap();
    let settings = replay::for_attempt(&Settings::default(), a);
    let t = replay::target(
        &depth,
        a.intrinsics.as_ref().unwrap(),
        &a.camera_pose.unwrap(),
        a.executed_grasp.as_ref().filter(|_| with_event),
        &replay::cell(&log, a),
        &settings,
        1,
    )
    .unwrap();
    let mask = real_frames::read_mask(&data().join(format!("{frame}.mask.png"))).unwrap();
    real_frames::coverage(
        &t.candidate_pixels[0],
        &mask,
        attempt as u8,
        t.stride,
        |u, v| depth.has_reading(u, v),
    )
}

#[test]
fn pieces_of_one_object_are_joined_across_a_hollow_and_a_step() {
    // A geode whose crystal hollow the surfaces cut off inside it: the hollow lies within the
    // rest, so it is joined (`SurfaceSettings::enclosed`); before, the grasp event's nearest
    // segment was the hollow alone, 18% of the geode.
    let geode = segment_of("cleargrasp-000000123", 7);
    assert!(geode.whole, "{geode:?}");
    // A flashlight lying in a tote, cut at the step between its head and body: two elongated
    // pieces, one continuing the other (`SurfaceSettings::continue_deg`); before, 66% of it.
    let flashlight = segment_of("arc-parallel-jaw-1", 1);
    assert!(flashlight.whole, "{flashlight:?}");
}

#[test]
fn a_grasp_event_takes_the_piece_seen_at_its_pixel_and_reaches_beyond_the_workspace() {
    // A wire whisk in the tote, its grasp event 12 mm from a stray piece of its wires and 15 mm
    // from the piece the camera sees around its pixel (`replay::grasped_segment`); before, the
    // stray piece: 9% of the whisk.
    let whisk = segment_of("arc-parallel-jaw-1", 3);
    assert!(whisk.precision > 0.8 && whisk.recall > 0.4, "{whisk:?}");
    // A wine glass whose grasp event lies beyond the workspace's far edge: the segment nearest
    // it, though that is outside the workspace too; before, a segment with none of it.
    let glass = segment_of("arc-parallel-jaw-1", 4);
    assert!(glass.precision > 0.5, "{glass:?}");
}

#[test]
fn a_thin_object_lying_flat_is_kept_whole_above_the_cut() {
    // Scissors lying flat on the tote's floor, 5-10 mm high where the SR300's three-sigma cut is
    // 8 mm: only the points between the low cut and the cut, grown from the few above it
    // (`perception::thin`), make them whole; before, 21% of them.
    let scissors = segment_of("arc-parallel-jaw-1", 2);
    assert!(scissors.whole, "{scissors:?}");
}

#[test]
fn the_command_scores_a_folder_and_says_what_is_wrong_with_one() {
    let dir = folder(&FRAMES[..1]);
    let json = json(
        bin()
            .args(["evaluate", "--real"])
            .arg(dir.path())
            .args(["--model", "models/graspcaps.onnx", "--json"])
            .current_dir(root()),
    );
    assert_eq!(json["objects"][0]["class"], "bowl");
    assert_eq!(json["summary"][0]["model"], "graspcaps");
    let fail = |dir: &Path| {
        let out = bin()
            .args(["evaluate", "--real"])
            .arg(dir)
            .args(["--model", "models/graspcaps.onnx"])
            .current_dir(root())
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    // A mask cut off mid-write names the file.
    let mask = dir.path().join(format!("{}.mask.png", FRAMES[0]));
    let bytes = std::fs::read(&mask).unwrap();
    std::fs::write(&mask, &bytes[..bytes.len() / 2]).unwrap();
    let e = fail(dir.path());
    assert!(
        e.contains("mask.png") && e.contains("cut off or damaged"),
        "{e}"
    );
    // A missing mask, and a folder without logs.
    std::fs::remove_file(&mask).unwrap();
    let e = fail(dir.path());
    assert!(e.contains("mask.png"), "{e}");
    let empty = tempfile::tempdir().unwrap();
    let e = fail(empty.path());
    assert!(e.contains("no .mcap logs"), "{e}");
}

#[test]
fn a_mask_of_another_size_or_kind_is_refused() {
    let dir = folder(&FRAMES[..1]);
    let mask = dir.path().join(format!("{}.mask.png", FRAMES[0]));
    let write = |w: u32, h: u32, colour: png::ColorType| {
        let f = std::fs::File::create(&mask).unwrap();
        let mut enc = png::Encoder::new(f, w, h);
        enc.set_color(colour);
        enc.set_depth(png::BitDepth::Eight);
        let n = (w * h) as usize * if colour == png::ColorType::Rgb { 3 } else { 1 };
        enc.write_header()
            .unwrap()
            .write_image_data(&vec![0; n])
            .unwrap();
    };
    write(320, 240, png::ColorType::Grayscale);
    let e = evaluate(dir.path()).unwrap_err().to_string();
    assert!(
        e.contains("the mask is 320x240 but attempt 1's depth frame is 640x480"),
        "{e}"
    );
    write(640, 480, png::ColorType::Rgb);
    let e = evaluate(dir.path()).unwrap_err().to_string();
    assert!(e.contains("8-bit greyscale"), "{e}");
}

#[test]
fn a_slab_the_robot_went_for_is_its_target_and_a_frame_ends_where_its_readings_do() {
    // Held-out frames (PCL's, added after the rules were chosen). A closed laptop standing on
    // its edge is flat and upright, as a bin's wall is: no target of replay's own, but when the
    // robot's grasp went for it, the segment the grasp reached; before, the box beside it.
    let laptop = segment_of("pcl-laptop-box", 2);
    assert!(laptop.whole, "{laptop:?}");
    // A Kinect's registered depth has no reading in a band 31 pixels wide at the frame's right
    // edge: a bin cut by that band is at the frame's border, so without a grasp event the
    // candidates start with the box, not with the bin (3417 points against the box's 3413).
    let first = first_candidate("pcl-laptop-box", 1, false);
    assert!(first.whole, "{first:?}");
}

#[test]
fn a_bins_walls_are_no_target_and_a_topic_map_beside_a_log_is_read() {
    // A tote seen by an SR300: its walls stand inside the table's extent, and are no target
    // (flat and upright, `cell::wall`) even without a workspace ...
    let frame = "arc-parallel-jaw-0";
    let dir = folder(&[frame]);
    let e = evaluate(dir.path()).unwrap();
    assert!(e.targets[0].models[0].ok, "{:?}", e.targets[0].models[0]);
    // ... and the rig's map, which gives the tote's inside as the workspace, is read with the log.
    let map = dir.path().join(format!("{frame}.topics.toml"));
    std::fs::copy(data().join(format!("{frame}.topics.toml")), &map).unwrap();
    let e = evaluate(dir.path()).unwrap();
    assert_eq!(e.targets.len(), 1);
    assert!(e.targets[0].models[0].ok, "{:?}", e.targets[0].models[0]);
    // An inverted workspace is an error naming the map, not a silent default.
    std::fs::write(
        &map,
        "[workspace]\nmin = [0.7, 0.1, 0.3]\nmax = [0.2, -0.1, 0.0]\n",
    )
    .unwrap();
    let err = evaluate(dir.path()).unwrap_err().to_string();
    assert!(err.contains(&format!("{frame}.topics.toml")), "{err}");
}
