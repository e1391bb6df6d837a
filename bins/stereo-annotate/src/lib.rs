//! `stereo-annotate`'s interactive half: the annotation window (`stereo-annotate gui`),
//! the folder of pairs it works on and the assisted starts. The batch half is the
//! `facecap_stereo::batch` module; the annotation state of one pair is
//! `facecap_stereo::session`.

pub mod assist;
pub mod folder;
pub mod gui;
