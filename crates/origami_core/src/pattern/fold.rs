//! FOLD reading and writing: frames and inheritance, units, parallel arrays, the `origami:` namespace.

use std::collections::{HashMap, HashSet};

use serde_json::{Map, Value};

use super::geometry::{check_duplicate_vertices, check_face};
use super::{Assignment, Hinge, HingeKind, Pattern, PatternError, Unit};
use crate::math::{newell_normal, Vec3};

/// Strings that start with this stand for a non-finite float (NaN, inf) that JSON cannot hold. The Python
/// bindings use it so that a NaN coordinate in a dict is reported as NaN, not as a type error.
pub const NONFINITE_PREFIX: &str = "\u{1}origami:nonfinite:";

/// Options for reading a FOLD document.
#[derive(Debug, Clone, Default)]
pub struct ParseOptions {
    /// Frame to read: 0 is the top level, k is `file_frames[k - 1]` (with `frame_inherit` resolved).
    pub frame: usize,
    /// Make fold-angle signs that contradict their M/V assignment an error instead of a warning.
    pub strict: bool,
}

const EDGE_FIELDS: [&str; 7] = [
    "edges_origami:sensor",
    "edges_origami:actuator",
    "edges_origami:hinge",
    "edges_origami:stiffness",
    "edges_origami:damping",
    "edges_origami:restAngle",
    "edges_origami:limits",
];
const FACE_FIELDS: [&str; 2] = ["faces_origami:thickness", "faces_origami:mass"];
/// Relative tolerance for deciding that all vertices lie in one plane.
const FLAT_TOL: f64 = 1e-9;

type Obj = Map<String, Value>;

fn field(key: &str, reason: impl Into<String>) -> PatternError {
    PatternError::Field {
        key: key.to_string(),
        reason: reason.into(),
    }
}

/// A JSON number as `f64`, or the reason it is not a finite one.
fn number(v: &Value) -> Result<f64, String> {
    match v {
        Value::Number(n) => n.as_f64().ok_or_else(|| format!("{n} is not a number")),
        Value::String(s) if s.starts_with(NONFINITE_PREFIX) => {
            Err(format!("is {} (not finite)", &s[NONFINITE_PREFIX.len()..]))
        }
        other => Err(format!("expected a number, found {}", kind(other))),
    }
}

fn finite(v: &Value) -> Result<f64, String> {
    let x = number(v)?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(format!("is {x} (not finite)"))
    }
}

/// A JSON non-negative integer (integral floats accepted), or the reason it is not one.
fn index(v: &Value) -> Result<usize, String> {
    if let Some(u) = v.as_u64() {
        return usize::try_from(u).map_err(|_| format!("{u} is too large"));
    }
    let x = number(v).map_err(|_| format!("expected a non-negative integer, found {}", kind(v)))?;
    if x >= 0.0 && x.fract() == 0.0 && x < u32::MAX as f64 {
        Ok(x as usize)
    } else {
        Err(format!("expected a non-negative integer, found {x}"))
    }
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(s) if s.starts_with(NONFINITE_PREFIX) => "a non-finite number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

fn array<'a>(map: &'a Obj, key: &str) -> Result<Option<&'a [Value]>, PatternError> {
    match map.get(key) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::Array(a)) => Ok(Some(a)),
        Some(other) => Err(field(key, format!("expected an array, found {}", kind(other)))),
    }
}

/// Metres per unit of a FOLD `frame_unit`.
fn unit_metres(name: &str) -> Option<f64> {
    Some(match name {
        "unit" | "m" => 1.0,
        "cm" => 1e-2,
        "mm" => 1e-3,
        "um" => 1e-6,
        "nm" => 1e-9,
        "in" => 0.0254,
        "pt" => 0.0254 / 72.0,
        _ => return None,
    })
}

/// The frame's own key-value map, with `frame_inherit` resolved against its parents.
fn resolve_frame(doc: &Obj, frame: usize) -> Result<Obj, PatternError> {
    let frames = array(doc, "file_frames")?.unwrap_or(&[]);
    let mut chain = Vec::new();
    let mut seen = HashSet::new();
    let mut k = frame;
    loop {
        if !seen.insert(k) {
            return Err(PatternError::Frame {
                index: frame,
                reason: format!("frame_parent chain loops back to frame {k}"),
            });
        }
        if k == 0 {
            chain.push(doc);
            break;
        }
        let own = match frames.get(k - 1) {
            Some(Value::Object(o)) => o,
            Some(other) => {
                return Err(PatternError::Frame {
                    index: k,
                    reason: format!("expected an object in file_frames, found {}", kind(other)),
                })
            }
            None => {
                return Err(PatternError::Frame {
                    index: k,
                    reason: format!("does not exist (the file has {} frames)", frames.len() + 1),
                })
            }
        };
        chain.push(own);
        let inherit = match own.get("frame_inherit") {
            None | Some(Value::Null) => false,
            Some(Value::Bool(b)) => *b,
            Some(other) => {
                return Err(PatternError::Frame {
                    index: k,
                    reason: format!("frame_inherit must be a boolean, found {}", kind(other)),
                })
            }
        };
        if !inherit {
            break;
        }
        k = match own.get("frame_parent") {
            Some(v) => index(v).map_err(|r| PatternError::Frame {
                index: k,
                reason: format!("frame_parent {r}"),
            })?,
            None => {
                return Err(PatternError::Frame {
                    index: k,
                    reason: "frame_inherit is true but frame_parent is missing".into(),
                })
            }
        };
    }
    let mut merged = Obj::new();
    for map in chain.iter().rev() {
        for (key, value) in map.iter() {
            if key != "file_frames" && !key.starts_with("file_") {
                merged.insert(key.clone(), value.clone());
            }
        }
    }
    Ok(merged)
}

fn is_folded_form(map: &Obj) -> bool {
    match map.get("frame_classes") {
        Some(Value::Array(classes)) => classes.iter().any(|c| c.as_str() == Some("foldedForm")),
        _ => false,
    }
}

fn check_parallel_lengths(map: &Obj, nv: usize, ne: Option<usize>, nf: usize) -> Result<(), PatternError> {
    for (key, value) in map.iter() {
        let Value::Array(a) = value else { continue };
        let (reference, expected) = if key.starts_with("vertices_") {
            ("vertices_coords", Some(nv))
        } else if key.starts_with("edges_") {
            ("edges_vertices", ne)
        } else if key.starts_with("faces_") {
            ("faces_vertices", Some(nf))
        } else {
            continue;
        };
        match expected {
            Some(n) if n != a.len() => {
                return Err(PatternError::Length {
                    key: key.clone(),
                    found: a.len(),
                    reference: reference.into(),
                    expected: n,
                })
            }
            None if key != "edges_vertices" => {
                return Err(field(
                    key,
                    "is given without edges_vertices, so its edges are undefined",
                ))
            }
            _ => {}
        }
    }
    Ok(())
}

fn parse_vertices(map: &Obj, scale: f64) -> Result<(Vec<Vec3>, usize), PatternError> {
    let key = "vertices_coords";
    let raw = array(map, key)?.ok_or_else(|| field(key, "is missing"))?;
    let mut dims = 0;
    let mut out = Vec::with_capacity(raw.len());
    for (i, v) in raw.iter().enumerate() {
        let err = |reason: String| PatternError::Vertex { index: i, reason };
        let Value::Array(c) = v else {
            return Err(err(format!("expected a coordinate array, found {}", kind(v))));
        };
        if !(c.len() == 2 || c.len() == 3) {
            return Err(err(format!(
                "has {} coordinates; FOLD vertices have 2 or 3",
                c.len()
            )));
        }
        if dims == 0 {
            dims = c.len();
        } else if c.len() != dims {
            return Err(err(format!(
                "has {} coordinates but vertex 0 has {dims}",
                c.len()
            )));
        }
        let mut p = [0.0; 3];
        for (k, x) in c.iter().enumerate() {
            p[k] = finite(x).map_err(|r| err(format!("coordinate {k} {r}")))? * scale;
        }
        out.push(Vec3::new(p[0], p[1], p[2]));
    }
    Ok((out, dims.max(2)))
}

fn parse_faces(map: &Obj, nv: usize) -> Result<Vec<Vec<usize>>, PatternError> {
    let key = "faces_vertices";
    let raw = array(map, key)?.ok_or_else(|| {
        field(
            key,
            "is missing: origami needs the faces (tiles) of the pattern; export them with your editor",
        )
    })?;
    let mut faces = Vec::with_capacity(raw.len());
    for (f, v) in raw.iter().enumerate() {
        let err = |reason: String| PatternError::Face { index: f, reason };
        let Value::Array(ids) = v else {
            return Err(err(format!(
                "expected an array of vertex indices, found {}",
                kind(v)
            )));
        };
        if ids.len() < 3 {
            return Err(err(format!(
                "has {} vertices; a face needs at least 3",
                ids.len()
            )));
        }
        let mut face = Vec::with_capacity(ids.len());
        for x in ids {
            let i = index(x).map_err(|r| err(format!("vertex index: {r}")))?;
            if i >= nv {
                return Err(err(format!("vertex index {i} is out of range ({nv} vertices)")));
            }
            if face.contains(&i) {
                return Err(err(format!("lists vertex {i} twice")));
            }
            face.push(i);
        }
        faces.push(face);
    }
    Ok(faces)
}

fn parse_edges(map: &Obj, nv: usize) -> Result<Option<Vec<[usize; 2]>>, PatternError> {
    let Some(raw) = array(map, "edges_vertices")? else {
        return Ok(None);
    };
    let mut seen = HashMap::new();
    let mut edges = Vec::with_capacity(raw.len());
    for (e, v) in raw.iter().enumerate() {
        let err = |reason: String| PatternError::Edge { index: e, reason };
        let pair = match v {
            Value::Array(p) if p.len() == 2 => p,
            _ => {
                return Err(err(format!(
                    "expected a pair of vertex indices, found {}",
                    kind(v)
                )))
            }
        };
        let mut ends = [0usize; 2];
        for (k, x) in pair.iter().enumerate() {
            let i = index(x).map_err(|r| err(format!("vertex index: {r}")))?;
            if i >= nv {
                return Err(err(format!("vertex index {i} is out of range ({nv} vertices)")));
            }
            ends[k] = i;
        }
        if ends[0] == ends[1] {
            return Err(err(format!("joins vertex {} to itself", ends[0])));
        }
        let key = (ends[0].min(ends[1]), ends[0].max(ends[1]));
        if let Some(other) = seen.insert(key, e) {
            return Err(err(format!(
                "duplicates edge {other} (vertices {} and {})",
                key.0, key.1
            )));
        }
        edges.push(ends);
    }
    Ok(Some(edges))
}

fn derive_edges(faces: &[Vec<usize>]) -> Vec<[usize; 2]> {
    let mut seen = HashSet::new();
    let mut edges = Vec::new();
    for face in faces {
        for (i, &u) in face.iter().enumerate() {
            let v = face[(i + 1) % face.len()];
            if seen.insert((u.min(v), u.max(v))) {
                edges.push([u, v]);
            }
        }
    }
    edges
}

/// Each edge's index under its unordered vertex pair `(min, max)`.
pub(crate) fn edge_lookup(edges: &[[usize; 2]]) -> HashMap<(usize, usize), usize> {
    edges
        .iter()
        .enumerate()
        .map(|(e, &[a, b])| ((a.min(b), a.max(b)), e))
        .collect()
}

/// For each edge, the faces on it with the direction each runs along it (true: from `edge[0]` to `edge[1]`).
fn edge_faces(faces: &[Vec<usize>], edges: &[[usize; 2]]) -> Result<Vec<Vec<(usize, bool)>>, PatternError> {
    let lookup = edge_lookup(edges);
    let mut out = vec![Vec::new(); edges.len()];
    for (f, face) in faces.iter().enumerate() {
        for (i, &u) in face.iter().enumerate() {
            let v = face[(i + 1) % face.len()];
            let e = *lookup
                .get(&(u.min(v), u.max(v)))
                .ok_or_else(|| PatternError::Face {
                    index: f,
                    reason: format!("side {u}-{v} is not an edge of edges_vertices"),
                })?;
            let list: &mut Vec<(usize, bool)> = &mut out[e];
            if list.len() == 2 {
                let others: Vec<usize> = list.iter().map(|x| x.0).collect();
                return Err(PatternError::Edge {
                    index: e,
                    reason: format!(
                        "is shared by three or more faces ({}, {} and {f}); a hinge joins exactly two",
                        others[0], others[1]
                    ),
                });
            }
            list.push((f, edges[e][0] == u));
        }
    }
    Ok(out)
}

fn parse_assignments(
    map: &Obj,
    edge_faces: &[Vec<(usize, bool)>],
) -> Result<(Vec<Assignment>, bool), PatternError> {
    let key = "edges_assignment";
    let Some(raw) = array(map, key)? else {
        let derived = edge_faces
            .iter()
            .map(|f| {
                if f.len() == 2 {
                    Assignment::Unassigned
                } else {
                    Assignment::Boundary
                }
            })
            .collect();
        return Ok((derived, true));
    };
    let mut out = Vec::with_capacity(raw.len());
    for (e, v) in raw.iter().enumerate() {
        let a = v
            .as_str()
            .and_then(Assignment::from_letter)
            .ok_or_else(|| PatternError::Edge {
                index: e,
                reason: format!("{key} is {v}; expected one of B, M, V, F, U, C, J"),
            })?;
        out.push(a);
    }
    Ok((out, false))
}

/// The fold-angle array, from `edges_foldAngle` or the legacy `edges_foldAngles`.
fn parse_fold_angles(map: &Obj, ne: usize) -> Result<Vec<Option<f64>>, PatternError> {
    let given = |k: &str| map.get(k).is_some_and(|v| !v.is_null());
    let key = match (given("edges_foldAngle"), given("edges_foldAngles")) {
        (true, true) => {
            return Err(field(
                "edges_foldAngles",
                "is the legacy spelling of edges_foldAngle, and both are given",
            ))
        }
        (false, true) => "edges_foldAngles",
        _ => "edges_foldAngle",
    };
    let Some(raw) = array(map, key)? else {
        return Ok(vec![None; ne]);
    };
    let mut out = Vec::with_capacity(raw.len());
    for (e, v) in raw.iter().enumerate() {
        if v.is_null() {
            out.push(None);
            continue;
        }
        let deg = finite(v).map_err(|r| PatternError::Edge {
            index: e,
            reason: format!("{key} {r}"),
        })?;
        if !(-180.0..=180.0).contains(&deg) {
            return Err(PatternError::Edge {
                index: e,
                reason: format!("{key} is {deg} deg, outside [-180, 180]"),
            });
        }
        out.push(Some(deg.to_radians()));
    }
    Ok(out)
}

/// Union-find over faces welded by `J` edges; tiles numbered by their lowest face.
fn weld_tiles(nf: usize, edges: &[[usize; 2]], welds: &[(usize, usize)]) -> (Vec<usize>, Vec<Vec<usize>>) {
    let _ = edges;
    let mut parent: Vec<usize> = (0..nf).collect();
    fn find(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    for &(a, b) in welds {
        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
        if ra != rb {
            parent[ra.max(rb)] = ra.min(rb);
        }
    }
    let mut tile_of_root = HashMap::new();
    let mut face_tile = vec![0; nf];
    let mut tile_faces: Vec<Vec<usize>> = Vec::new();
    for (f, slot) in face_tile.iter_mut().enumerate() {
        let r = find(&mut parent, f);
        let t = *tile_of_root.entry(r).or_insert_with(|| {
            tile_faces.push(Vec::new());
            tile_faces.len() - 1
        });
        *slot = t;
        tile_faces[t].push(f);
    }
    (face_tile, tile_faces)
}

/// Per-edge `origami:` fields, parsed but not yet checked against the hinges.
#[derive(Default)]
struct EdgeFields {
    sensor: Vec<Option<u32>>,
    actuator: Vec<Option<u32>>,
    kind: Vec<Option<HingeKind>>,
    stiffness: Vec<Option<f64>>,
    damping: Vec<Option<f64>>,
    rest: Vec<Option<f64>>,
    limits: Vec<Option<[f64; 2]>>,
}

fn per_entry<T>(
    map: &Obj,
    key: &str,
    n: usize,
    mut parse: impl FnMut(&Value) -> Result<T, String>,
    element: impl Fn(usize, String) -> PatternError,
) -> Result<Vec<Option<T>>, PatternError> {
    let Some(raw) = array(map, key)? else {
        return Ok((0..n).map(|_| None).collect());
    };
    raw.iter()
        .enumerate()
        .map(|(i, v)| {
            if v.is_null() {
                Ok(None)
            } else {
                parse(v).map(Some).map_err(|r| element(i, format!("{key} {r}")))
            }
        })
        .collect()
}

fn channel(v: &Value) -> Result<u32, String> {
    let i = index(v)?;
    u32::try_from(i).map_err(|_| format!("channel {i} is too large"))
}

fn non_negative(v: &Value) -> Result<f64, String> {
    let x = finite(v)?;
    if x >= 0.0 {
        Ok(x)
    } else {
        Err(format!("is {x}; it must be >= 0"))
    }
}

fn positive(v: &Value) -> Result<f64, String> {
    let x = finite(v)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(format!("is {x}; it must be > 0"))
    }
}

fn angle_deg(v: &Value) -> Result<f64, String> {
    let x = finite(v)?;
    if (-180.0..=180.0).contains(&x) {
        Ok(x.to_radians())
    } else {
        Err(format!("is {x} deg, outside [-180, 180]"))
    }
}

fn limits_deg(v: &Value) -> Result<[f64; 2], String> {
    match v {
        Value::Array(p) if p.len() == 2 => {
            let lo = angle_deg(&p[0]).map_err(|r| format!("min {r}"))?;
            let hi = angle_deg(&p[1]).map_err(|r| format!("max {r}"))?;
            if lo > hi {
                return Err(format!(
                    "min {} deg exceeds max {} deg",
                    lo.to_degrees(),
                    hi.to_degrees()
                ));
            }
            Ok([lo, hi])
        }
        other => Err(format!("expected [min, max] in degrees, found {}", kind(other))),
    }
}

fn check_known_namespace(map: &Obj) -> Result<(), PatternError> {
    for key in map.keys() {
        let known = if key.starts_with("edges_origami:") {
            EDGE_FIELDS.contains(&key.as_str())
        } else if key.starts_with("faces_origami:") {
            FACE_FIELDS.contains(&key.as_str())
        } else {
            true
        };
        if !known {
            return Err(field(
                key,
                format!(
                    "is not an origami field; known ones are {} and {}",
                    EDGE_FIELDS.join(", "),
                    FACE_FIELDS.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

fn parse_edge_fields(map: &Obj, ne: usize) -> Result<EdgeFields, PatternError> {
    let edge = |index, reason| PatternError::Edge { index, reason };
    Ok(EdgeFields {
        sensor: per_entry(map, EDGE_FIELDS[0], ne, channel, edge)?,
        actuator: per_entry(map, EDGE_FIELDS[1], ne, channel, edge)?,
        kind: per_entry(
            map,
            EDGE_FIELDS[2],
            ne,
            |v| {
                v.as_str()
                    .and_then(HingeKind::from_name)
                    .ok_or_else(|| format!("is {v}; expected \"free\", \"spring\" or \"actuated\""))
            },
            edge,
        )?,
        stiffness: per_entry(map, EDGE_FIELDS[3], ne, non_negative, edge)?,
        damping: per_entry(map, EDGE_FIELDS[4], ne, non_negative, edge)?,
        rest: per_entry(map, EDGE_FIELDS[5], ne, angle_deg, edge)?,
        limits: per_entry(map, EDGE_FIELDS[6], ne, limits_deg, edge)?,
    })
}

impl EdgeFields {
    fn any_set(&self, e: usize) -> Option<&'static str> {
        let set = [
            self.sensor[e].is_some(),
            self.actuator[e].is_some(),
            self.kind[e].is_some(),
            self.stiffness[e].is_some(),
            self.damping[e].is_some(),
            self.rest[e].is_some(),
            self.limits[e].is_some(),
        ];
        set.iter().position(|&s| s).map(|k| EDGE_FIELDS[k])
    }
}

fn fmt_deg(rad: f64) -> String {
    format!("{:+} deg", (rad.to_degrees() * 1e6).round() / 1e6)
}

impl Pattern {
    /// Reads a FOLD document from JSON text.
    ///
    /// ```
    /// use origami_core::pattern::{ParseOptions, Pattern};
    /// let text = r#"{"frame_unit": "mm",
    ///   "vertices_coords": [[0,0],[10,0],[10,10],[0,10]],
    ///   "faces_vertices": [[0,1,2],[0,2,3]]}"#;
    /// let pat = Pattern::from_fold_str(text, &ParseOptions::default()).unwrap();
    /// assert_eq!((pat.n_tiles(), pat.n_hinges(), pat.n_edges()), (2, 1, 5));
    /// assert!((pat.vertices()[1].x - 0.01).abs() < 1e-15); // metres
    /// ```
    pub fn from_fold_str(text: &str, options: &ParseOptions) -> Result<Self, PatternError> {
        let value: Value = serde_json::from_str(text).map_err(|e| PatternError::Json(e.to_string()))?;
        Self::from_fold_value(value, options)
    }

    /// Reads a FOLD document from a parsed JSON value.
    pub fn from_fold_value(document: Value, options: &ParseOptions) -> Result<Self, PatternError> {
        let Value::Object(document) = document else {
            return Err(field(
                "(document)",
                format!("a FOLD file is a JSON object, found {}", kind(&document)),
            ));
        };
        let map = resolve_frame(&document, options.frame)?;
        check_known_namespace(&map)?;

        let unit = match map.get("frame_unit") {
            None | Some(Value::Null) => Unit {
                name: "unit".into(),
                metres: 1.0,
                assumed: true,
            },
            Some(Value::String(name)) => Unit {
                metres: unit_metres(name).ok_or_else(|| {
                    field(
                        "frame_unit",
                        format!("{name:?} is not a FOLD unit (unit, m, cm, mm, um, nm, in, pt)"),
                    )
                })?,
                assumed: name == "unit",
                name: name.clone(),
            },
            Some(other) => {
                return Err(field(
                    "frame_unit",
                    format!("expected a string, found {}", kind(other)),
                ))
            }
        };

        let nv = array(&map, "vertices_coords")?.map_or(0, <[Value]>::len);
        let nf = array(&map, "faces_vertices")?.map_or(0, <[Value]>::len);
        let ne_given = array(&map, "edges_vertices")?.map(<[Value]>::len);
        check_parallel_lengths(&map, nv, ne_given, nf)?;

        let (vertices, dims) = parse_vertices(&map, unit.metres)?;
        // Folded states legitimately stack vertices (a flat fold puts corners on top of each other).
        if !is_folded_form(&map) {
            check_duplicate_vertices(&vertices)?;
        }
        let faces = parse_faces(&map, nv)?;
        let given = parse_edges(&map, nv)?;
        let edges_derived = given.is_none();
        let edges = given.unwrap_or_else(|| derive_edges(&faces));
        let ne = edges.len();
        for (f, face) in faces.iter().enumerate() {
            check_face(f, face, &vertices, dims == 3)?;
        }
        let directed = edge_faces(&faces, &edges)?;
        let (assignments, assignments_derived) = parse_assignments(&map, &directed)?;
        let edge_fold_angles = parse_fold_angles(&map, ne)?;
        let fields = parse_edge_fields(&map, ne)?;

        // Classify edges; collect welds and hinge candidates.
        let mut welds = Vec::new();
        let mut creases = Vec::new();
        for (e, on) in directed.iter().enumerate() {
            let a = assignments[e];
            let err = |reason: String| PatternError::Edge { index: e, reason };
            match on.len() {
                0 => return Err(err("borders no face".into())),
                1 if a.is_crease() || a == Assignment::Join => {
                    return Err(err(format!(
                    "is assigned {} but borders only face {}; a hinge needs two faces (use B for a boundary)",
                    a.letter(),
                    on[0].0
                )))
                }
                2 if a.is_crease() || a == Assignment::Join => {
                    if on[0].1 == on[1].1 {
                        return Err(err(format!(
                            "faces {} and {} run along it in the same direction: their windings disagree",
                            on[0].0, on[1].0
                        )));
                    }
                    if a == Assignment::Join {
                        welds.push((on[0].0, on[1].0));
                    } else {
                        creases.push(e);
                    }
                }
                _ => {}
            }
        }
        let (face_tile, tile_faces) = weld_tiles(faces.len(), &edges, &welds);

        let mut hinges = Vec::with_capacity(creases.len());
        let mut edge_hinge = vec![None; ne];
        let mut sensor_owner: HashMap<u32, usize> = HashMap::new();
        let mut actuator_owner: HashMap<u32, usize> = HashMap::new();
        for &e in &creases {
            let err = |reason: String| PatternError::Edge { index: e, reason };
            let mut on = directed[e].clone();
            on.sort_by_key(|x| x.0);
            let faces2 = [on[0].0, on[1].0];
            let tiles = [face_tile[faces2[0]], face_tile[faces2[1]]];
            if tiles[0] == tiles[1] {
                return Err(err(format!(
                    "is a hinge between faces {} and {}, which J edges weld into tile {}; a hinge must join two tiles",
                    faces2[0], faces2[1], tiles[0]
                )));
            }
            let [u, v] = edges[e];
            let axis_vertices = if on[0].1 { [u, v] } else { [v, u] };
            for (owner, ch, what) in [
                (&mut sensor_owner, fields.sensor[e], "sensor"),
                (&mut actuator_owner, fields.actuator[e], "actuator"),
            ] {
                if let Some(c) = ch {
                    if let Some(other) = owner.insert(c, e) {
                        return Err(err(format!("{what} channel {c} is also used by edge {other}")));
                    }
                }
            }
            let kind = fields.kind[e].unwrap_or(if fields.actuator[e].is_some() {
                HingeKind::Actuated
            } else {
                HingeKind::Free
            });
            match (kind, fields.actuator[e]) {
                (HingeKind::Actuated, None) => {
                    return Err(err("is an actuated hinge without edges_origami:actuator".into()))
                }
                (k @ (HingeKind::Free | HingeKind::Spring), Some(c)) => {
                    return Err(err(format!(
                        "is a {} hinge but has actuator channel {c}",
                        k.name()
                    )))
                }
                _ => {}
            }
            let fold_angle = edge_fold_angles[e].unwrap_or(0.0);
            if let Some([lo, hi]) = fields.limits[e] {
                for (what, x) in [
                    ("edges_foldAngle", Some(fold_angle)),
                    ("edges_origami:restAngle", fields.rest[e]),
                ] {
                    if let Some(x) = x {
                        if x < lo - 1e-12 || x > hi + 1e-12 {
                            return Err(err(format!(
                                "{what} {} is outside its limits [{}, {}]",
                                fmt_deg(x),
                                fmt_deg(lo),
                                fmt_deg(hi)
                            )));
                        }
                    }
                }
            }
            edge_hinge[e] = Some(hinges.len());
            hinges.push(Hinge {
                edge: e,
                faces: faces2,
                tiles,
                axis_vertices,
                assignment: assignments[e],
                fold_angle,
                sensor: fields.sensor[e],
                actuator: fields.actuator[e],
                kind,
                stiffness: fields.stiffness[e],
                damping: fields.damping[e],
                rest_angle: fields.rest[e],
                limits: fields.limits[e],
            });
        }
        for e in 0..ne {
            if edge_hinge[e].is_none() {
                if let Some(key) = fields.any_set(e) {
                    return Err(PatternError::Edge {
                        index: e,
                        reason: format!(
                            "{key} is set but the edge is not a hinge (assignment {})",
                            assignments[e].letter()
                        ),
                    });
                }
            }
        }

        let mut contradictions = Vec::new();
        for h in &hinges {
            let bad = match h.assignment {
                Assignment::Mountain => h.fold_angle > 0.0,
                Assignment::Valley => h.fold_angle < 0.0,
                Assignment::Flat => h.fold_angle != 0.0,
                _ => false,
            };
            if bad {
                contradictions.push(h.edge);
            }
        }
        let mut warnings = Vec::new();
        if let Some(&first) = contradictions.first() {
            let list: Vec<String> = contradictions.iter().map(usize::to_string).collect();
            let message = format!(
                "fold angle sign contradicts the M/V/F assignment on edges {} (edge {first}: {} with {})",
                list.join(", "),
                assignments[first].letter(),
                fmt_deg(edge_fold_angles[first].unwrap_or(0.0))
            );
            if options.strict {
                return Err(PatternError::Edge {
                    index: first,
                    reason: message,
                });
            }
            warnings.push(message);
        }

        let face_thickness = per_entry(&map, FACE_FIELDS[0], nf, positive, |index, reason| {
            PatternError::Face { index, reason }
        })?
        .into_iter()
        .map(|t| t.map(|t| t * unit.metres))
        .collect();
        let face_mass = per_entry(&map, FACE_FIELDS[1], nf, positive, |index, reason| {
            PatternError::Face { index, reason }
        })?;

        let tile_vertices = tile_faces
            .iter()
            .map(|fs| {
                let mut vs: Vec<usize> = fs.iter().flat_map(|&f| faces[f].iter().copied()).collect();
                vs.sort_unstable();
                vs.dedup();
                vs
            })
            .collect();

        let flat_normal = flat_normal(&vertices, &faces);

        let mut updates = Vec::new();
        let edge_array = |f: &dyn Fn(usize) -> Value| Value::Array((0..ne).map(f).collect());
        if edges_derived {
            updates.push((
                "edges_vertices".into(),
                Some(edge_array(&|e| serde_json::json!(edges[e]))),
            ));
        }
        if assignments_derived {
            updates.push((
                "edges_assignment".into(),
                Some(edge_array(&|e| assignments[e].letter().into())),
            ));
        }

        Ok(Pattern {
            vertices,
            dims,
            faces,
            edges,
            assignments,
            edge_fold_angles,
            edge_faces: directed
                .iter()
                .map(|on| on.iter().map(|x| x.0).collect())
                .collect(),
            face_tile,
            tile_faces,
            tile_vertices,
            hinges,
            edge_hinge,
            face_thickness,
            face_mass,
            unit,
            flat_normal,
            warnings,
            frame: options.frame,
            document,
            updates,
        })
    }

    /// The FOLD document this pattern was read from, with every key it did not understand unchanged.
    /// Edges derived from the faces are written out, and the legacy `edges_foldAngles` becomes
    /// `edges_foldAngle`.
    pub fn to_fold(&self) -> Value {
        let mut doc = self.document.clone();
        // The legacy spelling is renamed in every frame that has it, so inheriting frames stay consistent.
        rename_legacy(&mut doc);
        if let Some(Value::Array(frames)) = doc.get_mut("file_frames") {
            for frame in frames.iter_mut() {
                if let Value::Object(o) = frame {
                    rename_legacy(o);
                }
            }
        }
        let target = if self.frame == 0 {
            Some(&mut doc)
        } else {
            match doc.get_mut("file_frames") {
                Some(Value::Array(frames)) => match frames.get_mut(self.frame - 1) {
                    Some(Value::Object(o)) => Some(o),
                    _ => None,
                },
                _ => None,
            }
        };
        if let Some(map) = target {
            for (key, value) in &self.updates {
                match value {
                    Some(v) => {
                        map.insert(key.clone(), v.clone());
                    }
                    None => {
                        map.shift_remove(key);
                    }
                }
            }
        }
        Value::Object(doc)
    }
}

fn rename_legacy(map: &mut Obj) {
    if let Some(value) = map.shift_remove("edges_foldAngles") {
        if !value.is_null() || !map.contains_key("edges_foldAngle") {
            map.insert("edges_foldAngle".into(), value);
        }
    }
}

fn flat_normal(vertices: &[Vec3], faces: &[Vec<usize>]) -> Option<Vec3> {
    let face = faces.first()?;
    let n = newell_normal(face.iter().map(|&v| &vertices[v]));
    let n = n / n.norm();
    let origin = vertices[face[0]];
    let (mut lo, mut hi) = (origin, origin);
    for v in vertices {
        lo = lo.inf(v);
        hi = hi.sup(v);
    }
    let tol = FLAT_TOL * (hi - lo).norm();
    vertices
        .iter()
        .all(|v| (v - origin).dot(&n).abs() <= tol)
        .then_some(n)
}
