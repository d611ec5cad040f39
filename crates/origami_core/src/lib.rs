//! `origami_core`: the pure-Rust core of the origami toolkit for robotic origami.
//!
//! Rigid tiles joined by compliant hinges, read from FOLD files, folded by tile-chain kinematics.
//!
//! - [`pattern`]: [`pattern::Pattern`], the FOLD pattern model (tiles, hinges, `origami:` hardware fields).
//! - [`kinematics`]: [`kinematics::Kinematics`], the BFS spanning tree of the tile graph, forward kinematics
//!   (`fold`, `tile_poses`), the inverse (`fold_angles`) and the loop-closure residual.
//! - [`filter`]: streaming per-channel filters of sensor frames ([`filter::MovingAverage`],
//!   [`filter::OnePole`], [`filter::Median`]).
//! - [`segment`]: [`segment::Segmenter`], the streaming demonstration segmenter (trigger, error band,
//!   settling time) that turns a folding demonstration into folding steps.
//! - [`control`]: [`control::PidBank`], the one-way PID per hinge that sets SMA heater duties, and
//!   [`control::SmaBank`], the simulated robot's SMA actuators (thermal lag, hysteresis, shared supply).
//! - [`math`]: the small geometry vocabulary both share.
//!
//! Units are SI (metres, radians). A fold angle is 0 when flat, positive for a valley, negative for a
//! mountain.
//!
//! ```
//! use origami_core::{kinematics::Kinematics, pattern::{ParseOptions, Pattern}};
//! let text = r#"{"frame_unit": "mm",
//!   "vertices_coords": [[0,0],[10,0],[10,10],[0,10]],
//!   "faces_vertices": [[0,1,2],[0,2,3]]}"#;
//! let pat = Pattern::from_fold_str(text, &ParseOptions::default()).unwrap();
//! let kin = Kinematics::new(&pat, 0).unwrap();
//! // Fold the diagonal by 90 degrees (valley): vertex 3 rises above the sheet.
//! let coords = kin.fold(&[std::f64::consts::FRAC_PI_2]).unwrap();
//! assert!(coords[3].z > 0.0);
//! let back = kin.fold_angles(&coords).unwrap();
//! assert!((back[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
//! ```

#![warn(missing_docs)]

pub mod control;
pub mod filter;
pub mod kinematics;
pub mod math;
pub mod pattern;
pub mod physics;
pub mod segment;
#[cfg(test)]
mod testing;
