//! The core of facecap: landmark shapes and their file formats, landmark schemes,
//! Procrustes analysis, principal component analysis and piecewise-affine warping.
//!
//! Every other facecap crate stands on this one; it depends on no other facecap crate
//! and knows nothing of cameras, GPUs or command lines.
//!
//! ```
//! use facecap_core::shape::{Coordinates, Shape2};
//! use nalgebra::Vector2;
//!
//! let s = Shape2::from_points(
//!     vec![Vector2::new(0.25, 0.5), Vector2::new(0.75, 0.5)],
//!     Coordinates::Relative,
//! );
//! let px = s.to_pixels(640, 480).unwrap();
//! assert_eq!(px.points[0], Vector2::new(160.0, 240.0));
//! ```

pub mod aspect;
pub mod cpu;
pub mod defaults;
pub mod formats;
pub mod frame_image;
pub mod fsutil;
pub mod imageops;
pub mod montage;
pub mod pca;
pub mod procrustes;
pub mod rng;
pub mod scheme;
pub mod shape;
pub mod shared;
pub mod smooth;
pub mod triangulation;
pub mod warp;

pub use shape::{Coordinates, PointInfo, PointType, Shape, Shape2, Shape3, ShapeError};
