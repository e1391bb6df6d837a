//! The puppet thread of the live pipeline (`facecap_live::pipeline::pose`), fed tracked
//! frames by hand: each posed frame's picture is drawn as soon as it comes, a lost frame
//! holds the last found pose (the very picture), N (a new neutral) makes the next found
//! frame the rest pose again, and the thread ends once the tracking side has ended and
//! its last frame is shown.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use facecap_core::frame_image::FrameImage;
use facecap_core::shape::{Coordinates, Shape3};
use facecap_live::pipeline::{Posed, PuppetStage, Shared, Tracked};
use facecap_mesh::TriMesh;
use facecap_puppet::live::{LivePuppet, Shown};
use facecap_puppet::{DeformKind, Puppet, Strings};
use facecap_render::BackendChoice;
use nalgebra::Vector3;

const W: f64 = 640.0;
const H: f64 = 480.0;

/// The sample puppet and its landmarks at rest (the strings' points), as a tracker
/// would write them for a `W x H` frame (relative x and y, y down).
fn sample() -> (Puppet, Vec<Vector3<f64>>) {
    let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/puppet"));
    let mesh = TriMesh::load_obj(dir.join("head.obj")).unwrap();
    let strings = Strings::read(dir.join("head.strings")).unwrap();
    let rest = strings.l_base(&mesh).unwrap();
    let scheme = facecap_core::scheme::Scheme::builtin(&strings.scheme).unwrap();
    let puppet = Puppet::bind(mesh, strings, Some(&scheme), DeformKind::default()).unwrap();
    (puppet, rest)
}

/// A tracked frame whose landmarks are the rest points (scaled into the frame), the
/// lower lip's moved down by `open` puppet units.
fn frame(seq: u64, rest: &[Vector3<f64>], lower: &[usize], open: f64, lost: bool) -> Tracked {
    let pts: Vec<Vector3<f64>> = rest
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let y = if lower.contains(&i) { p.y - open } else { p.y };
            Vector3::new((4.0 * p.x + 320.0) / W, (240.0 - 4.0 * y) / H, -4.0 * p.z)
        })
        .collect();
    Tracked {
        seq,
        name: format!("{seq:04}"),
        image: FrameImage::Grey(facecap_core::imageops::ImageF32::new(8, 6)),
        points: Vec::new(),
        relative: Shape3::from_points(pts, Coordinates::Relative),
        size: (W as u32, H as u32),
        lost,
        why: lost.then_some("poor-fit"),
        arrived: Instant::now(),
        track_ms: 0.0,
    }
}

/// Hands `t` to the puppet thread and waits for its posed frame.
fn pose(shared: &Shared, t: Tracked) -> Posed {
    *shared.tracked_slot.lock().unwrap() = Some(t);
    shared.tracked_signal.notify_all();
    let start = Instant::now();
    loop {
        if let Some(p) = shared.take() {
            return p;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no posed frame");
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn the_puppet_thread_poses_holds_resets_and_ends() {
    let (puppet, rest) = sample();
    let scheme = facecap_core::scheme::Scheme::builtin("facecap-sparse").unwrap();
    let lower: Vec<usize> = scheme.group("lower_lip").unwrap().to_vec();
    let lower: Vec<usize> = lower
        .into_iter()
        .filter(|i| !scheme.mouth_corners().unwrap().contains(i))
        .collect();
    let stage = PuppetStage::new(
        LivePuppet::new(puppet, None, 0),
        (160, 160),
        BackendChoice::Auto,
    );
    let shared = Arc::new(Shared::default());
    let worker = {
        let shared = shared.clone();
        std::thread::spawn(move || facecap_live::pipeline::pose(stage, &shared))
    };
    let neutral = pose(&shared, frame(0, &rest, &lower, 0.0, false));
    assert_eq!(neutral.how, Shown::Posed);
    assert!(neutral.ready >= neutral.tracked.arrived && neutral.puppet_ms > 0.0);
    let open = pose(&shared, frame(1, &rest, &lower, 1.5, false));
    let held = pose(&shared, frame(2, &rest, &lower, 0.0, true));
    assert_eq!(held.how, Shown::Held);
    let (a, b, c) = (
        neutral.puppet.unwrap(),
        open.puppet.unwrap(),
        held.puppet.unwrap(),
    );
    let changed = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
    assert!(
        changed > 100,
        "opening the mouth changed only {changed} pixels of the puppet"
    );
    assert!(c == b, "a lost frame shows the last found pose");
    // A new neutral: the open mouth is now the actor's rest face.
    shared.reset_neutral.store(true, Ordering::SeqCst);
    let again = pose(&shared, frame(3, &rest, &lower, 1.5, false));
    assert!(
        again.puppet.unwrap() == a,
        "the new neutral shows the puppet at rest"
    );
    assert!(!shared.finished());
    if let Ok(mut e) = shared.ended.lock() {
        *e = Some("the source ended".into());
    }
    shared.tracked_signal.notify_all();
    worker.join().unwrap();
    assert!(shared.finished(), "the thread says it is done");
    assert_eq!(shared.puppet_error(), None);
}
