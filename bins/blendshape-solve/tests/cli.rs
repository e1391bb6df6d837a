//! `blendshape-solve` end to end: control shapes made from the ICT-FaceKit head's own
//! landmarks at known ARKit weights come back as those weights, in CSV and JSON, from
//! files (with the tracker's `summary.csv`) and from a stream; lost frames are held or
//! rested; bad input fails with one line. Everything but the missing-kit message needs
//! `../shared/data/ict-facekit` (skipped with a message otherwise).

use facecap_cli::testing::{Ran, ran, ran_with_stdin};
use facecap_core::formats::stream::{StreamFrame, StreamWriter};
use facecap_core::shape::{Coordinates, Shape3};
use facecap_puppet::arkit::{ARKIT_NAMES, CSV_TAIL, ExpressionBasis, ict_strings};
use nalgebra::Vector3;
use std::path::{Path, PathBuf};
use std::process::Command;

fn exe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_blendshape-solve"))
}

fn ict() -> Option<PathBuf> {
    facecap_core::shared::shared_folder(
        "ict-facekit",
        &["generic_neutral_mesh.obj", "blendshapes.tar.gz"],
    )
}

fn weight_index(name: &str) -> usize {
    ARKIT_NAMES
        .iter()
        .position(|n| *n == name)
        .expect("ARKit name")
}

/// The ICT head's landmarks at `weights` (name, value) as an `.asf3d`-style control shape
/// of a 640x480 image: centimetres to 10 px, y down, z away from the camera, the head
/// turned by `yaw` radians.
fn control_shape(basis: &ExpressionBasis, weights: &[(&str, f64)], yaw: f64) -> Shape3 {
    let mut w = vec![0.0; basis.len()];
    for (n, v) in weights {
        w[weight_index(n)] = *v;
    }
    let r = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), yaw);
    let pts = basis
        .landmarks(&w)
        .iter()
        .map(|p| {
            let q = r * p * 10.0;
            Vector3::new((320.0 + q.x) / 640.0, (240.0 - q.y) / 480.0, -q.z)
        })
        .collect();
    Shape3::from_points(pts, Coordinates::Relative)
}

fn basis(dir: &Path) -> ExpressionBasis {
    let strings = ict_strings(dir, "facecap-sparse").expect("strings");
    ExpressionBasis::from_ict(dir, &strings).expect("basis")
}

/// A frame of a test take: name, ARKit weights, head yaw (radians).
type TakeFrame = (&'static str, &'static [(&'static str, f64)], f64);

/// The take the tests solve: neutral, a smile, a lost frame, a jaw drop.
const TAKE: [TakeFrame; 4] = [
    ("f0", &[], 0.0),
    (
        "f1",
        &[("mouthSmileLeft", 0.8), ("mouthSmileRight", 0.8)],
        0.1,
    ),
    ("f2", &[("jawOpen", 0.9)], 0.0),
    ("f3", &[("jawOpen", 0.6)], -0.1),
];

fn write_take(dir: &Path, basis: &ExpressionBasis) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut summary = String::from(facecap_core::formats::summary::HEADER);
    summary.push('\n');
    for (name, w, yaw) in TAKE {
        let p = dir.join(format!("{name}.asf3d"));
        facecap_core::formats::write_shape(&p, &control_shape(basis, w, yaw)).expect("shape");
        let status = if name == "f2" { "lost" } else { "converged" };
        summary.push_str(&format!("{name},5,0.1,{status},1.0,1.0,2.0,track,-\n"));
        files.push(p);
    }
    std::fs::write(dir.join("summary.csv"), summary).expect("summary");
    files
}

fn rows(csv: &str) -> Vec<Vec<String>> {
    csv.lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

fn weight(row: &[String], name: &str) -> f64 {
    row[2 + weight_index(name)].parse().expect("weight")
}

fn solve_files(dir: &Path, files: &[PathBuf], extra: &[&str]) -> (Ran, String) {
    let csv = dir.join("take.csv");
    let r = ran(exe()
        .arg("--ict-dir")
        .arg(ict().expect("kit"))
        .arg("--csv")
        .arg(&csv)
        .args(extra)
        .args(files));
    let text = std::fs::read_to_string(&csv).unwrap_or_default();
    (r, text)
}

#[test]
fn known_weights_come_back_and_a_lost_frame_holds_the_last_found_one() {
    let Some(kit) = ict() else { return };
    let tmp = tempfile::tempdir().expect("tmp");
    let b = basis(&kit);
    let files = write_take(tmp.path(), &b);
    let (r, csv) = solve_files(
        tmp.path(),
        &files,
        &["--temporal", "0", "--ease-frames", "0"],
    );
    assert!(r.success(), "{}", r.stderr);
    assert!(
        r.stderr
            .contains("cannot see cheekSquintLeft, cheekSquintRight, tongueOut"),
        "{}",
        r.stderr
    );
    let t = rows(&csv);
    let mut header = vec!["frame".to_string(), "status".into()];
    header.extend(ARKIT_NAMES.iter().map(|s| s.to_string()));
    header.extend(CSV_TAIL.iter().map(|s| s.to_string()));
    assert_eq!(t[0], header);
    assert_eq!(t.len(), 5);
    // The neutral: nothing.
    assert!(
        t[1][2..54].iter().all(|v| v.parse::<f64>().unwrap() < 0.05),
        "{:?}",
        t[1]
    );
    // The smile, turned 0.1 rad (5.7°) towards +x.
    for n in ["mouthSmileLeft", "mouthSmileRight"] {
        assert!((weight(&t[2], n) - 0.8).abs() < 0.1, "{n}: {:?}", t[2]);
    }
    let yaw: f64 = t[2][54].parse().unwrap();
    assert!((yaw - 5.73).abs() < 0.3, "yaw {yaw}");
    // The lost frame holds the smile, not the jaw drop it shows.
    assert_eq!(t[3][1], "lost");
    // (weights and head angles; its residual is 0: it was not solved)
    assert_eq!(t[3][2..57], t[2][2..57]);
    assert_eq!(t[3][57], "0.00000");
    assert!((weight(&t[4], "jawOpen") - 0.6).abs() < 0.1, "{:?}", t[4]);
    // Easing back (the default, 3 frames): the found frame after the lost one is a
    // quarter of the way from the held smile to its jaw drop.
    let (_, eased) = solve_files(tmp.path(), &files, &["--temporal", "0"]);
    let e = rows(&eased);
    let (held, own) = (weight(&t[3], "jawOpen"), weight(&t[4], "jawOpen"));
    let want = held + 0.25 * (own - held);
    assert!((weight(&e[4], "jawOpen") - want).abs() < 2e-4, "{:?}", e[4]);
    let smile = weight(&t[3], "mouthSmileLeft");
    assert!(
        (weight(&e[4], "mouthSmileLeft") - 0.75 * smile - 0.25 * weight(&t[4], "mouthSmileLeft"))
            .abs()
            < 2e-4
    );

    // --lost rest: every weight 0; --lost pose: the jaw drop.
    let (_, csv) = solve_files(
        tmp.path(),
        &files,
        &["--temporal", "0", "--lost", "rest", "--ease-frames", "0"],
    );
    let t = rows(&csv);
    assert!(t[3][2..54].iter().all(|v| v == "0.0000"), "{:?}", t[3]);
    let (_, csv) = solve_files(
        tmp.path(),
        &files,
        &["--temporal", "0", "--lost", "pose", "--ease-frames", "0"],
    );
    assert!((weight(&rows(&csv)[3], "jawOpen") - 0.9).abs() < 0.1);
    // The .glb: the ICT head's 52 ARKit targets, keyed at --fps with the CSV's weights.
    let glb = tmp.path().join("take.glb");
    let r = ran(exe()
        .arg("--ict-dir")
        .arg(&kit)
        .arg("--temporal")
        .arg("0")
        .arg("--fps")
        .arg("10")
        .arg("--glb")
        .arg(&glb)
        .arg("-q")
        .args(&files));
    assert!(r.success(), "{}", r.stderr);
    let (json, _) =
        facecap_puppet::gltf::read_glb(&std::fs::read(&glb).expect("glb")).expect("glb reads");
    assert_eq!(
        json["meshes"][0]["extras"]["targetNames"],
        serde_json::json!(ARKIT_NAMES.to_vec())
    );
    let anim = &json["animations"][0];
    let times = &json["accessors"][anim["samplers"][0]["input"].as_u64().unwrap() as usize];
    assert_eq!(times["count"], 4);
    assert!(
        (times["max"][0].as_f64().unwrap() - 0.3).abs() < 1e-6,
        "{times}"
    );
    assert_eq!(anim["channels"][1]["target"]["path"], "rotation");

    // A gain doubles the smile (and clamps at 1).
    let (_, csv) = solve_files(
        tmp.path(),
        &files,
        &["--temporal", "0", "--gain", "mouthSmileLeft=2"],
    );
    assert_eq!(weight(&rows(&csv)[2], "mouthSmileLeft"), 1.0);
}

#[test]
fn a_stream_gives_the_same_weights_as_files_and_json_lists_what_is_unobserved() {
    let Some(kit) = ict() else { return };
    let tmp = tempfile::tempdir().expect("tmp");
    let b = basis(&kit);
    let files = write_take(tmp.path(), &b);
    let (_, from_files) = solve_files(tmp.path(), &files, &[]);
    let mut stream = Vec::new();
    {
        let mut w = StreamWriter::new(&mut stream, 36, Some("facecap-sparse")).expect("header");
        for (name, weights, yaw) in TAKE {
            let lost = name == "f2";
            w.frame(
                &StreamFrame {
                    name: name.into(),
                    status: if lost { "lost" } else { "converged" }.into(),
                    reason: lost.then(|| "no-face".into()),
                    error: 0.1,
                    shape: control_shape(&b, weights, yaw),
                    size: Some((640, 480)),
                    time: None,
                },
                640,
                480,
            )
            .expect("frame");
        }
    }
    let json = tmp.path().join("take.json");
    let csv = tmp.path().join("stream.csv");
    let r = ran_with_stdin(
        exe()
            .arg("--ict-dir")
            .arg(&kit)
            .arg("--stdin")
            .arg("--csv")
            .arg(&csv)
            .arg("--json")
            .arg(&json)
            .arg("-q"),
        &stream,
    );
    assert!(r.success(), "{}", r.stderr);
    assert!(r.stderr.is_empty(), "-q: {}", r.stderr);
    assert_eq!(std::fs::read_to_string(&csv).expect("csv"), from_files);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parses");
    assert_eq!(v["shapes"].as_array().map(Vec::len), Some(52));
    assert_eq!(
        v["unobserved"],
        serde_json::json!(["cheekSquintLeft", "cheekSquintRight", "tongueOut"])
    );
    assert_eq!(v["frames"][2]["lost"], true);
}

#[test]
fn bad_input_fails_in_one_line_naming_what_is_wrong() {
    let tmp = tempfile::tempdir().expect("tmp");
    let missing = tmp.path().join("no-kit");
    let shape = tmp.path().join("a.asf3d");
    let pts = (0..36)
        .map(|i| Vector3::new(0.3 + 0.01 * i as f64, 0.5, 0.0))
        .collect();
    facecap_core::formats::write_shape(&shape, &Shape3::from_points(pts, Coordinates::Relative))
        .expect("shape");
    let csv = tmp.path().join("out.csv");
    // No ICT kit: says what to get and where to point.
    let r = ran(exe()
        .arg("--ict-dir")
        .arg(&missing)
        .arg("--csv")
        .arg(&csv)
        .arg(&shape));
    assert_eq!(r.code, Some(facecap_cli::EXIT_ERROR as i32));
    assert_eq!(r.stderr.trim().lines().count(), 1, "{}", r.stderr);
    assert!(
        r.stderr.contains("ICT-FaceKit") && r.stderr.contains("--ict-dir"),
        "{}",
        r.stderr
    );
    // Nothing to do; no input.
    let r = ran(exe().arg(&shape));
    assert!(r.stderr.contains("nothing to do"), "{}", r.stderr);
    let r = ran(exe().arg("--csv").arg(&csv));
    assert!(r.stderr.contains("FRAMES"), "{}", r.stderr);
    assert!(!csv.exists());

    let Some(kit) = ict() else { return };
    // A missing frame, a frame of the wrong size, a NaN, a bad gain, a bad summary.
    let b = basis(&kit);
    let files = write_take(tmp.path(), &b);
    let run = |args: &[&std::ffi::OsStr]| {
        ran(exe()
            .arg("--ict-dir")
            .arg(&kit)
            .arg("--csv")
            .arg(&csv)
            .arg("-q")
            .args(args))
    };
    let one_line = |r: &Ran, what: &str| {
        assert!(r.stderr.contains(what), "{}", r.stderr);
        assert_eq!(r.code, Some(facecap_cli::EXIT_ERROR as i32), "{}", r.stderr);
        assert_eq!(r.stderr.trim().lines().count(), 1, "{}", r.stderr);
    };
    let gone = tmp.path().join("gone.asf3d");
    one_line(
        &run(&[files[0].as_os_str(), gone.as_os_str()]),
        "gone.asf3d",
    );
    let short = tmp.path().join("short.asf3d");
    let pts: Vec<Vector3<f64>> = (0..30)
        .map(|i| Vector3::new(0.01 * i as f64, 0.5, 0.0))
        .collect();
    facecap_core::formats::write_shape(&short, &Shape3::from_points(pts, Coordinates::Relative))
        .expect("shape");
    let r = run(&[files[0].as_os_str(), short.as_os_str()]);
    one_line(&r, "frame short");
    assert!(r.stderr.contains("30"), "{}", r.stderr);
    let nan = tmp.path().join("nan.asf3d");
    let text = std::fs::read_to_string(&files[1]).expect("shape text");
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let at = lines
        .iter()
        .position(|l| l.starts_with("0\t"))
        .expect("a point line");
    let mut f: Vec<String> = lines[at + 3].split('\t').map(str::to_string).collect();
    f[4] = "NaN".into();
    lines[at + 3] = f.join("\t");
    std::fs::write(&nan, lines.join("\n")).expect("NaN shape");
    one_line(&run(&[files[0].as_os_str(), nan.as_os_str()]), "nan");
    one_line(
        &run(&[
            std::ffi::OsStr::new("--gain"),
            std::ffi::OsStr::new("smile=2"),
            files[0].as_os_str(),
        ]),
        "no shape named 'smile'",
    );
    std::fs::write(tmp.path().join("summary.csv"), "frame,x\n").expect("summary");
    one_line(&run(&[files[0].as_os_str()]), "summary.csv");
    assert!(!csv.exists(), "no output after a failure");
}

/// The header of a Live Link Face recording, as the app writes it (the 52 shapes in the
/// app's order, the head's and eyes' angles; `BlendShapeCount` 61).
const LIVE_LINK_HEADER: &str = "Timecode,BlendShapeCount,EyeBlinkLeft,EyeLookDownLeft,EyeLookInLeft,EyeLookOutLeft,EyeLookUpLeft,EyeSquintLeft,EyeWideLeft,EyeBlinkRight,EyeLookDownRight,EyeLookInRight,EyeLookOutRight,EyeLookUpRight,EyeSquintRight,EyeWideRight,JawForward,JawRight,JawLeft,JawOpen,MouthClose,MouthFunnel,MouthPucker,MouthRight,MouthLeft,MouthSmileLeft,MouthSmileRight,MouthFrownLeft,MouthFrownRight,MouthDimpleLeft,MouthDimpleRight,MouthStretchLeft,MouthStretchRight,MouthRollLower,MouthRollUpper,MouthShrugLower,MouthShrugUpper,MouthPressLeft,MouthPressRight,MouthLowerDownLeft,MouthLowerDownRight,MouthUpperUpLeft,MouthUpperUpRight,BrowDownLeft,BrowDownRight,BrowInnerUp,BrowOuterUpLeft,BrowOuterUpRight,CheekPuff,CheekSquintLeft,CheekSquintRight,NoseSneerLeft,NoseSneerRight,TongueOut,HeadYaw,HeadPitch,HeadRoll,LeftEyeYaw,LeftEyePitch,LeftEyeRoll,RightEyeYaw,RightEyePitch,RightEyeRoll";

#[test]
fn live_link_timecodes_count_frames_within_the_second() {
    use facecap_puppet::arkit::live_link_timecode;
    assert_eq!(live_link_timecode(0.0, 30.0), "00:00:00:00.000");
    assert_eq!(live_link_timecode(61.5, 30.0), "00:01:01:15.000");
    assert_eq!(live_link_timecode(3725.0 + 0.02, 25.0), "01:02:05:00.500");
    // Frame i at i / fps, as the take's clock makes them: never a thousandth short.
    for fps in [24.0, 25.0, 30.0, 60.0] {
        for i in 0..2000u64 {
            let per = fps as u64;
            let want = format!(
                "00:{:02}:{:02}:{:02}.000",
                (i / per) / 60,
                (i / per) % 60,
                i % per
            );
            assert_eq!(
                live_link_timecode(i as f64 / fps, fps),
                want,
                "frame {i} at {fps}"
            );
        }
    }
    // 29.97 fps: the seconds follow the clock.
    assert_eq!(&live_link_timecode(10.01, 29.97)[..8], "00:00:10");
}

#[test]
fn the_live_link_csv_has_the_apps_header_and_the_weights_and_vmc_packets_decode_to_them() {
    let Some(kit) = ict() else { return };
    let tmp = tempfile::tempdir().expect("tmp");
    let b = basis(&kit);
    let files = write_take(tmp.path(), &b);
    let (_, csv) = solve_files(tmp.path(), &files, &[]);
    let table = rows(&csv);
    let ll = tmp.path().join("take.livelink.csv");
    let receiver = std::net::UdpSocket::bind("127.0.0.1:0").expect("socket");
    receiver
        .set_read_timeout(Some(std::time::Duration::from_secs(20)))
        .expect("timeout");
    let port = receiver.local_addr().expect("address").port();
    let r = ran(exe()
        .arg("--ict-dir")
        .arg(&kit)
        .arg("--fps")
        .arg("10")
        .arg("--live-link")
        .arg(&ll)
        .arg("--vmc")
        .arg(format!("127.0.0.1:{port}"))
        .arg("-q")
        .args(&files));
    assert!(r.success(), "{}", r.stderr);
    // Live Link: the app's header, 61 values a row after the timecode and the count.
    let text = std::fs::read_to_string(&ll).expect("live link csv");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], LIVE_LINK_HEADER);
    assert_eq!(lines.len(), 5);
    let header: Vec<&str> = lines[0].split(',').collect();
    for (k, line) in lines[1..].iter().enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), 63);
        assert_eq!(f[0], format!("00:00:00:{k:02}.000"));
        assert_eq!(f[1], "61");
        // Every shape column equals the CSV's weight of the same ARKit name.
        for (c, v) in header.iter().zip(&f).skip(2).take(52) {
            let arkit = format!("{}{}", c[..1].to_lowercase(), &c[1..]);
            let want = weight(&table[k + 1], &arkit);
            let got: f64 = v.parse().expect("number");
            assert!((got - want).abs() < 1e-4, "{c}: {got} against {want}");
        }
        for (c, name) in [(54, "HeadYaw"), (55, "HeadPitch"), (56, "HeadRoll")] {
            let got: f64 = f[c].parse().unwrap();
            let want: f64 = table[k + 1][c].parse::<f64>().unwrap().to_radians();
            assert!((got - want).abs() < 1e-5, "{name} {got} against {want}");
        }
    }
    // VMC: one bundle a frame: 52 Blend/Val, Apply, the head's bone.
    let mut buf = vec![0u8; 65536];
    for k in 0..4 {
        let n = receiver.recv(&mut buf).expect("a VMC packet");
        let (_, packet) = rosc::decoder::decode_udp(&buf[..n]).expect("OSC");
        let rosc::OscPacket::Bundle(bundle) = packet else {
            panic!("frame {k}: not a bundle")
        };
        assert_eq!(bundle.content.len(), 54);
        for (i, p) in bundle.content.iter().enumerate() {
            let rosc::OscPacket::Message(m) = p else {
                panic!("a nested bundle")
            };
            match i {
                0..52 => {
                    assert_eq!(m.addr, "/VMC/Ext/Blend/Val");
                    let (rosc::OscType::String(name), rosc::OscType::Float(v)) =
                        (&m.args[0], &m.args[1])
                    else {
                        panic!("{m:?}")
                    };
                    assert_eq!(name, ARKIT_NAMES[i]);
                    let want = weight(&table[k + 1], name);
                    assert!(
                        (*v as f64 - want).abs() < 1e-4,
                        "frame {k} {name}: {v} against {want}"
                    );
                }
                52 => assert_eq!(m.addr, "/VMC/Ext/Blend/Apply"),
                _ => {
                    assert_eq!(m.addr, "/VMC/Ext/Bone/Pos");
                    assert_eq!(m.args[0], rosc::OscType::String("Head".into()));
                    assert_eq!(m.args.len(), 8);
                    // The CSV's head angles in the avatar's Unity axes: (x, -y, -z, w).
                    let angles = [54, 55, 56].map(|c| table[k + 1][c].parse::<f64>().unwrap());
                    let q = facecap_puppet::arkit::rotation_from_yaw_pitch_roll(angles).coords;
                    let want = [q.x, -q.y, -q.z, q.w];
                    for (a, w) in m.args[4..].iter().zip(want) {
                        let rosc::OscType::Float(a) = a else {
                            panic!("{m:?}")
                        };
                        assert!(
                            (*a as f64 - w).abs() < 1e-3,
                            "frame {k}: {:?} against {want:?}",
                            &m.args[4..]
                        );
                    }
                }
            }
        }
    }
}

/// With `--stdin --vmc`, each frame goes out as it arrives: the receiver has the first
/// frames while the stream is still open (a live `aam-track --stdout` pipeline).
#[test]
fn a_live_stream_is_sent_frame_by_frame_before_it_ends() {
    use std::io::Write;
    let Some(kit) = ict() else { return };
    let b = basis(&kit);
    let receiver = std::net::UdpSocket::bind("127.0.0.1:0").expect("socket");
    receiver
        .set_read_timeout(Some(std::time::Duration::from_secs(30)))
        .expect("timeout");
    let port = receiver.local_addr().expect("address").port();
    let mut child = exe()
        .arg("--ict-dir")
        .arg(&kit)
        .arg("--stdin")
        .arg("--vmc")
        .arg(format!("127.0.0.1:{port}"))
        .arg("-q")
        .stdin(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("starts");
    let mut stdin = child.stdin.take().expect("stdin");
    let frame = |name: &str, weights: &[(&str, f64)]| StreamFrame {
        name: name.into(),
        status: "converged".into(),
        reason: None,
        error: 0.1,
        shape: control_shape(&b, weights, 0.0),
        size: Some((640, 480)),
        time: None,
    };
    {
        let mut w = StreamWriter::new(&mut stdin, 36, Some("facecap-sparse")).expect("header");
        w.frame(&frame("a", &[]), 640, 480).expect("frame");
        w.frame(&frame("b", &[("jawOpen", 0.7)]), 640, 480)
            .expect("frame");
    }
    stdin.flush().expect("flush");
    let mut buf = vec![0u8; 65536];
    let mut jaw = Vec::new();
    for _ in 0..2 {
        let n = receiver
            .recv(&mut buf)
            .expect("a packet while the stream is open");
        let (_, rosc::OscPacket::Bundle(bundle)) =
            rosc::decoder::decode_udp(&buf[..n]).expect("OSC")
        else {
            panic!("not a bundle")
        };
        let rosc::OscPacket::Message(m) = &bundle.content[weight_index("jawOpen")] else {
            panic!("not a message")
        };
        let rosc::OscType::Float(v) = m.args[1] else {
            panic!("{m:?}")
        };
        jaw.push(v);
    }
    assert!(
        child.try_wait().expect("status").is_none(),
        "still running: the stream is open"
    );
    assert!(
        jaw[0] < 0.05 && (jaw[1] - 0.7).abs() < 0.1,
        "jawOpen {jaw:?}"
    );
    drop(stdin);
    let out = child.wait_with_output().expect("ends");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
