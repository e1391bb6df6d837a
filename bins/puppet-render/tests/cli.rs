//! The puppet-render command line: bad input gives clear errors, a take gives PNGs and a
//! PC2 cache whose frames are the posed puppet.

mod common;

use common::{bin, sample, write_take};
use facecap_cli::testing::{Ran, ran};
use facecap_core::shape::{Coordinates, Shape3};
use nalgebra::Vector3;
use std::path::{Path, PathBuf};

/// Runs the tool on a puppet and strings, with further arguments.
fn puppet(obj: &Path, strings: &Path, rest: &[&str]) -> Ran {
    ran(bin()
        .args(["--puppet", obj.to_str().unwrap()])
        .args(["--strings", strings.to_str().unwrap()])
        .args(rest))
}

/// `--puppet OBJ --strings STRINGS --pc2 PC2`.
fn pc2_args(obj: &Path, strings: &Path, pc2: &Path) -> Vec<String> {
    let arg = |p: &Path| p.display().to_string();
    vec![
        "--puppet".into(),
        arg(obj),
        "--strings".into(),
        arg(strings),
        "--pc2".into(),
        arg(pc2),
    ]
}

/// A 6 x 6 curved grid puppet with 4 strings; returns (obj, strings, landmark positions).
fn setup(dir: &Path) -> (PathBuf, PathBuf, Vec<Vector3<f64>>) {
    let mut obj = String::new();
    let mut pos = Vec::new();
    for y in 0..6 {
        for x in 0..6 {
            let p = Vector3::new(x as f64, y as f64, 0.2 * ((x * y) as f64).sqrt());
            obj.push_str(&format!("v {} {} {}\n", p.x, p.y, p.z));
            pos.push(p);
        }
    }
    for y in 0..5 {
        for x in 0..5 {
            let v = y * 6 + x + 1;
            obj.push_str(&format!("f {} {} {} {}\n", v, v + 1, v + 7, v + 6));
        }
    }
    let o = dir.join("grid.obj");
    std::fs::write(&o, obj).unwrap();
    let s = dir.join("grid.strings");
    std::fs::write(
        &s,
        "facecap-strings 1\nscheme grid-4\nlandmarks 4\n0 0\n1 5\n2 30\n3 21\n",
    )
    .unwrap();
    let lm = [0usize, 5, 30, 21].iter().map(|&v| pos[v]).collect();
    (o, s, lm)
}

/// The vertex positions of an `.obj` (its `v` lines), as the PC2 cache holds them.
fn rest_positions(obj: &Path) -> Vec<[f32; 3]> {
    std::fs::read_to_string(obj)
        .unwrap()
        .lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| {
            let v: Vec<f32> = l.split(' ').map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect()
}

/// A control shape in .asf3d conventions (x, y relative to 640x480, y down, z away).
fn write_frame(path: &Path, lm: &[Vector3<f64>]) {
    let pts = lm
        .iter()
        .map(|p| {
            Vector3::new(
                (100.0 + 20.0 * p.x) / 640.0,
                (300.0 - 20.0 * p.y) / 480.0,
                -20.0 * p.z,
            )
        })
        .collect();
    facecap_core::formats::write_shape(path, &Shape3::from_points(pts, Coordinates::Relative))
        .unwrap();
}

#[test]
fn bad_input_is_reported_clearly() {
    let d = tempfile::tempdir().unwrap();
    let (obj, strings, lm) = setup(d.path());
    let f0 = d.path().join("f0.asf3d");
    write_frame(&f0, &lm);
    // An .obj without faces.
    let pts = d.path().join("points.obj");
    std::fs::write(&pts, "v 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
    let f0s = f0.to_str().unwrap();
    puppet(&pts, &strings, &["--pc2", "x.pc2", f0s])
        .fails_with(2, "points.obj")
        .says("no faces");
    // A missing file is named once (the tool's context named it again before the
    // library's own message).
    let r = puppet(
        &d.path().join("gone.obj"),
        &strings,
        &["--pc2", "x.pc2", f0s],
    )
    .fails_with(2, "gone.obj");
    assert_eq!(r.stderr.matches("gone.obj").count(), 1, "{}", r.stderr);
    // Strings naming vertices the mesh lacks.
    let bad = d.path().join("bad.strings");
    std::fs::write(
        &bad,
        "facecap-strings 1\nscheme grid-4\nlandmarks 4\n0 0\n1 5\n2 300\n3 21\n",
    )
    .unwrap();
    puppet(&obj, &bad, &["--pc2", "x.pc2", f0s])
        .fails_with(2, "bad.strings")
        .says("landmark 2 is tied to vertex 300 but the mesh has only 36 vertices");
    // Control shapes with a different landmark count.
    let f3 = d.path().join("three.asf3d");
    write_frame(&f3, &lm[..3]);
    puppet(
        &obj,
        &strings,
        &["--pc2", "x.pc2", f0s, f3.to_str().unwrap()],
    )
    .fails_with(2, "frame 1 (three)")
    .says("3 landmarks")
    .says("have 4");
}

/// Options and schemes that were accepted without a word: a scheme file that is
/// missing, empty, a folder or garbage; a strings file naming a garbage file as its
/// scheme; alignment landmarks out of range, repeated or too few (`--align-on` was not
/// used at all); an inverse-distance power that made every vertex NaN; a zero frame rate.
#[test]
fn bad_schemes_and_options_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let (obj, strings, lm) = setup(d.path());
    let f0 = d.path().join("f0.asf3d");
    write_frame(&f0, &lm);
    let f0s = f0.to_str().unwrap();
    let pc2 = d.path().join("x.pc2");
    let run = |strings: &Path, extra: &[&str]| {
        let mut a: Vec<&str> = vec!["--pc2", pc2.to_str().unwrap(), f0s];
        a.extend_from_slice(extra);
        puppet(&obj, strings, &a)
    };
    let empty = d.path().join("empty.toml");
    std::fs::write(&empty, "").unwrap();
    let garbage = d.path().join("garbage.toml");
    std::fs::write(&garbage, "root:x:0:0:root:/root:/bin/bash\n").unwrap();
    let folder = d.path().to_str().unwrap();
    for (scheme, says) in [
        ("/nonexistent/s.toml", "/nonexistent/s.toml"),
        (empty.to_str().unwrap(), "empty.toml"),
        (garbage.to_str().unwrap(), "garbage.toml"),
        (folder, folder),
    ] {
        run(&strings, &["--scheme", scheme]).fails_with(2, says);
    }
    // A strings file whose scheme is a file that is not a scheme.
    let named = d.path().join("named.strings");
    let text = std::fs::read_to_string(&strings).unwrap();
    std::fs::write(
        &named,
        text.replace("scheme grid-4", &format!("scheme {}", garbage.display())),
    )
    .unwrap();
    run(&named, &[])
        .fails_with(2, "named.strings")
        .says("garbage.toml");
    // A scheme that is only a name (the fixture's grid-4): done without, and said.
    run(&strings, &[])
        .ok()
        .says("names the scheme 'grid-4', which is neither built in nor a file");
    run(&strings, &["--align-on", "999"]).fails_with(2, "landmark 999 is out of range");
    run(&strings, &["--align-on", "0,0,1"]).fails_with(2, "landmark 0 is given twice");
    run(&strings, &["--align-on", "0,1"]).fails_with(2, "at least 3 landmarks");
    run(&strings, &["--align-on", "0,1,2"]).ok();
    run(&strings, &["--deform", "idw", "--idw-power", "1e308"]).fails_with(2, "over 16");
    run(&strings, &["--deform", "idw", "--idw-power", "16"]).ok();
    let cache = facecap_puppet::pc2::read_pc2(&pc2).unwrap();
    assert!(
        cache
            .frames
            .iter()
            .flatten()
            .flatten()
            .all(|c| c.is_finite())
    );
    run(&strings, &["--fps", "0"]).fails_with(2, "positive");
    // A control shape with a coordinate of 1e308 is named as such (it was reported as
    // "zero spread" or a singular RBF system).
    let mut far = lm.clone();
    far[2].z = 1e306;
    let f1 = d.path().join("f1.asf3d");
    write_frame(&f1, &far);
    puppet(
        &obj,
        &strings,
        &["--pc2", pc2.to_str().unwrap(), f0s, f1.to_str().unwrap()],
    )
    .fails_with(2, "frame 1 (f1)")
    .says("point 2 has the coordinate");
}

#[test]
fn a_take_gives_a_pc2_cache_and_pngs() {
    let d = tempfile::tempdir().unwrap();
    let (obj, strings, lm) = setup(d.path());
    let mut frames = Vec::new();
    for k in 0..3 {
        let mut l = lm.clone();
        l[3].z += 0.5 * k as f64; // landmark 3 (vertex 21) comes towards the viewer
        let f = d.path().join(format!("f{k}.asf3d"));
        write_frame(&f, &l);
        frames.push(f);
    }
    let pc2 = d.path().join("take.pc2");
    let out_dir = d.path().join("png");
    let mut args = pc2_args(&obj, &strings, &pc2);
    args.extend([
        "--deform".into(),
        "idw".into(),
        "--out".into(),
        out_dir.display().to_string(),
        "--markers".into(),
    ]);
    args.extend(frames.iter().map(|f| f.display().to_string()));
    let out = bin().args(&args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let cache = facecap_puppet::pc2::read_pc2(&pc2).unwrap();
    assert_eq!(cache.frames.len(), 3);
    assert_eq!(cache.vertex_count, 36);
    // Frame 0 is the base: the neutral puppet. Later frames move vertex 21 towards +z,
    // but (a little less than, after alignment) the 0.5 per frame, and others less.
    let z = |f: usize, v: usize| cache.frames[f][v][2] as f64;
    assert!((z(0, 21) - lm[3].z).abs() < 1e-4);
    let dz1 = z(1, 21) - z(0, 21);
    let dz2 = z(2, 21) - z(0, 21);
    assert!(
        dz1 > 0.2 && dz1 < 0.55 && (dz2 - 2.0 * dz1).abs() < 0.1,
        "{dz1} {dz2}"
    );
    for k in 0..3 {
        let p = out_dir.join(format!("f{k}.png"));
        let img = image::open(&p).unwrap().to_rgba8();
        assert_eq!(img.dimensions(), (640, 480));
        assert!(
            img.pixels().filter(|q| q.0[0] > 100).count() > 1000,
            "{} looks empty",
            p.display()
        );
    }
}

/// The same take as an `aam-track --stdout` stream on standard input gives the same PC2
/// cache as the `.asf3d` files, and the stream's own frame size wins over `--image-size`.
#[test]
fn a_stream_on_stdin_poses_the_puppet_as_the_files_do() {
    use facecap_core::formats::stream::{StreamFrame, StreamWriter};
    let d = tempfile::tempdir().unwrap();
    let (obj, strings, lm) = setup(d.path());
    let mut files = Vec::new();
    let mut stream = Vec::new();
    {
        let mut w = StreamWriter::new(&mut stream, 4, Some("grid-4")).unwrap();
        for k in 0..3 {
            let mut l = lm.clone();
            l[3].z += 0.5 * k as f64;
            let f = d.path().join(format!("f{k}.asf3d"));
            write_frame(&f, &l);
            let shape = facecap_core::formats::read_shape(&f).unwrap();
            let frame = StreamFrame {
                name: format!("f{k}"),
                status: "converged".into(),
                reason: None,
                error: 0.01,
                shape,
                size: None,
                time: None,
            };
            w.frame(&frame, 640, 480).unwrap();
            files.push(f.display().to_string());
        }
    }
    let common = |pc2: &Path| pc2_args(&obj, &strings, pc2);
    let from_files = d.path().join("files.pc2");
    let out = bin()
        .args(common(&from_files))
        .args(&files)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let from_stream = d.path().join("stream.pc2");
    let out = facecap_cli::testing::output_with_stdin(
        bin()
            .args(common(&from_stream))
            .args(["--stdin", "--image-size", "100x100"]),
        &stream,
    )
    .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let a = facecap_puppet::pc2::read_pc2(&from_files).unwrap();
    let b = facecap_puppet::pc2::read_pc2(&from_stream).unwrap();
    assert_eq!(a.frames.len(), 3);
    assert_eq!(a.frames, b.frames);
    // A damaged stream is refused with its line.
    let out = facecap_cli::testing::output_with_stdin(
        bin().args(common(&d.path().join("x.pc2"))).arg("--stdin"),
        b"#% points 4\nframe\ta\tconverged\t0.1\t4\t1 2 3\n",
    )
    .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("stream line 2: 3 coordinates for 4 points"),
        "{err}"
    );
}

/// Frames the tracker lost (aam-track's `summary.csv` beside the shapes, or the stream's
/// status) do not drive the puppet: by default each shows the last found pose (the rest
/// pose before the first found frame, which is then the neutral); `--lost rest` shows the
/// rest pose, `--lost pose` poses them anyway.
#[test]
fn lost_frames_hold_the_last_found_pose() {
    use facecap_core::formats::stream::{StreamFrame, StreamWriter};
    let d = tempfile::tempdir().unwrap();
    let (obj, strings, lm) = setup(d.path());
    let take = d.path().join("take");
    std::fs::create_dir(&take).unwrap();
    // lost, found (the neutral), lost (a shape far off), found (vertex 21 moved), lost.
    let lost = [true, false, true, false, true];
    let mut files = Vec::new();
    let mut summary = format!("{}\n", facecap_core::formats::summary::HEADER);
    let mut stream = Vec::new();
    let mut w = StreamWriter::new(&mut stream, 4, Some("grid-4")).unwrap();
    for (k, &is_lost) in lost.iter().enumerate() {
        let mut l = lm.clone();
        if is_lost {
            for p in &mut l {
                p.x += 3.0 * k as f64;
                p.z -= 2.0;
            }
            l[0].y += 4.0;
        }
        if k == 3 {
            l[3].z += 1.0;
        }
        let f = take.join(format!("f{k}.asf3d"));
        write_frame(&f, &l);
        let status = if is_lost { "lost" } else { "converged" };
        let why = if is_lost { "no-face" } else { "-" };
        summary.push_str(&format!("f{k},9,0.1,{status},2.0,0.1,1.9,tracked,{why}\n"));
        let frame = StreamFrame {
            name: format!("f{k}"),
            status: status.into(),
            reason: is_lost.then(|| why.to_string()),
            error: 0.01,
            shape: facecap_core::formats::read_shape(&f).unwrap(),
            size: None,
            time: None,
        };
        w.frame(&frame, 640, 480).unwrap();
        files.push(f.display().to_string());
    }
    std::fs::write(take.join("summary.csv"), &summary).unwrap();
    let cache = |policy: &str, name: &str| {
        let pc2 = d.path().join(format!("{name}.pc2"));
        let r = ran(bin()
            .args(pc2_args(&obj, &strings, &pc2))
            .args(["--lost", policy, "--ease-frames", "0"])
            .args(&files))
        .ok();
        (
            facecap_puppet::pc2::read_pc2(&pc2).unwrap().frames,
            r.stderr,
        )
    };
    let rest = rest_positions(&obj);
    let (hold, said) = cache("hold", "hold");
    assert_eq!(hold.len(), 5);
    assert_eq!(hold[0], rest, "before the first found frame: the rest pose");
    assert_eq!(hold[2], hold[1]);
    assert_eq!(hold[4], hold[3]);
    assert_ne!(hold[3], hold[1], "the found frame 3 moved the puppet");
    // The neutral is frame 1 (frame 0 was lost): the puppet at frame 1 is at rest.
    let off = |a: &[[f32; 3]], b: &[[f32; 3]]| {
        a.iter()
            .zip(b)
            .map(|(p, q)| (0..3).map(|i| (p[i] - q[i]).abs()).fold(0.0f32, f32::max))
            .fold(0.0f32, f32::max)
    };
    assert!(off(&hold[1], &rest) < 1e-4, "{}", off(&hold[1], &rest));
    assert!(
        said.contains("3 of 5 frames were lost by the tracker"),
        "{said}"
    );
    let (at_rest, _) = cache("rest", "rest");
    assert_eq!(at_rest[2], rest);
    assert_eq!(at_rest[3], hold[3]);
    let (posed, _) = cache("pose", "pose");
    assert!(
        off(&posed[2], &posed[1]) > 0.5,
        "--lost pose poses the lost frame"
    );
    // Easing back (the default, 3 frames): the found frame after a lost run is a quarter
    // of the way from the held pose to its own.
    let eased_pc2 = d.path().join("eased.pc2");
    ran(bin()
        .args(pc2_args(&obj, &strings, &eased_pc2))
        .args(&files))
    .ok();
    let eased = facecap_puppet::pc2::read_pc2(&eased_pc2).unwrap().frames;
    for ((e, h), t) in eased[3].iter().zip(&hold[2]).zip(&hold[3]) {
        for c in 0..3 {
            assert!(
                (e[c] - (h[c] + 0.25 * (t[c] - h[c]))).abs() < 1e-5,
                "{e:?} {h:?} {t:?}"
            );
        }
    }
    assert_eq!(eased[4], eased[3], "a lost frame holds what was shown");
    // The stream's statuses give the same take as the summary.
    let from_stream = d.path().join("stream.pc2");
    facecap_cli::testing::ran_with_stdin(
        bin()
            .args(pc2_args(&obj, &strings, &from_stream))
            .args(["--stdin", "--ease-frames", "0"]),
        &stream,
    )
    .ok();
    assert_eq!(
        facecap_puppet::pc2::read_pc2(&from_stream).unwrap().frames,
        hold
    );
    // A damaged summary is named, with the way around it.
    std::fs::write(take.join("summary.csv"), "frame,status\nf0,lost\n").unwrap();
    let pc2 = d.path().join("x.pc2");
    ran(bin().args(pc2_args(&obj, &strings, &pc2)).args(&files))
        .fails_with(2, "summary.csv: line 1")
        .says("--lost pose ignores it");
}

/// The project's own sample puppet (data/puppet: face-synth's procedural head with
/// facecap-sparse strings) renders a small take: neutral, then the jaw dropped.
#[test]
fn the_sample_puppet_renders() {
    let (obj, strings) = sample();
    let d = tempfile::tempdir().unwrap();
    let frames = write_take(d.path(), 2);
    let out_dir = std::env::var_os("SAMPLE_PUPPET_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|| d.path().join("png"));
    let mut args = vec!["--out", out_dir.to_str().unwrap(), "--markers"];
    args.extend(frames.iter().map(|f| f.to_str().unwrap()));
    puppet(&obj, &strings, &args).ok();
    let a = image::open(out_dir.join("take00.png")).unwrap().to_rgba8();
    let b = image::open(out_dir.join("take01.png")).unwrap().to_rgba8();
    let lit = a.pixels().filter(|p| p.0[0] > 80).count();
    assert!(lit > 20_000, "the head covers only {lit} pixels");
    let changed = a.pixels().zip(b.pixels()).filter(|(x, y)| x != y).count();
    assert!(changed > 200, "the jaw drop changed only {changed} pixels");
}

/// Without any graphics adapter (the Vulkan loader pointed at no driver), the default
/// `--renderer auto` says so in one line and renders on the CPU, the same bytes as
/// `--renderer cpu`; `--renderer gpu` fails with a one-line error naming what to install.
#[test]
fn without_an_adapter_auto_renders_on_the_cpu() {
    let (obj, strings) = sample();
    let golden = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/golden/track"
    ));
    let frames: Vec<PathBuf> = ["frame_0000", "frame_0007"]
        .iter()
        .map(|f| golden.join(format!("{f}.asf3d")))
        .collect();
    let d = tempfile::tempdir().unwrap();
    let run = |renderer: &str| {
        let out_dir = d.path().join(renderer);
        let out = ran(bin()
            .env("VK_ICD_FILENAMES", d.path().join("no-such-driver.json"))
            .env("VK_DRIVER_FILES", d.path().join("no-such-driver.json"))
            .args(["--puppet", obj.to_str().unwrap()])
            .args(["--strings", strings.to_str().unwrap()])
            .args(["--renderer", renderer, "--out", out_dir.to_str().unwrap()])
            .args(&frames));
        (out, out_dir)
    };
    let (auto, auto_dir) = run("auto");
    let auto = auto.ok();
    let err = &auto.stderr;
    let notes: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("graphics adapter"))
        .collect();
    assert_eq!(notes.len(), 1, "{err}");
    assert!(notes[0].contains("rendering on the CPU") && notes[0].contains("mesa-vulkan-drivers"));
    let (cpu, cpu_dir) = run("cpu");
    cpu.ok();
    for f in ["frame_0000.png", "frame_0007.png"] {
        let a = std::fs::read(auto_dir.join(f)).unwrap();
        let b = std::fs::read(cpu_dir.join(f)).unwrap();
        assert!(
            a == b,
            "{f}: auto without an adapter differs from --renderer cpu"
        );
        let img = image::load_from_memory(&a).unwrap().to_rgba8();
        let lit = img.pixels().filter(|p| p.0[0] > 80).count();
        assert!(lit > 20_000, "{f}: the head covers only {lit} pixels");
    }
    let (gpu, _) = run("gpu");
    let gpu = gpu.fails_with(2, "no graphics adapter");
    let err = &gpu.stderr;
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("no graphics adapter") && err.contains("mesa-vulkan-drivers"),
        "{err}"
    );
}

/// `--drive blendshapes` needs the ICT head as the puppet and says so in one line; on the
/// ICT head (its blendshapes beside it: the default driver) a smile on the landmarks
/// poses the head's own smile shape (skipped without `../shared/data/ict-facekit`).
#[test]
fn blendshapes_drive_the_ict_head_and_only_it() {
    let tmp = tempfile::tempdir().unwrap();
    let (obj, strings, lm) = setup(tmp.path());
    let frame = tmp.path().join("f.asf3d");
    write_frame(&frame, &lm);
    let pc2 = tmp.path().join("x.pc2");
    let missing = tmp.path().join("no-kit");
    let drive_grid = |kit: &Path| {
        let args = [
            "--drive",
            "blendshapes",
            "--ict-dir",
            kit.to_str().unwrap(),
            "--pc2",
            pc2.to_str().unwrap(),
            frame.to_str().unwrap(),
        ];
        puppet(&obj, &strings, &args)
    };
    let r = drive_grid(&missing);
    assert_eq!(r.code, Some(2));
    let errors: Vec<&str> = r.stderr.lines().filter(|l| l.contains("error:")).collect();
    assert_eq!(errors.len(), 1, "{}", r.stderr);
    assert!(errors[0].contains("--ict-dir"), "{}", r.stderr);
    let Some(kit) = facecap_core::shared::shared_folder(
        "ict-facekit",
        &["generic_neutral_mesh.obj", "blendshapes.tar.gz"],
    ) else {
        return;
    };
    // Not the ICT head: refused, naming both vertex counts.
    let r = drive_grid(&kit);
    assert!(
        r.stderr.contains("36 vertices") && r.stderr.contains("26719"),
        "{}",
        r.stderr
    );
    // The ICT head, driven by its own smile at the facecap-sparse landmarks.
    let ict_strings =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/puppet/ict-facekit.strings");
    let strings_ict = facecap_puppet::Strings::read(&ict_strings).unwrap();
    let head = facecap_puppet::arkit::IctHead::load(&kit).unwrap();
    let basis = facecap_puppet::arkit::ExpressionBasis::from_ict_head(&head, &strings_ict).unwrap();
    let smile = facecap_puppet::arkit::ARKIT_NAMES
        .iter()
        .position(|n| *n == "mouthSmileLeft")
        .unwrap();
    let mut w = vec![0.0; 52];
    w[smile] = 0.8;
    w[smile + 1] = 0.8;
    let to_shape = |p: &[Vector3<f64>]| p.iter().map(|q| q * 10.0).collect::<Vec<_>>();
    let (n0, n1) = (tmp.path().join("n.asf3d"), tmp.path().join("s.asf3d"));
    write_frame(
        &n0,
        &to_shape(&basis.neutral)
            .iter()
            .map(|p| p / 20.0)
            .collect::<Vec<_>>(),
    );
    write_frame(
        &n1,
        &to_shape(&basis.landmarks(&w))
            .iter()
            .map(|p| p / 20.0)
            .collect::<Vec<_>>(),
    );
    let ict_obj = kit.join("generic_neutral_mesh.obj");
    let r = puppet(
        &ict_obj,
        &ict_strings,
        &[
            "--pc2",
            pc2.to_str().unwrap(),
            n0.to_str().unwrap(),
            n1.to_str().unwrap(),
        ],
    );
    assert!(r.success(), "{}", r.stderr);
    assert!(r.stderr.contains("by its blendshapes"), "{}", r.stderr);
    let cache = facecap_puppet::pc2::read_pc2(&pc2).unwrap();
    let want = head.positions(&w);
    let err = cache.frames[1]
        .iter()
        .zip(&want)
        .map(|(a, b)| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        })
        .fold(0.0f32, f32::max);
    // The default priors shrink the weights a little: measured 0.56 mm at worst.
    assert!(err < 0.1, "largest vertex error {err} cm");
}

/// `--glb`: the puppet with one morph target per frame (the frame's displacement from the
/// rest pose, the PC2 frame minus the mesh), keyed one at a time; the Khronos validator
/// finds nothing wrong when `$FACECAP_GLTF_VALIDATOR` names its install.
#[test]
fn a_take_as_a_glb_has_a_morph_target_per_frame() {
    let d = tempfile::tempdir().unwrap();
    let (obj, strings, lm) = setup(d.path());
    let mut files = Vec::new();
    for k in 0..3 {
        let mut l = lm.clone();
        l[3].z += 0.4 * k as f64;
        let f = d.path().join(format!("f{k}.asf3d"));
        write_frame(&f, &l);
        files.push(f.display().to_string());
    }
    let (pc2, glb) = (d.path().join("t.pc2"), d.path().join("t.glb"));
    let r = ran(bin()
        .args(pc2_args(&obj, &strings, &pc2))
        .args([
            "--glb",
            glb.to_str().unwrap(),
            "--fps",
            "10",
            "--metres-per-unit",
            "0.01",
        ])
        .args(&files));
    assert!(r.success(), "{}", r.stderr);
    let (json, bin_chunk) = facecap_puppet::gltf::read_glb(&std::fs::read(&glb).unwrap()).unwrap();
    assert_eq!(
        json["meshes"][0]["extras"]["targetNames"],
        serde_json::json!(["f0", "f1", "f2"])
    );
    let anim = &json["animations"][0];
    let out = &json["accessors"][anim["samplers"][0]["output"].as_u64().unwrap() as usize];
    assert_eq!(out["count"], 9, "3 keys x 3 targets");
    let input = &json["accessors"][anim["samplers"][0]["input"].as_u64().unwrap() as usize];
    assert!((input["max"][0].as_f64().unwrap() - 0.2).abs() < 1e-6);
    // Frame 2's target: the PC2 frame minus the rest pose, in metres, where it moved.
    let frames = facecap_puppet::pc2::read_pc2(&pc2).unwrap().frames;
    let rest = rest_positions(&obj);
    let t2 = &json["accessors"][json["meshes"][0]["primitives"][0]["targets"][2]["POSITION"]
        .as_u64()
        .unwrap() as usize];
    let sparse = &t2["sparse"];
    let n = sparse["count"].as_u64().unwrap() as usize;
    assert!(n > 0);
    let view = |i: &serde_json::Value| {
        let v = &json["bufferViews"][i.as_u64().unwrap() as usize];
        let o = v["byteOffset"].as_u64().unwrap() as usize;
        &bin_chunk[o..o + v["byteLength"].as_u64().unwrap() as usize]
    };
    let idx: Vec<u32> = view(&sparse["indices"]["bufferView"])
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    let val: Vec<f32> = view(&sparse["values"]["bufferView"])
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    for (k, &v) in idx.iter().enumerate() {
        for c in 0..3 {
            let want = (frames[2][v as usize][c] - rest[v as usize][c]) * 0.01;
            assert!((val[3 * k + c] - want).abs() < 1e-6, "vertex {v}");
        }
    }
    if let Some(validator) = std::env::var_os("FACECAP_GLTF_VALIDATOR") {
        let script = "const v=require('gltf-validator');const b=new Uint8Array(require('fs').readFileSync(process.argv[1]));v.validateBytes(b).then(r=>{console.log(JSON.stringify(r.issues));}).catch(e=>{console.error(String(e));process.exit(2);});";
        let out = std::process::Command::new("node")
            .arg("-e")
            .arg(script)
            .arg(&glb)
            .env("NODE_PATH", Path::new(&validator).join("node_modules"))
            .output()
            .expect("node runs");
        let issues: serde_json::Value =
            serde_json::from_slice(&out.stdout).expect("validator report");
        assert_eq!(issues["numErrors"], 0, "{issues}");
        assert_eq!(issues["numWarnings"], 0, "{issues}");
    }
}

/// A glTF avatar whose targets carry ARKit names (here `MouthSmileLeft`, as Live Link
/// spells it) needs no strings: the weights solved at the facecap-sparse landmarks move
/// its targets by name, and nothing else; without ARKit names, without the ICT kit or
/// without strings for `--drive strings` it says what is missing in one line.
#[test]
fn a_gltf_avatar_is_driven_by_its_arkit_targets() {
    use facecap_puppet::gltf::{MeshPart, MorphMesh, write_glb};
    let tmp = tempfile::tempdir().unwrap();
    let avatar = |targets: Vec<facecap_puppet::gltf::MorphTarget>, name: &str| -> PathBuf {
        let positions: Vec<Vector3<f64>> = (0..9)
            .map(|i| Vector3::new((i % 3) as f64, (i / 3) as f64, 0.0))
            .collect();
        let mut triangles = Vec::new();
        for y in 0..2u32 {
            for x in 0..2u32 {
                let a = y * 3 + x;
                triangles.push([a, a + 1, a + 4]);
                triangles.push([a, a + 4, a + 3]);
            }
        }
        let m = MorphMesh {
            normals: vec![Vector3::new(0.0, 0.0, 1.0); 9],
            positions,
            parts: vec![MeshPart {
                name: "skin".into(),
                colour: [0.8, 0.6, 0.5],
                triangles,
            }],
            targets,
            metres_per_unit: 1.0,
            unobserved: vec![],
        };
        let p = tmp.path().join(name);
        std::fs::write(&p, write_glb(&m, None).unwrap()).unwrap();
        p
    };
    let smile = avatar(
        vec![
            ("MouthSmileLeft".into(), vec![(4, [0.0, 0.5, 0.0])]),
            ("wink".into(), vec![(0, [0.0, 1.0, 0.0])]),
        ],
        "smile.glb",
    );
    let plain = avatar(
        vec![("wink".into(), vec![(0, [0.0, 1.0, 0.0])])],
        "plain.glb",
    );
    let pc2 = tmp.path().join("a.pc2");
    let (n0, n1) = (tmp.path().join("n.asf3d"), tmp.path().join("s.asf3d"));
    let run = |glb: &Path, extra: &[&str]| {
        ran(bin()
            .args(["--puppet", glb.to_str().unwrap()])
            .args(["--pc2", pc2.to_str().unwrap()])
            .args(extra)
            .args([n0.to_str().unwrap(), n1.to_str().unwrap()]))
    };
    let one_error = |r: &Ran, what: &str| {
        assert_eq!(r.code, Some(2), "{}", r.stderr);
        let errors: Vec<&str> = r.stderr.lines().filter(|l| l.contains("error:")).collect();
        assert_eq!(errors.len(), 1, "{}", r.stderr);
        assert!(errors[0].contains(what), "{}", r.stderr);
    };
    // Frames are only read once the avatar and the kit are there.
    let missing = tmp.path().join("no-kit");
    let r = run(&smile, &["--ict-dir", missing.to_str().unwrap()]);
    one_error(&r, "--ict-dir");
    let r = run(&plain, &[]);
    one_error(&r, "none of its 1 morph targets has an ARKit name");
    let r = run(&smile, &["--drive", "strings"]);
    one_error(&r, "--strings is needed");
    let Some(kit) = facecap_core::shared::shared_folder(
        "ict-facekit",
        &["generic_neutral_mesh.obj", "blendshapes.tar.gz"],
    ) else {
        return;
    };
    // The ICT head's own smile at the facecap-sparse landmarks.
    let strings = facecap_puppet::arkit::ict_strings(&kit, "facecap-sparse").unwrap();
    let head = facecap_puppet::arkit::IctHead::load(&kit).unwrap();
    let basis = facecap_puppet::arkit::ExpressionBasis::from_ict_head(&head, &strings).unwrap();
    let k = facecap_puppet::arkit::ARKIT_NAMES
        .iter()
        .position(|n| *n == "mouthSmileLeft")
        .unwrap();
    let mut w = vec![0.0; 52];
    w[k] = 0.8;
    write_frame(
        &n0,
        &basis.neutral.iter().map(|p| p / 2.0).collect::<Vec<_>>(),
    );
    write_frame(
        &n1,
        &basis
            .landmarks(&w)
            .iter()
            .map(|p| p / 2.0)
            .collect::<Vec<_>>(),
    );
    let r = run(&smile, &[]);
    assert!(r.success(), "{}", r.stderr);
    assert!(
        r.stderr.contains("1 ARKit targets of 2 drive the avatar") && r.stderr.contains("wink"),
        "{}",
        r.stderr
    );
    let cache = facecap_puppet::pc2::read_pc2(&pc2).unwrap();
    let rest: Vec<[f32; 3]> = (0..9)
        .map(|i| [(i % 3) as f32, (i / 3) as f32, 0.0])
        .collect();
    for (v, (a, b)) in cache.frames[0].iter().zip(&rest).enumerate() {
        assert!(
            (0..3).all(|c| (a[c] - b[c]).abs() < 1e-5),
            "frame 0 vertex {v}"
        );
    }
    // The smile's weight moves vertex 4 by w * 0.5 up; nothing else moves.
    let lifted = cache.frames[1][4][1] - rest[4][1];
    assert!(
        (0.3..=0.42).contains(&lifted),
        "vertex 4 rose by {lifted} (weight {})",
        lifted / 0.5
    );
    for v in (0..9).filter(|&v| v != 4) {
        let (a, b) = (cache.frames[1][v], rest[v]);
        assert!(
            (0..3).all(|c| (a[c] - b[c]).abs() < 1e-5),
            "vertex {v} moved"
        );
    }
}
