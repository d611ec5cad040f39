//! The pattern model: a crease pattern read from FOLD, with its tiles, hinges and hardware fields.
//!
//! - [`Pattern::from_fold_str`] and [`Pattern::from_fold_value`] load FOLD 1.1/1.2 (any frame of
//!   `file_frames`), convert `frame_unit` to metres and validate everything; [`Pattern::to_fold`] writes it
//!   back with every unknown key kept.
//! - A *hinge* is an edge shared by exactly two faces whose assignment is not `B` or `C`; hinge `k` is the
//!   k-th such edge in the file's edge order ([`Hinge`]).
//! - `J` edges weld faces into one rigid *tile*; tiles are numbered by their lowest face index.
//! - Bad input is a [`PatternError`] naming the element and the reason.

mod fold;
pub(crate) use fold::edge_lookup;
mod geometry;
#[cfg(test)]
mod tests;

use crate::math::Vec3;
pub use fold::{ParseOptions, NONFINITE_PREFIX};

/// Errors found while reading or validating a pattern. Each names the offending element.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PatternError {
    /// The text is not valid JSON.
    #[error("invalid JSON: {0}")]
    Json(String),
    /// A whole field is malformed or unsupported.
    #[error("{key}: {reason}")]
    Field {
        /// The FOLD key.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// A parallel array has the wrong length.
    #[error("{key} has {found} entries but {reference} has {expected}")]
    Length {
        /// The FOLD key of the array.
        key: String,
        /// Its length.
        found: usize,
        /// The array it must match.
        reference: String,
        /// The length it must have.
        expected: usize,
    },
    /// A vertex is invalid.
    #[error("vertex {index}: {reason}")]
    Vertex {
        /// Vertex index in the file.
        index: usize,
        /// What is wrong.
        reason: String,
    },
    /// An edge is invalid.
    #[error("edge {index}: {reason}")]
    Edge {
        /// Edge index in the file (or in the derived edge list).
        index: usize,
        /// What is wrong.
        reason: String,
    },
    /// A face is invalid.
    #[error("face {index}: {reason}")]
    Face {
        /// Face index in the file.
        index: usize,
        /// What is wrong.
        reason: String,
    },
    /// A frame of `file_frames` is invalid.
    #[error("frame {index}: {reason}")]
    Frame {
        /// Frame index (0 is the top level, k is `file_frames[k - 1]`).
        index: usize,
        /// What is wrong.
        reason: String,
    },
}

impl PatternError {
    /// The kind and index of the element at fault, when the error is about one element.
    pub fn element(&self) -> Option<(&'static str, usize)> {
        match self {
            PatternError::Vertex { index, .. } => Some(("vertex", *index)),
            PatternError::Edge { index, .. } => Some(("edge", *index)),
            PatternError::Face { index, .. } => Some(("face", *index)),
            PatternError::Frame { index, .. } => Some(("frame", *index)),
            PatternError::Json(_) | PatternError::Field { .. } | PatternError::Length { .. } => None,
        }
    }
}

/// FOLD edge assignment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Assignment {
    /// `B`: boundary.
    Boundary,
    /// `M`: mountain fold (negative fold angle).
    Mountain,
    /// `V`: valley fold (positive fold angle).
    Valley,
    /// `F`: flat crease (fold angle 0).
    Flat,
    /// `U`: unassigned crease.
    Unassigned,
    /// `C`: cut, a boundary on both sides.
    Cut,
    /// `J`: join, welds its two faces into one tile.
    Join,
}

impl Assignment {
    /// Parses a FOLD assignment letter.
    pub fn from_letter(s: &str) -> Option<Self> {
        Some(match s {
            "B" => Self::Boundary,
            "M" => Self::Mountain,
            "V" => Self::Valley,
            "F" => Self::Flat,
            "U" => Self::Unassigned,
            "C" => Self::Cut,
            "J" => Self::Join,
            _ => return None,
        })
    }

    /// The FOLD letter.
    pub fn letter(self) -> &'static str {
        match self {
            Self::Boundary => "B",
            Self::Mountain => "M",
            Self::Valley => "V",
            Self::Flat => "F",
            Self::Unassigned => "U",
            Self::Cut => "C",
            Self::Join => "J",
        }
    }

    /// Whether an edge with this assignment between two faces is a hinge.
    pub fn is_crease(self) -> bool {
        matches!(
            self,
            Self::Mountain | Self::Valley | Self::Flat | Self::Unassigned
        )
    }
}

/// How a hinge behaves physically (`edges_origami:hinge`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HingeKind {
    /// `"free"`: no torque.
    Free,
    /// `"spring"`: a passive (Kapton) spring hinge.
    Spring,
    /// `"actuated"`: driven by an actuator channel (SMA heater).
    Actuated,
}

impl HingeKind {
    /// Parses the FOLD field value.
    pub fn from_name(s: &str) -> Option<Self> {
        Some(match s {
            "free" => Self::Free,
            "spring" => Self::Spring,
            "actuated" => Self::Actuated,
            _ => return None,
        })
    }

    /// The FOLD field value.
    pub fn name(self) -> &'static str {
        match self {
            Self::Free => "free",
            Self::Spring => "spring",
            Self::Actuated => "actuated",
        }
    }
}

/// One hinge: a crease edge between two faces of different tiles, with its hardware fields.
#[derive(Debug, Clone, PartialEq)]
pub struct Hinge {
    /// FOLD edge index.
    pub edge: usize,
    /// The two faces, lower index first.
    pub faces: [usize; 2],
    /// The tiles of `faces`.
    pub tiles: [usize; 2],
    /// The edge's vertices ordered as `faces[0]` runs along it (counter-clockwise order of `faces[0]`).
    pub axis_vertices: [usize; 2],
    /// FOLD assignment (M, V, F or U).
    pub assignment: Assignment,
    /// `edges_foldAngle` in rad (0 where it is missing).
    pub fold_angle: f64,
    /// Sensor channel (`edges_origami:sensor`).
    pub sensor: Option<u32>,
    /// Actuator (PWM) channel (`edges_origami:actuator`).
    pub actuator: Option<u32>,
    /// Physical kind; `Actuated` if an actuator is set and no kind is given, `Free` otherwise.
    pub kind: HingeKind,
    /// Stiffness, N m/rad.
    pub stiffness: Option<f64>,
    /// Damping, N m s/rad.
    pub damping: Option<f64>,
    /// Rest angle, rad.
    pub rest_angle: Option<f64>,
    /// `[min, max]` fold angle limits, rad.
    pub limits: Option<[f64; 2]>,
}

/// The unit of a pattern's coordinates (`frame_unit`).
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    /// The unit as written (`"unit"` when missing).
    pub name: String,
    /// Metres per file unit.
    pub metres: f64,
    /// True when the file gave no `frame_unit`, so metres were assumed.
    pub assumed: bool,
}

/// A validated crease pattern. Coordinates are in metres; the file's own units are kept for writing back.
#[derive(Debug, Clone)]
pub struct Pattern {
    vertices: Vec<Vec3>,
    dims: usize,
    faces: Vec<Vec<usize>>,
    edges: Vec<[usize; 2]>,
    assignments: Vec<Assignment>,
    edge_fold_angles: Vec<Option<f64>>,
    edge_faces: Vec<Vec<usize>>,
    face_tile: Vec<usize>,
    tile_faces: Vec<Vec<usize>>,
    tile_vertices: Vec<Vec<usize>>,
    hinges: Vec<Hinge>,
    edge_hinge: Vec<Option<usize>>,
    face_thickness: Vec<Option<f64>>,
    face_mass: Vec<Option<f64>>,
    unit: Unit,
    flat_normal: Option<Vec3>,
    warnings: Vec<String>,
    frame: usize,
    document: serde_json::Map<String, serde_json::Value>,
    updates: Vec<(String, Option<serde_json::Value>)>,
}

impl Pattern {
    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.vertices.len()
    }
    /// Number of faces.
    pub fn n_faces(&self) -> usize {
        self.faces.len()
    }
    /// Number of edges (given or derived from the faces).
    pub fn n_edges(&self) -> usize {
        self.edges.len()
    }
    /// Number of rigid tiles (faces welded by `J` edges count as one).
    pub fn n_tiles(&self) -> usize {
        self.tile_faces.len()
    }
    /// Number of hinges.
    pub fn n_hinges(&self) -> usize {
        self.hinges.len()
    }
    /// Vertex coordinates in metres (2D input has z = 0).
    pub fn vertices(&self) -> &[Vec3] {
        &self.vertices
    }
    /// 2 or 3: the dimension of the file's `vertices_coords`.
    pub fn dims(&self) -> usize {
        self.dims
    }
    /// Face vertex lists, in the file's (counter-clockwise) order.
    pub fn faces(&self) -> &[Vec<usize>] {
        &self.faces
    }
    /// Edge vertex pairs.
    pub fn edges(&self) -> &[[usize; 2]] {
        &self.edges
    }
    /// Edge assignments.
    pub fn assignments(&self) -> &[Assignment] {
        &self.assignments
    }
    /// `edges_foldAngle` in rad, `None` where null or missing.
    pub fn edge_fold_angles(&self) -> &[Option<f64>] {
        &self.edge_fold_angles
    }
    /// The faces on each edge (one or two).
    pub fn edge_faces(&self) -> &[Vec<usize>] {
        &self.edge_faces
    }
    /// The tile of each face.
    pub fn face_tiles(&self) -> &[usize] {
        &self.face_tile
    }
    /// The faces of each tile, ascending.
    pub fn tile_faces(&self) -> &[Vec<usize>] {
        &self.tile_faces
    }
    /// The vertices of each tile, ascending.
    pub fn tile_vertices(&self) -> &[Vec<usize>] {
        &self.tile_vertices
    }
    /// The hinges, in FOLD edge order.
    pub fn hinges(&self) -> &[Hinge] {
        &self.hinges
    }
    /// The hinge index of each edge, if it is one.
    pub fn edge_hinges(&self) -> &[Option<usize>] {
        &self.edge_hinge
    }
    /// `faces_origami:thickness`, metres.
    pub fn face_thickness(&self) -> &[Option<f64>] {
        &self.face_thickness
    }
    /// `faces_origami:mass`, kg.
    pub fn face_mass(&self) -> &[Option<f64>] {
        &self.face_mass
    }
    /// Hinge fold angles from the file, rad, (H,): 0 where missing.
    pub fn hinge_fold_angles(&self) -> Vec<f64> {
        self.hinges.iter().map(|h| h.fold_angle).collect()
    }
    /// The coordinate unit.
    pub fn unit(&self) -> &Unit {
        &self.unit
    }
    /// The sheet's unit normal if all vertices lie in one plane (a flat crease pattern), else `None`.
    /// Its sign follows the right-hand rule of face 0's vertex order.
    pub fn flat_normal(&self) -> Option<Vec3> {
        self.flat_normal
    }
    /// Non-fatal problems found while loading (for example fold-angle signs that contradict M/V).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }
    /// The frame this pattern was read from (0: top level, k: `file_frames[k - 1]`).
    pub fn frame(&self) -> usize {
        self.frame
    }
}
