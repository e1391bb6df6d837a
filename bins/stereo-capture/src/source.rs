//! Where the pairs come from.

use std::time::Duration;

use facecap_capture::{
    CaptureError, PairingStats, SideBySide, StereoFrame, StereoSource, SystemCamera, TimePaired,
};

/// A stereo source of one of the kinds `stereo-capture` opens.
pub enum PairSource {
    /// Two cameras paired by their frames' times.
    Cameras(Box<TimePaired<SystemCamera, SystemCamera>>),
    /// One camera whose frames hold both views.
    SideBySide(Box<SideBySide<SystemCamera>>),
    /// A recording or image files.
    Recorded(Box<dyn StereoSource>),
}

impl std::fmt::Debug for PairSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PairSource::Cameras(_) => "PairSource::Cameras",
            PairSource::SideBySide(_) => "PairSource::SideBySide",
            PairSource::Recorded(_) => "PairSource::Recorded",
        })
    }
}

impl PairSource {
    /// Two started cameras, timed from one epoch, paired within `max_skew`.
    pub fn cameras(left: SystemCamera, mut right: SystemCamera, max_skew: Duration) -> Self {
        let mut left = left;
        let epoch = left.clock_now();
        left.set_epoch(epoch);
        right.set_epoch(epoch);
        PairSource::Cameras(Box::new(TimePaired::new(left, right, max_skew)))
    }

    /// Whether it is live (cameras): the window then pulls a pair every frame.
    pub fn is_live(&self) -> bool {
        !matches!(self, PairSource::Recorded(_))
    }

    /// The nominal rate, when known.
    pub fn fps(&self) -> Option<f64> {
        match self {
            PairSource::Cameras(p) => p.fps(),
            PairSource::SideBySide(s) => s.fps(),
            PairSource::Recorded(s) => s.fps(),
        }
    }

    /// How pairing went (two cameras).
    pub fn pairing(&self) -> Option<PairingStats> {
        match self {
            PairSource::Cameras(p) => Some(p.stats()),
            _ => None,
        }
    }

    /// A line on how the source went, for the end of a run.
    pub fn report(&self) -> Option<String> {
        match self {
            PairSource::Cameras(p) => {
                let s = p.stats();
                Some(format!(
                    "{} pairs, {} left and {} right frames without a partner, {} damaged; skew mean {:.1} ms, max {:.1} ms",
                    s.pairs,
                    s.dropped_left,
                    s.dropped_right,
                    s.damaged,
                    s.mean_skew().as_secs_f64() * 1e3,
                    s.max_skew.as_secs_f64() * 1e3
                ))
            }
            PairSource::SideBySide(s) => Some(format!(
                "{} frames skipped by the driver, {} damaged",
                s.source().skipped(),
                s.source().damaged()
            )),
            PairSource::Recorded(_) => None,
        }
    }
}

impl Iterator for PairSource {
    type Item = Result<StereoFrame, CaptureError>;
    fn next(&mut self) -> Option<Self::Item> {
        match self {
            PairSource::Cameras(p) => p.next(),
            PairSource::SideBySide(s) => s.next(),
            PairSource::Recorded(s) => s.next(),
        }
    }
}
