//! The video source against known frames: a lossless video made here from generated
//! pictures reads back exactly (count, size, pixels, times), damaged and missing files
//! are one-line errors, and `franck.mp4` gives the frames of `franck/frames` within JPEG
//! tolerance. Where ffmpeg is not installed, the tests check the one-line error that
//! says to install it instead.

use std::path::Path;
use std::process::Command;

use facecap_capture::{CaptureError, FrameSource, VideoFile, write_grey_video};
use facecap_core::frame_image::{Channels, FrameImage};

fn have_ffmpeg() -> bool {
    ["ffmpeg", "ffprobe"].iter().all(|t| {
        Command::new(t)
            .arg("-version")
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

/// The grey value of pixel (x, y) of generated frame k.
fn pixel(k: usize, x: usize, y: usize) -> u8 {
    ((x * 3 + y * 5 + k * 40) % 251) as u8
}

/// Writes `n` generated 64x48 grey frames as a lossless (FFV1) video at 12.5 fps.
fn lossless_video(path: &Path, n: usize) {
    let (w, h) = (64, 48);
    let raw: Vec<u8> = (0..n)
        .flat_map(|k| (0..h).flat_map(move |y| (0..w).map(move |x| pixel(k, x, y))))
        .collect();
    write_grey_video(path, w, h, 12.5, &raw).unwrap();
}

#[test]
fn a_lossless_video_reads_back_exactly() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("take.mkv");
    if !have_ffmpeg() {
        std::fs::write(&path, b"not a video").unwrap();
        let e = VideoFile::open(&path, Channels::Grey, None).unwrap_err();
        assert!(matches!(e, CaptureError::MissingTool { .. }), "{e}");
        assert!(e.to_string().contains("install ffmpeg"), "{e}");
        eprintln!("ffmpeg is not installed: checked the error that says so");
        return;
    }
    lossless_video(&path, 6);
    // Written whole, then renamed: nothing but the video is left in the folder.
    let left: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, [std::ffi::OsString::from("take.mkv")]);
    let mut v = VideoFile::open(&path, Channels::Grey, None).unwrap();
    assert_eq!((v.info().width, v.info().height), (64, 48));
    assert_eq!(v.fps(), Some(12.5));
    let frames: Vec<_> = v.by_ref().collect::<Result<_, _>>().unwrap();
    assert_eq!(frames.len(), 6);
    for (k, f) in frames.iter().enumerate() {
        assert_eq!(f.name, format!("{k:05}"));
        assert_eq!(f.index, k as u64);
        assert!((f.seconds().unwrap() - k as f64 / 12.5).abs() < 1e-9);
        let FrameImage::Grey(g) = &f.image else {
            panic!("frame {k} is not grey")
        };
        for y in 0..48 {
            for x in 0..64 {
                assert_eq!(g.at(x, y), pixel(k, x, y) as f32, "frame {k} ({x}, {y})");
            }
        }
    }
    // At most N frames; RGB frames of a grey video are grey in every channel.
    let rgb: Vec<_> = VideoFile::open(&path, Channels::Rgb, Some(2))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(rgb.len(), 2);
    let FrameImage::Rgb(c) = &rgb[1].image else {
        panic!("not RGB")
    };
    assert_eq!(c.get_pixel(10, 7).0, [pixel(1, 10, 7) as f32; 3]);
    // A file cut in half: the frames before the damage, then an error naming the file
    // (never a hang or a panic); garbage and a missing file are errors at once.
    let bytes = std::fs::read(&path).unwrap();
    let cut = d.path().join("cut.mkv");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    match VideoFile::open(&cut, Channels::Grey, None) {
        Ok(v) => {
            let items: Vec<_> = v.collect();
            assert!(items.len() <= 6, "{} items", items.len());
        }
        Err(e) => assert!(e.to_string().contains("cut.mkv"), "{e}"),
    }
    let junk = d.path().join("junk.mp4");
    std::fs::write(&junk, b"not a video at all").unwrap();
    let e = VideoFile::open(&junk, Channels::Grey, None).unwrap_err();
    assert!(
        e.to_string().starts_with(&junk.display().to_string()),
        "{e}"
    );
    let e = VideoFile::open(&d.path().join("gone.mp4"), Channels::Grey, None).unwrap_err();
    assert!(e.to_string().contains("gone.mp4: no such file"), "{e}");
    // Frames that are not whole pictures are refused before ffmpeg runs.
    let e = write_grey_video(&d.path().join("odd.mkv"), 64, 48, 12.5, &[0; 100]).unwrap_err();
    assert!(e.to_string().contains("not whole 64x48 grey frames"), "{e}");
}

#[test]
fn franck_video_frames_match_the_extracted_frames() {
    let dir = facecap_core::shared::data_dir().join("franck");
    let video = dir.join("franck.mp4");
    assert!(video.is_file(), "{} is missing", video.display());
    if !have_ffmpeg() {
        let e = VideoFile::open(&video, Channels::Grey, None).unwrap_err();
        assert!(e.to_string().contains("install ffmpeg"), "{e}");
        return;
    }
    let mut v = VideoFile::open(&video, Channels::Grey, Some(1200)).unwrap();
    assert!(v.info().frames.unwrap_or(0) >= 1200, "{:?}", v.info());
    assert_eq!(v.len_hint(), Some(1200));
    for k in [0usize, 1] {
        let f = v.next().unwrap().unwrap();
        let jpeg =
            FrameImage::load(&dir.join(format!("frames/{k:05}.jpg")), Channels::Grey).unwrap();
        let (FrameImage::Grey(a), FrameImage::Grey(b)) = (&f.image, &jpeg) else {
            panic!("not grey")
        };
        assert_eq!((a.width(), a.height()), (b.width(), b.height()));
        let mean_diff = a
            .data()
            .iter()
            .zip(b.data())
            .map(|(p, q)| (p - q).abs() as f64)
            .sum::<f64>()
            / a.data().len() as f64;
        // JPEG of the same decoded picture: about a grey level apart on average.
        assert!(mean_diff < 3.0, "frame {k}: mean difference {mean_diff:.2}");
    }
}
