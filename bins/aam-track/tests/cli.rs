//! Runs the real `aam-track` binary in a fresh folder on synthetic frames.

use std::process::Command;

use facecap_aam::AamModel;
use facecap_aam::settings::BuildSettings;
use facecap_aam::synthetic::{SyntheticSpec, make_training_set, write_training_folder};
use facecap_cli::testing::{Ran, ran};
use facecap_core::formats::read_shape;
use facecap_core::formats::stream::StreamReader;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_aam-track"))
}

/// Tracks `frames` with `model` into `out`, with further options.
fn track(
    model: &std::path::Path,
    frames: &std::path::Path,
    out: &std::path::Path,
    rest: &[&str],
) -> Ran {
    let mut a = vec![
        model.to_str().unwrap(),
        frames.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    a.extend_from_slice(rest);
    ran(bin().args(&a))
}

/// Mean landmark distance (pixels of the 160x120 synthetic frames) between a tracked
/// shape file and its truth.
fn frame_error(fitted: &std::path::Path, truth: &std::path::Path) -> f64 {
    let fitted = read_shape(fitted).unwrap();
    let truth = read_shape(truth).unwrap();
    fitted
        .points
        .iter()
        .zip(&truth.points)
        .map(|(a, b)| ((a.x - b.x) * 160.0).hypot((a.y - b.y) * 120.0))
        .sum::<f64>()
        / truth.len() as f64
}

/// The small synthetic model of these tests, saved in `dir`, and its spec.
fn small_model(dir: &std::path::Path) -> (AamModel, std::path::PathBuf, SyntheticSpec) {
    let spec = SyntheticSpec {
        images: 20,
        levels: 2,
        ..SyntheticSpec::default()
    };
    let set = make_training_set(&spec).unwrap();
    let model = AamModel::build(
        &set,
        &BuildSettings {
            levels: 2,
            reference_width: 60,
            // The synthetic images are grey, at their own scale.
            channels: facecap_aam::TextureChannels::Grey,
            face_width: 0.0,
            ..BuildSettings::default()
        },
        &mut |_, _, _| {},
    )
    .unwrap();
    let mp = dir.join("m.amf");
    model.save(&mp).unwrap();
    (model, mp, spec)
}

#[test]
fn tracks_frames_and_streams() {
    let d = tempfile::tempdir().unwrap();
    let (model, mp, spec) = small_model(d.path());
    // Frames: a second synthetic set (other seed) written as images + truth shapes.
    let frames = d.path().join("frames");
    let truth_files = write_training_folder(
        &SyntheticSpec {
            images: 4,
            seed: 99,
            ..spec.clone()
        },
        &frames,
        false,
    )
    .unwrap();
    let out_dir = d.path().join("out");
    let overlay = d.path().join("ov");
    let pattern = format!("{}/*.png", frames.display());
    let r = track(
        &mp,
        std::path::Path::new(&pattern),
        &out_dir,
        &[
            "--overlay",
            overlay.to_str().unwrap(),
            "--stdout",
            "--fps",
            "12.5",
            "-q",
        ],
    )
    .ok();
    let mut reader = StreamReader::new(r.stdout.as_bytes());
    let frames_out: Vec<_> = reader.by_ref().collect::<Result<_, _>>().unwrap();
    assert_eq!(frames_out.len(), 4);
    // The header says the point count; every frame the size it refers to.
    assert_eq!(reader.points(), Some(model.shape.n_points));
    assert_eq!(reader.fps(), Some(12.5));
    // Image files timed by --fps: frame k at k / 12.5 s.
    let times: Vec<Option<f64>> = frames_out.iter().map(|f| f.time).collect();
    assert_eq!(times, [Some(0.0), Some(0.08), Some(0.16), Some(0.24)]);
    assert!(frames_out.iter().all(|f| f.size == Some((160, 120))));
    let mut errors = Vec::new();
    for (k, t) in truth_files.iter().enumerate() {
        let name = format!("{k:03}");
        let err = frame_error(&out_dir.join(format!("{name}.asf3d")), t);
        errors.push(err);
        assert!(overlay.join(format!("{name}.png")).is_file());
        assert_eq!(frames_out[k].name, name);
    }
    // The frames are four unrelated faces, not one face moving: measured over nine draws
    // (model seeds 7, 1, 2 x frame seeds 99, 100, 101) the mean is 0.64-1.46 px and the
    // worst frame 3.56 px (this draw: 0.59, 0.63, 1.06, 3.56; a face unlike the 20
    // training faces, which the loss test keeps).
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(
        mean < 1.75,
        "mean {mean:.2} px from the truth: {errors:.2?}"
    );
    assert!(errors.iter().all(|&e| e < 5.0), "{errors:.2?}");
    let csv = std::fs::read_to_string(out_dir.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5);
    assert!(csv.starts_with("frame,iterations,error,status,milliseconds,score,limit,source,why"));
    // Every found frame scores within its limit and says where it started: the first is
    // searched (a synthetic pattern the face detector does not see, so the grid); a later
    // one is tracked from the frame before, or searched again where that fit failed (this
    // draw: frame 2, a face far from frame 1's).
    let mut sources = Vec::new();
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (score, limit): (f64, f64) = (f[5].parse().unwrap(), f[6].parse().unwrap());
        if f[3] != "lost" {
            assert!(score <= limit && f[8] == "-", "{line}");
        }
        sources.push(f[7].to_string());
    }
    assert_eq!(sources, ["grid", "tracked", "grid", "tracked"], "{csv}");
    assert!(r.stdout.starts_with("# facecap stream v5"), "{}", r.stdout);
    // The robust search tracks the same frames; a bad threshold is refused.
    let robust_dir = d.path().join("robust");
    track(&mp, &frames, &robust_dir, &["--robust", "1.5", "-q"]).ok();
    for (k, t) in truth_files.iter().enumerate() {
        let err = frame_error(&robust_dir.join(format!("{k:03}.asf3d")), t);
        // Measured: 0.59, 0.60, 1.55, 3.82 px (the plain search above: 0.59-3.56).
        assert!(err < errors[k] + 1.0, "robust, frame {k}: {err:.2} px");
    }
    track(&mp, &frames, &robust_dir, &["--robust", "0"])
        .fails_with(2, "must be a finite positive number");
    // The project-out fitters track them too; an unknown fitter lists the names.
    for fitter in ["project-out", "combined+project-out"] {
        let dir = d.path().join(fitter);
        track(&mp, &frames, &dir, &["--fitter", fitter, "-q"]).ok();
        let e: Vec<f64> = truth_files
            .iter()
            .enumerate()
            .map(|(k, t)| frame_error(&dir.join(format!("{k:03}.asf3d")), t))
            .collect();
        // Measured: project-out 0.47, 0.51, 0.14, 0.32 px; combined+project-out 0.45,
        // 0.52, 0.30, 0.25 (the combined search above: 0.59-3.56).
        let mean = e.iter().sum::<f64>() / e.len() as f64;
        assert!(
            mean < 1.75,
            "{fitter}: mean {mean:.2} px from the truth: {e:.2?}"
        );
    }
    // The same frames as a lossless video (their grey values, FFV1): tracked through
    // ffmpeg with --video, the same shapes to a hair; --max-frames stops early.
    if std::process::Command::new("ffmpeg")
        .arg("-version")
        .output()
        .is_ok()
    {
        let raw: Vec<u8> = (0..4)
            .flat_map(|k| {
                let p = frames.join(format!("{k:03}.png"));
                facecap_core::imageops::load_gray8(&p).unwrap().into_raw()
            })
            .collect();
        let video = d.path().join("take.mkv");
        facecap_capture::write_grey_video(&video, 160, 120, 12.5, &raw).unwrap();
        let vdir = d.path().join("video");
        let vs = video.to_str().unwrap();
        ran(bin().args([
            mp.to_str().unwrap(),
            "--video",
            vs,
            "--out",
            vdir.to_str().unwrap(),
            "-q",
        ]))
        .ok();
        for k in 0..4 {
            let a = vdir.join(format!("{k:05}.asf3d"));
            let b = out_dir.join(format!("{k:03}.asf3d"));
            let e = frame_error(&a, &b);
            assert!(e < 0.05, "frame {k}: video and PNG fits {e:.3} px apart");
        }
        // A video is timed by its own rate; the first N frames.
        track(&mp, &video, &vdir, &["--fps", "5"]).fails_with(2, "own frame rate");
        let cut = d.path().join("cut");
        track(&mp, &video, &cut, &["--max-frames", "2", "-q"]).ok();
        let rows = std::fs::read_to_string(cut.join("summary.csv")).unwrap();
        assert_eq!(rows.lines().count(), 3, "{rows}");
    }
    // Without ffmpeg on the PATH: one line saying what to install; a missing video is
    // named.
    std::fs::write(d.path().join("x.mp4"), b"a video").unwrap();
    let v2 = d.path().join("v2");
    let video_args = |name: &'static str| {
        [
            mp.to_str().unwrap(),
            "--video",
            name,
            "--out",
            v2.to_str().unwrap(),
        ]
    };
    ran(bin()
        .env("PATH", "/nonexistent")
        .args(video_args("x.mp4"))
        .current_dir(d.path()))
    .fails_with(2, "ffprobe is not installed")
    .says("install ffmpeg");
    ran(bin().args(video_args("y.mp4")).current_dir(d.path())).fails_with(2, "y.mp4: no such file");
    // --smooth: with beta 0 the One Euro filter is a plain exponential filter, so frame
    // 1 is frame 0 moved by alpha of the way to its own fit (frame 0 passes unchanged).
    let sm = d.path().join("smooth");
    let args = [
        "--smooth",
        "--smooth-beta",
        "0",
        "--smooth-min-cutoff",
        "2",
        "--fps",
        "12.5",
    ];
    track(&mp, &frames, &sm, &[&args[..], &["-q"]].concat()).ok();
    let read = |p: std::path::PathBuf| read_shape(&p).unwrap().points;
    let (p0, p1) = (
        read(out_dir.join("000.asf3d")),
        read(out_dir.join("001.asf3d")),
    );
    let (s0, s1) = (read(sm.join("000.asf3d")), read(sm.join("001.asf3d")));
    let a = facecap_core::smooth::alpha(2.0, 0.08);
    for i in 0..p0.len() {
        assert!((s0[i] - p0[i]).norm() < 1e-9, "point {i}");
        let want = p0[i] + a * (p1[i] - p0[i]);
        assert!(
            (s1[i] - want).norm() < 1e-6,
            "point {i}: {:?} {:?}",
            s1[i],
            want
        );
    }
    track(&mp, &frames, &sm, &["--smooth-min-cutoff", "0"]).fails_with(2, "--smooth-min-cutoff");
    track(&mp, &frames, &robust_dir, &["--fitter", "wiberg"])
        .fails_with(2, "one of combined, project-out, combined+project-out");
    track(&mp, &frames, &robust_dir, &["--shape-prior=-1"]).fails_with(2, "at least 0");
    // Numbers that made no sense were taken as given.
    for (opt, value, says) in [
        ("--tolerance", "nan", "not a finite number"),
        ("--tolerance=-1", "", "at least 0"),
        ("--lost-factor", "0", "positive"),
        ("--lost-factor", "inf", "not a finite number"),
    ] {
        let args: Vec<&str> = [opt, value].into_iter().filter(|a| !a.is_empty()).collect();
        track(&mp, &frames, &robust_dir, &args).fails_with(2, says);
    }
    // A missing model is a clear error.
    track(&d.path().join("missing.amf"), &frames, &out_dir, &[]).fails_with(2, "missing.amf");
    // A stream reader that goes away (`| head`): exit 0, nothing on stderr, and
    // summary.csv for the frames tracked, each with its shape file.
    let cut_dir = d.path().join("cut");
    facecap_cli::testing::ran_with_closed_stdout(bin().args([
        mp.to_str().unwrap(),
        frames.to_str().unwrap(),
        "--out",
        cut_dir.to_str().unwrap(),
        "--stdout",
        "-q",
    ]))
    .quiet();
    let summary = std::fs::read_to_string(cut_dir.join("summary.csv")).unwrap();
    let rows: Vec<&str> = summary.lines().skip(1).collect();
    assert!(rows.len() <= 4, "{summary}");
    for r in rows {
        let name = r.split(',').next().unwrap();
        assert!(cut_dir.join(format!("{name}.asf3d")).is_file(), "{name}");
    } // A run that stops on a frame it cannot read leaves the summary of the frames it did,
    // not the previous run's (it was written at the end, so the old one stayed).
    std::fs::write(frames.join("002.png"), b"not a png").unwrap();
    track(&mp, &frames, &out_dir, &["-q"]).fails_with(2, "002.png");
    let summary = std::fs::read_to_string(out_dir.join("summary.csv")).unwrap();
    let names: Vec<&str> = summary
        .lines()
        .skip(1)
        .map(|r| r.split(',').next().unwrap())
        .collect();
    assert_eq!(names, ["000", "001"], "{summary}");
}

#[test]
fn cameras_missing_or_unsupported_are_one_line_errors_and_listing_works_without_any() {
    let d = tempfile::tempdir().unwrap();
    let (_, mp, _) = small_model(d.path());
    let out = d.path().join("out");
    let r = ran(bin().arg("--list-cameras"));
    // These machines have no cameras (no V4L2 modules can be loaded here).
    if !std::path::Path::new("/dev/video0").exists() {
        let r = r.ok();
        assert!(
            r.stdout.starts_with("no cameras: no /dev/video* devices"),
            "{}",
            r.stdout
        );
    }
    let args = |dev: &str| {
        vec![
            mp.to_str().unwrap().to_string(),
            "--camera".into(),
            dev.into(),
            "--out".into(),
            out.to_str().unwrap().into(),
        ]
    };
    ran(bin().args(args("/dev/video-none"))).fails_with(2, "no camera /dev/video-none (");
    // A path that is no camera: the build without the v4l2 feature says how to get it,
    // the build with it asks the device and is told it is none.
    let r = ran(bin().args(args("/dev/null")));
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert_eq!(r.stderr.lines().count(), 1, "{}", r.stderr);
    assert!(
        r.stderr.contains(
            "built without camera support: install libclang-dev and build with the v4l2 feature"
        ) || r
            .stderr
            .contains("camera /dev/null is not a V4L2 capture device"),
        "{}",
        r.stderr
    );
    assert!(!out.join("summary.csv").exists());
    ran(bin().args(args("/dev/null")).args(["--fourcc", "H264"]))
        .fails_with(2, "not a pixel format facecap reads");
    ran(bin()
        .args(args("/dev/null"))
        .args(["--camera-control", "exposure"]))
    .fails_with(2, "NAME=VALUE");
    ran(bin().args([
        mp.to_str().unwrap(),
        "--size",
        "640x480",
        "x.png",
        "--out",
        "o",
    ]))
    .fails_with(2, "--camera");
}

/// Writes `n` synthetic frames of another seed than the model's into `dir`.
fn frames(dir: &std::path::Path, spec: &SyntheticSpec, n: usize) {
    write_training_folder(
        &SyntheticSpec {
            images: n,
            seed: 99,
            ..spec.clone()
        },
        dir,
        false,
    )
    .unwrap();
}

#[test]
fn a_recorded_run_replays_to_the_same_track_at_the_same_times() {
    let d = tempfile::tempdir().unwrap();
    let (_, mp, spec) = small_model(d.path());
    let src = d.path().join("frames");
    frames(&src, &spec, 4);
    let rec = d.path().join("rec");
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    let pattern = format!("{}/*.png", src.display());
    let first = track(
        &mp,
        std::path::Path::new(&pattern),
        &a,
        &[
            "--fps",
            "25",
            "--record",
            rec.to_str().unwrap(),
            "--stdout",
            "-q",
        ],
    )
    .ok();
    assert!(rec.join("manifest.csv").is_file());
    // Recording into a folder that holds one is refused before anything is tracked.
    track(
        &mp,
        std::path::Path::new(&pattern),
        &d.path().join("c"),
        &["--record", rec.to_str().unwrap()],
    )
    .fails_with(2, "already holds a recording");
    let again = track(&mp, &rec, &b, &["--stdout", "-q"]).ok();
    let frames_of = |text: &str| {
        StreamReader::new(text.as_bytes())
            .collect::<Result<Vec<_>, _>>()
            .unwrap()
    };
    let (s1, s2) = (frames_of(&first.stdout), frames_of(&again.stdout));
    assert_eq!(s1.len(), 4);
    for (x, y) in s1.iter().zip(&s2) {
        assert_eq!((&x.name, x.time, &x.status), (&y.name, y.time, &y.status));
        // The same points (the files differ in the host image they name).
        let name = format!("{}.asf3d", x.name);
        let (p, q) = (
            read_shape(&a.join(&name)).unwrap(),
            read_shape(&b.join(&name)).unwrap(),
        );
        assert_eq!(p.points, q.points, "{name}");
        assert_eq!(q.host_image, Some(rec.join(format!("{}.png", x.name))));
    }
    // The recording's times are the source's: frame k at k / 25 s.
    assert_eq!(s2[3].time, Some(0.12));
    track(&mp, &rec, &b, &["--fps", "30"]).fails_with(2, "timed by its manifest");
}

#[test]
fn ctrl_c_ends_the_run_after_the_frame_in_hand_with_complete_outputs() {
    let d = tempfile::tempdir().unwrap();
    let (_, mp, spec) = small_model(d.path());
    let src = d.path().join("frames");
    frames(&src, &spec, 300);
    let out = d.path().join("out");
    // --independent: every frame searched afresh, slow enough to be stopped midway.
    let child = bin()
        .args([
            mp.to_str().unwrap(),
            src.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--independent", "-q", "--stdout"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let summary = out.join("summary.csv");
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(&summary).map_or(0, |s| s.lines().count()) < 4 {
        assert!(t0.elapsed().as_secs() < 120, "no frames tracked in 120 s");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{stderr}");
    let rows = std::fs::read_to_string(&summary).unwrap().lines().count() - 1;
    let shapes: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "asf3d"))
        .collect();
    assert!((3..300).contains(&rows), "{rows} rows");
    assert_eq!(shapes.len(), rows);
    for e in &shapes {
        read_shape(&e.path()).unwrap();
    }
    // The stream holds whole lines, one a frame.
    let stream: Vec<_> = StreamReader::new(&output.stdout[..])
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(stream.len(), rows);
    assert!(stderr.is_empty(), "{stderr}");
}

/// `--realtime`: frames are played as a camera delivers them (at their times), each
/// frame's stream line is written as it is tracked, and the frames missed while tracking
/// was busy are skipped and counted.
#[test]
fn realtime_plays_frames_at_their_times_and_streams_each_as_it_is_tracked() {
    use std::io::BufRead;
    let d = tempfile::tempdir().unwrap();
    let (_, mp, spec) = small_model(d.path());
    let src = d.path().join("frames");
    frames(&src, &spec, 30);
    let out = d.path().join("out");
    let start = std::time::Instant::now();
    let mut child = bin()
        .args([
            mp.to_str().unwrap(),
            src.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--realtime", "--fps", "20", "--stdout"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    // Each frame line's arrival, against its frame time.
    let mut arrivals = Vec::new();
    let mut text = String::new();
    for line in std::io::BufReader::new(stdout).lines() {
        let line = line.unwrap();
        if !line.starts_with('#') && !line.is_empty() {
            arrivals.push(start.elapsed().as_secs_f64());
        }
        text.push_str(&line);
        text.push('\n');
    }
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert!(status.success(), "{err}");
    let stream: Vec<_> = StreamReader::new(text.as_bytes())
        .collect::<Result<_, _>>()
        .unwrap();
    let skipped: usize = err
        .split("aam-track: ")
        .find_map(|s| {
            s.strip_suffix(" frames skipped in real time (tracking slower than the frames came)\n")
        })
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no skip count in: {err}"));
    assert_eq!(stream.len() + skipped, 30, "{err}");
    // At 20 frames a second, the 30 frames span 1.45 s from the first one's arrival.
    let (first, last) = (arrivals[0], arrivals[arrivals.len() - 1]);
    assert!(last - first >= 1.35, "{first} .. {last}");
    // Each line comes out no sooner than its frame's time allows (past the first
    // frames, whose search takes longer, nothing can come early), and the tracker keeps
    // up (the small model takes a few ms a frame): under 0.3 s behind the first line.
    let (t5, a5) = (stream[5].time.unwrap(), arrivals[5]);
    for (f, a) in stream.iter().zip(&arrivals).skip(6) {
        let t = f.time.unwrap();
        assert!(
            a - a5 >= t - t5 - 0.02,
            "frame {} at {t} s came after {a} s",
            f.name
        );
        assert!(
            a - first <= t + 0.3,
            "frame {} at {t} s came after {a} s",
            f.name
        );
    }
    track(&mp, &src, &d.path().join("o2"), &["--realtime"])
        .fails_with(2, "--realtime needs timed frames");
}

/// A stereo recording is tracked by its left views, the same track as the left frames
/// alone; `--record` keeps the pairs whole; a stereo camera that is not there is a
/// one-line error.
#[test]
fn a_stereo_recording_is_tracked_by_its_left_views_and_recorded_in_pairs() {
    let d = tempfile::tempdir().unwrap();
    let (_, mp, spec) = small_model(d.path());
    let src = d.path().join("frames");
    frames(&src, &spec, 3);
    // The pairs: each frame as the left view, the same frame mirrored as the right.
    let take = d.path().join("take");
    let mut rec = facecap_capture::Recorder::stereo(&take).unwrap();
    let mut files: Vec<_> = std::fs::read_dir(&src)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    files.sort();
    for (i, f) in files.iter().enumerate() {
        let img = facecap_core::frame_image::FrameImage::load(
            f,
            facecap_core::frame_image::Channels::Grey,
        )
        .unwrap();
        let right = match &img {
            facecap_core::frame_image::FrameImage::Grey(g) => {
                let (w, h) = (g.width(), g.height());
                facecap_core::frame_image::FrameImage::Grey(
                    facecap_core::imageops::ImageF32::from_fn(w, h, |x, y| {
                        g.get(w - 1 - x, y).unwrap()
                    }),
                )
            }
            other => other.clone(),
        };
        let mut left = facecap_capture::Frame::new(img, i as u64);
        left.timestamp = Some(std::time::Duration::from_millis(40 * i as u64));
        let mut r = facecap_capture::Frame::new(right, i as u64);
        r.timestamp = Some(std::time::Duration::from_millis(40 * i as u64 + 3));
        rec.add_pair(&facecap_capture::StereoFrame {
            index: i as u64,
            left,
            right: r,
        })
        .unwrap();
    }
    drop(rec);
    let (a, b, kept) = (
        d.path().join("a"),
        d.path().join("b"),
        d.path().join("kept"),
    );
    let pattern = format!("{}/*.png", src.display());
    let shapes = |dir: &std::path::Path| -> Vec<Vec<u8>> {
        let mut v: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "asf3d"))
            .collect();
        v.sort();
        v.iter().map(|p| std::fs::read(p).unwrap()).collect()
    };
    track(&mp, std::path::Path::new(&pattern), &a, &["-q"]).ok();
    track(&mp, &take, &b, &["--record", kept.to_str().unwrap(), "-q"]).ok();
    let (sa, sb) = (shapes(&a), shapes(&b));
    assert_eq!(sb.len(), 3);
    // The shapes' host image names differ (file names against recorded frame names):
    // compare the points.
    let points = |bytes: &[u8]| -> Vec<String> {
        String::from_utf8_lossy(bytes)
            .lines()
            .filter(|l| !l.starts_with('#') && l.split_whitespace().count() >= 7)
            .map(str::to_string)
            .collect()
    };
    for (x, y) in sa.iter().zip(&sb) {
        assert!(!points(x).is_empty());
        assert_eq!(points(x), points(y), "the left views track as the frames");
    }
    let replay =
        facecap_capture::Recording::open(&kept, facecap_core::frame_image::Channels::Grey).unwrap();
    assert!(replay.is_stereo());
    let orig =
        facecap_capture::Recording::open(&take, facecap_core::frame_image::Channels::Grey).unwrap();
    for (p, q) in replay.pairs().zip(orig.pairs()) {
        let (p, q) = (p.unwrap(), q.unwrap());
        assert!(p.left.image == q.left.image && p.right.image == q.right.image);
        assert_eq!(
            (p.left.timestamp, p.right.timestamp),
            (q.left.timestamp, q.right.timestamp)
        );
    }
    // No such stereo camera.
    ran(bin()
        .arg(&mp)
        .args([
            "--stereo-camera",
            "/dev/video-none,/dev/video-none2",
            "--out",
        ])
        .arg(d.path().join("c")))
    .fails_with(2, "/dev/video-none");
}
