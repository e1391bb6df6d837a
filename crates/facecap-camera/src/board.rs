//! Calibration targets: the size of a chessboard in inner corners (`9x6`), parsed from
//! the command line's `COLSxROWS`, and its corners' board-plane coordinates in the order
//! the detector reports them.

use std::fmt;
use std::str::FromStr;

/// The number of inner corners of a chessboard: `cols` per row, `rows` rows (`9x6`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct BoardSize {
    pub cols: usize,
    pub rows: usize,
}

impl BoardSize {
    pub fn new(cols: usize, rows: usize) -> Self {
        BoardSize { cols, rows }
    }
    /// Number of inner corners.
    pub fn count(&self) -> usize {
        self.cols * self.rows
    }
    /// Board-plane coordinates of the inner corners in detection order: corner `(r, c)` at
    /// `(c * square, r * square, 0)`.
    pub fn object_points(&self, square: f64) -> Vec<nalgebra::Vector3<f64>> {
        let mut v = Vec::with_capacity(self.count());
        for r in 0..self.rows {
            for c in 0..self.cols {
                v.push(nalgebra::Vector3::new(
                    c as f64 * square,
                    r as f64 * square,
                    0.0,
                ));
            }
        }
        v
    }
}

impl fmt::Display for BoardSize {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.cols, self.rows)
    }
}

/// Why a board size does not parse ([`BoardSize`]'s `FromStr`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BoardSizeError {
    /// Not `COLSxROWS`.
    #[error("board size `{0}` is not of the form COLSxROWS, e.g. 9x6")]
    Form(String),
    /// A side that is not a count.
    #[error("board size `{size}`: `{side}` is not a number")]
    NotANumber {
        /// The size as given.
        size: String,
        /// The side at fault.
        side: String,
    },
    /// Fewer than 3x3 inner corners.
    #[error("board size `{0}`: at least 3x3 inner corners are needed")]
    TooSmall(String),
}

impl FromStr for BoardSize {
    type Err = BoardSizeError;
    fn from_str(s: &str) -> Result<Self, BoardSizeError> {
        let (a, b) = s
            .split_once(['x', 'X'])
            .ok_or_else(|| BoardSizeError::Form(s.to_string()))?;
        let side = |t: &str| {
            t.trim()
                .parse::<usize>()
                .map_err(|_| BoardSizeError::NotANumber {
                    size: s.to_string(),
                    side: t.to_string(),
                })
        };
        let (cols, rows) = (side(a)?, side(b)?);
        if cols < 3 || rows < 3 {
            return Err(BoardSizeError::TooSmall(s.to_string()));
        }
        Ok(BoardSize { cols, rows })
    }
}
