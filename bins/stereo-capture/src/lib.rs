//! `stereo-capture`: record stereo pairs for a face database or a calibration from a
//! stereo camera (two V4L2 cameras paired by time, or one camera that sends both views
//! side by side), or from a recording or image files (so that it can be tested and
//! scripted). [`session`] decides which pairs are taken and writes them; [`source`] opens
//! what they come from; [`gui`] is the preview window.

pub mod gui;
pub mod session;
pub mod source;
