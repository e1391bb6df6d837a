//! `facecap-live`: camera -> tracker -> smoothing -> puppet in one process. [`pipeline`]
//! is the tracking thread (frames in, the latest tracked frame out, commands from the
//! window); [`gui`] is the window (the camera image with the fitted mesh beside the
//! posed puppet, frame rates and latency, keys to re-initialise, reset the neutral and
//! toggle smoothing).

pub mod gui;
pub mod pipeline;
