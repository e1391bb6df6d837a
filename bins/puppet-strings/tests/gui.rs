//! The string editor's window driven by simulated input (`egui_kittest`): clicking the
//! sample puppet's landmark vertices in the scheme's order and pressing Save writes its
//! strings file; `M` mirrors a left string onto the right; Ctrl+Z undoes an edit and
//! saving again gives the same bytes; an incomplete save says what is missing and
//! writes nothing. The mesh is drawn by the puppet renderer (lavapipe or the CPU).

use std::path::PathBuf;

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use facecap_core::scheme::Scheme;
use facecap_mesh::TriMesh;
use facecap_puppet::Strings;
use facecap_puppet::editor::StringEditor;
use puppet_strings::App;

fn puppet_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/puppet"))
}

fn harness(out: PathBuf) -> (Harness<'static, App>, Strings) {
    unsafe_xdg();
    let mesh = TriMesh::load_obj(puppet_dir().join("head.obj")).unwrap();
    let want = Strings::read(puppet_dir().join("head.strings")).unwrap();
    let mut editor = StringEditor::new(mesh, Scheme::builtin("facecap-sparse").unwrap());
    editor.skip_eyes_and_teeth();
    let app = App::new(editor, out, Some("head.obj".into()), Vec::new());
    let mut h = Harness::builder()
        .with_size(egui::vec2(1000.0, 700.0))
        .build_ui_state(|ui, app: &mut App| app.show(ui), app);
    h.run();
    (h, want)
}

/// lavapipe wants a private runtime folder.
fn unsafe_xdg() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let d = std::env::temp_dir().join(format!("facecap-xdg-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&d);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o700));
        }
        // SAFETY: set before any thread of this test reads the environment.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", d) };
    }
}

/// A left click (press and release) at `pos`.
fn click(h: &mut Harness<'_, App>, pos: egui::Pos2) {
    h.hover_at(pos);
    h.event(egui::Event::PointerButton {
        pos,
        button: egui::PointerButton::Primary,
        pressed: true,
        modifiers: egui::Modifiers::NONE,
    });
    h.event(egui::Event::PointerButton {
        pos,
        button: egui::PointerButton::Primary,
        pressed: false,
        modifiers: egui::Modifiers::NONE,
    });
    h.run();
}

/// Clicks landmark `i`'s vertex of `want` where the view shows it.
fn click_vertex(h: &mut Harness<'_, App>, v: u32) {
    let p = h.state().editor.mesh().positions[v as usize];
    let pos = h.state().project(&p).expect("in view");
    click(h, pos);
}

#[test]
fn clicking_the_landmarks_in_order_and_saving_writes_the_strings() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("head.strings");
    let (mut h, want) = harness(out.clone());
    assert!(h.state().view_rect.is_some());
    for (i, &v) in want.vertices.iter().enumerate() {
        assert_eq!(h.state().editor.current(), i);
        click_vertex(&mut h, v);
        assert_eq!(
            h.state().editor.tied()[i],
            Some(v),
            "{}: {}",
            h.state().editor.name(i),
            h.state().message
        );
    }
    h.get_by_label("Save").click();
    h.run();
    assert!(
        h.state().message.starts_with("saved"),
        "{}",
        h.state().message
    );
    let got = Strings::read(&out).unwrap();
    assert_eq!(got.vertices, want.vertices);
    assert_eq!(got.mesh.as_deref(), Some("head.obj"));
    assert!(!h.state().editor.is_dirty());

    // Ctrl+Z undoes the last string; Save refuses and names it; redo and save again
    // give the same bytes.
    let bytes = std::fs::read(&out).unwrap();
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.run();
    assert_eq!(h.state().editor.done(), 35);
    h.get_by_label("Save").click();
    h.run();
    assert!(
        h.state().message.contains("lower_lip_inner_right"),
        "{}",
        h.state().message
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        bytes,
        "a refused save leaves the file"
    );
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Y);
    h.run();
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::S);
    h.run();
    assert_eq!(std::fs::read(&out).unwrap(), bytes);
}

#[test]
fn mirroring_from_the_keyboard_and_reselecting_from_the_list() {
    let dir = tempfile::tempdir().unwrap();
    let (mut h, want) = harness(dir.path().join("x.strings"));
    let scheme = Scheme::builtin("facecap-sparse").unwrap();
    let left = scheme.index_of("left_eye_outer").unwrap();
    let right = scheme.index_of("right_eye_outer").unwrap();
    // Make the left eye's outer corner current from the list and click it.
    h.get_by_label(&format!("{left:>2} left_eye_outer -"))
        .click();
    h.run();
    assert_eq!(h.state().editor.current(), left);
    click_vertex(&mut h, want.vertices[left]);
    assert_eq!(h.state().editor.tied()[left], Some(want.vertices[left]));
    // Then the right one by mirroring (M).
    h.get_by_label(&format!("{right:>2} right_eye_outer -"))
        .click();
    h.run();
    h.key_press(egui::Key::M);
    h.run();
    assert_eq!(
        h.state().editor.tied()[right],
        Some(want.vertices[right]),
        "{}",
        h.state().message
    );
    // Every right-side string by mirroring its left partner from the window (made
    // current, then M; the list is scrolled, so it is selected in the state):
    // data/puppet/head.strings' right-side vertices.
    let partner = scheme.mirror().unwrap();
    let mut mirrored = 0;
    for (i, &j) in partner.iter().enumerate() {
        let name = scheme.point_name(i).unwrap().to_string();
        if j == i || !name.contains("right") || i == right {
            continue;
        }
        h.state_mut().editor.tie(j, want.vertices[j]).unwrap();
        h.run();
        h.state_mut().editor.select(i).unwrap();
        h.run();
        h.key_press(egui::Key::M);
        h.run();
        assert_eq!(
            h.state().editor.tied()[i],
            Some(want.vertices[i]),
            "{name}: {}",
            h.state().message
        );
        mirrored += 1;
    }
    assert!(mirrored >= 14, "{mirrored} right-side strings mirrored");
    // A click beside the head hits nothing and changes nothing.
    let r = h.state().view_rect.unwrap();
    let before = h.state().editor.tied().to_vec();
    click(&mut h, r.min + egui::vec2(5.0, 5.0));
    assert_eq!(h.state().editor.tied(), &before[..]);
    assert_eq!(h.state().message, "no mesh there");
}

/// With preview frames, the puppet is posed by the current strings: a frame whose lower
/// lip is lower than the first's opens the puppet's mouth; without every string tied the
/// preview says so and shows the rest mesh.
#[test]
fn the_preview_poses_the_puppet_by_the_current_strings() {
    unsafe_xdg();
    let mesh = TriMesh::load_obj(puppet_dir().join("head.obj")).unwrap();
    let want = Strings::read(puppet_dir().join("head.strings")).unwrap();
    let scheme = Scheme::builtin("facecap-sparse").unwrap();
    let lm: Vec<nalgebra::Vector3<f64>> = want
        .vertices
        .iter()
        .map(|&v| mesh.positions[v as usize])
        .collect();
    // Puppet axes to .asf3d conventions (x, y relative to 640x480, y down, z away).
    let shape = |pts: &[nalgebra::Vector3<f64>]| {
        facecap_core::shape::Shape3::from_points(
            pts.iter()
                .map(|p| nalgebra::Vector3::new(p.x / 640.0, -p.y / 480.0, -p.z))
                .collect(),
            facecap_core::shape::Coordinates::Relative,
        )
    };
    let mut open = lm.clone();
    for &i in scheme.lower_lip().unwrap() {
        if !scheme.mouth_corners().unwrap().contains(&i) {
            open[i].y -= 8.0;
        }
    }
    let frames = vec![
        ("rest".to_string(), shape(&lm), (640.0, 480.0)),
        ("open".to_string(), shape(&open), (640.0, 480.0)),
    ];
    let mut editor = StringEditor::new(mesh.clone(), scheme.clone());
    editor.skip_eyes_and_teeth();
    let app = App::new(editor, PathBuf::from("unused"), None, frames);
    let mut h = Harness::builder()
        .with_size(egui::vec2(1000.0, 700.0))
        .build_ui_state(|ui, app: &mut App| app.show(ui), app);
    h.run();
    // No strings yet: no preview.
    h.get_by_label("Preview frames").click();
    h.run();
    assert!(h.state().posed().is_none());
    assert!(
        h.state().message.starts_with("no preview"),
        "{}",
        h.state().message
    );
    for (i, &v) in want.vertices.iter().enumerate() {
        h.state_mut().editor.tie(i, v).unwrap();
    }
    h.state_mut().set_preview(Some(1));
    h.run();
    let posed = h.state().posed().expect("posed").to_vec();
    // What puppet-render does with these strings and frames (RBF, similarity alignment
    // of each frame to the first over all landmarks).
    let puppet = facecap_puppet::Puppet::bind(
        mesh.clone(),
        want.clone(),
        Some(&scheme),
        facecap_puppet::DeformKind::Rbf(Default::default()),
    )
    .unwrap();
    let animator = facecap_puppet::Animator::with_alignment(
        &puppet.l_base,
        &facecap_puppet::to_puppet_axes(&shape(&lm), 640.0, 480.0),
        facecap_core::procrustes::FitKind::Similarity,
        None,
    )
    .unwrap();
    let t = animator
        .translations(&facecap_puppet::to_puppet_axes(&shape(&open), 640.0, 480.0))
        .unwrap();
    let expected = puppet.pose(&t).unwrap();
    let worst = posed
        .iter()
        .zip(&expected)
        .map(|(a, b)| (nalgebra::Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64) - b).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-3, "{worst} mm from puppet-render's pose");
    // The alignment takes up part of the 8 mm: the lip still drops by more than half.
    let centre = scheme.index_of("lower_lip_outer_centre").unwrap();
    let v = want.vertices[centre] as usize;
    let drop = mesh.positions[v].y - posed[v][1] as f64;
    assert!(drop > 4.0, "the lower lip dropped {drop} mm");
}

/// A synthetic expression previewed with the sample strings moves the puppet as the
/// expression does: happiness raises and widens the mouth corners; the editor's window
/// with the preview on matches its checked-in snapshot (wgpu on lavapipe; skipped with a
/// note where no graphics adapter exists).
#[test]
fn a_synthetic_expression_poses_the_puppet_and_the_window_matches_its_snapshot() {
    unsafe_xdg();
    let mesh = TriMesh::load_obj(puppet_dir().join("head.obj")).unwrap();
    let want = Strings::read(puppet_dir().join("head.strings")).unwrap();
    let scheme = Scheme::builtin("facecap-sparse").unwrap();
    let frames = puppet_strings::synthetic_frames(
        &scheme,
        &[facecap_synth::expression::Expression::Happiness],
    )
    .unwrap();
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[0].0, "neutral");
    let editor = StringEditor::with_strings(mesh.clone(), scheme.clone(), &want).unwrap();
    let app = App::new(editor, PathBuf::from("unused"), None, frames);
    let gpu =
        facecap_render::Renderer::offscreen(16, 16, 1, facecap_render::BackendChoice::Gpu).is_ok();
    let mut b = Harness::builder().with_size(egui::vec2(900.0, 600.0));
    if gpu {
        b = b.wgpu();
    }
    let mut h = b.build_ui_state(|ui, app: &mut App| app.show(ui), app);
    h.run();
    h.state_mut().set_preview(Some(1));
    h.run();
    let posed = h.state().posed().expect("posed").to_vec();
    let [l, r] = scheme.mouth_corners().unwrap();
    let (vl, vr) = (want.vertices[l] as usize, want.vertices[r] as usize);
    let rise = |v: usize| posed[v][1] as f64 - mesh.positions[v].y;
    assert!(
        rise(vl) > 1.0 && rise(vr) > 1.0,
        "corners rose {} and {} mm",
        rise(vl),
        rise(vr)
    );
    let width = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs();
    let rest = width([mesh.positions[vl].x, 0.0], [mesh.positions[vr].x, 0.0]);
    let smile = width([posed[vl][0] as f64, 0.0], [posed[vr][0] as f64, 0.0]);
    assert!(smile > rest + 1.0, "mouth width {rest} -> {smile} mm");
    if gpu {
        h.state_mut().message = "preview: happiness".into();
        h.run();
        h.snapshot_options(
            "puppet-strings-preview",
            &egui_kittest::SnapshotOptions::new().max_failed_pixels(100),
        );
    } else {
        eprintln!(
            "snapshot skipped: no graphics adapter (apt-get install mesa-vulkan-drivers libvulkan1)"
        );
    }
}

/// The ICT head (from ../shared; skipped with a note without it), through the window:
/// clicking where each string of `ict-facekit.strings` is drawn ties that vertex, or one
/// within 0.1 mm of it (the lips' coincident pairs, and the eyelid margins' vertex pairs
/// 0.06 mm apart, a fifth of a screen pixel at this zoom: the window cannot tell them
/// apart and either pulls the same skin); a click over a vertex at the back of the head
/// ties the face in front of it.
#[test]
fn clicking_the_ict_heads_landmarks_in_the_window_ties_the_strings_files_vertices() {
    unsafe_xdg();
    let Some(obj) = facecap_core::shared::shared_path("ict-facekit/generic_neutral_mesh.obj")
    else {
        eprintln!("skipped: ../shared/data/ict-facekit is missing");
        return;
    };
    let mut mesh = TriMesh::load_obj(&obj).unwrap();
    facecap_puppet::arkit::hide_ict_shells(&mut mesh);
    let want = Strings::read(puppet_dir().join("ict-facekit.strings")).unwrap();
    let mut editor = StringEditor::new(mesh.clone(), Scheme::builtin("facecap-sparse").unwrap());
    editor.skip_eyes_and_teeth();
    let app = App::new(editor, PathBuf::from("unused"), None, Vec::new());
    let mut h = Harness::builder()
        .with_size(egui::vec2(1000.0, 700.0))
        .build_ui_state(|ui, app: &mut App| app.show(ui), app);
    h.run();
    // Framed on the whole head: frame on the face (as F does once strings exist).
    for (i, &v) in want.vertices.iter().enumerate() {
        h.state_mut().editor.tie(i, v).unwrap();
    }
    h.state_mut().frame_view();
    h.run();
    for i in 0..want.vertices.len() {
        h.state_mut().editor.clear(i).unwrap();
    }
    h.state_mut().editor.select(0).unwrap();
    h.run();
    let mut same = 0;
    for (i, &v) in want.vertices.iter().enumerate() {
        assert_eq!(h.state().editor.current(), i);
        click_vertex(&mut h, v);
        let got = h.state().editor.tied()[i].expect("tied");
        let d = (mesh.positions[got as usize] - mesh.positions[v as usize]).norm();
        assert!(
            d < 0.1,
            "{}: vertex {v} wanted, {got} tied, {d} mm apart",
            h.state().editor.name(i)
        );
        if got != v {
            eprintln!(
                "{}: {got} for {v}, {d:.3} mm apart",
                h.state().editor.name(i)
            );
        }
        same += usize::from(got == v);
    }
    eprintln!(
        "ICT head through the window: {same} of 36 the file's vertex, the rest within 0.1 mm"
    );
    // The vertex of the back of the head nearest the face's middle, clicked where it
    // projects: the face in front wins.
    let pts: Vec<_> = want
        .vertices
        .iter()
        .map(|&v| mesh.positions[v as usize])
        .collect();
    let centre = pts.iter().sum::<nalgebra::Vector3<f64>>() / pts.len() as f64;
    let (zmin, zmax) = mesh
        .positions
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.z), b.max(p.z))
        });
    let back = mesh
        .positions
        .iter()
        .enumerate()
        .filter(|(_, p)| p.z < zmin + 0.1 * (zmax - zmin))
        .min_by(|a, b| {
            let d =
                |p: &nalgebra::Vector3<f64>| (p.x - centre.x).powi(2) + (p.y - centre.y).powi(2);
            d(a.1).total_cmp(&d(b.1))
        })
        .map(|(i, _)| i as u32)
        .unwrap();
    h.state_mut().editor.select(0).unwrap();
    click_vertex(&mut h, back);
    let got = h.state().editor.tied()[0].unwrap();
    assert_ne!(got, back);
    assert!(
        mesh.positions[got as usize].z > centre.z - 0.1 * (zmax - zmin),
        "tied {got} at z {} for the back vertex {back} at z {}",
        mesh.positions[got as usize].z,
        mesh.positions[back as usize].z
    );
}
