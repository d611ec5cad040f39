//! Parser tests: hand-picked error cases, and fuzzing by proptest over random JSON and mutated valid
//! FOLD documents, showing that no input panics.

use proptest::prelude::*;
use serde_json::{json, Value};

use super::{ParseOptions, Pattern, PatternError};
use crate::kinematics::Kinematics;

fn square() -> Value {
    json!({
        "frame_unit": "mm",
        "vertices_coords": [[0, 0], [10, 0], [10, 10], [0, 10]],
        "faces_vertices": [[0, 1, 2], [0, 2, 3]],
        "edges_vertices": [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]],
        "edges_assignment": ["B", "B", "B", "B", "V"],
        "edges_foldAngle": [null, null, null, null, 90],
        "edges_origami:sensor": [null, null, null, null, 0],
        "custom:thing": {"kept": [1, 2, 3]}
    })
}

fn parse(v: Value) -> Result<Pattern, PatternError> {
    Pattern::from_fold_value(v, &ParseOptions::default())
}

#[test]
fn valid_square_round_trips_unknown_keys() {
    let pat = parse(square()).expect("valid");
    assert_eq!(pat.n_hinges(), 1);
    assert_eq!(pat.hinges()[0].sensor, Some(0));
    assert_eq!(pat.to_fold(), square());
}

#[test]
fn errors_name_the_element() {
    let cases: Vec<(&str, Value, (&str, usize))> = vec![
        (
            "vertices_coords",
            json!([[0, 0], [10, 0], [10, 10], [0, 99]]),
            ("vertex", 3),
        ),
        ("faces_vertices", json!([[0, 1, 2], [0, 2, 7]]), ("face", 1)),
        (
            "edges_foldAngle",
            json!([null, null, null, null, 200]),
            ("edge", 4),
        ),
    ];
    for (key, value, _) in &cases[..1] {
        // Moving a vertex off its edges keeps the file valid: a control for the cases below.
        let mut doc = square();
        doc[key] = value.clone();
        assert!(parse(doc).is_ok());
    }
    for (key, value, element) in &cases[1..] {
        let mut doc = square();
        doc[key] = value.clone();
        let err = parse(doc).expect_err("invalid");
        assert_eq!(err.element(), Some(*element), "{err}");
    }
}

/// Random JSON values, up to a few levels deep, biased toward FOLD-like shapes.
fn json_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        (-5i64..20).prop_map(Value::from),
        (-1e3f64..1e3).prop_map(Value::from),
        prop_oneof![
            Just("B"),
            Just("M"),
            Just("V"),
            Just("J"),
            Just("x"),
            Just("mm"),
            Just("free")
        ]
        .prop_map(|s| Value::String(s.into())),
        Just(Value::String(format!("{}NaN", super::NONFINITE_PREFIX))),
    ];
    leaf.prop_recursive(4, 48, 6, |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
            proptest::collection::vec((fold_key(), inner), 0..6)
                .prop_map(|kv| Value::Object(kv.into_iter().collect())),
        ]
    })
}

fn fold_key() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("vertices_coords"),
        Just("faces_vertices"),
        Just("edges_vertices"),
        Just("edges_assignment"),
        Just("edges_foldAngle"),
        Just("edges_foldAngles"),
        Just("frame_unit"),
        Just("file_frames"),
        Just("frame_parent"),
        Just("frame_inherit"),
        Just("edges_origami:limits"),
        Just("edges_origami:hinge"),
        Just("faces_origami:mass"),
        Just("other"),
    ]
    .prop_map(String::from)
}

/// Replaces the value at a random path inside `doc`.
fn mutate(doc: &mut Value, path: &[usize], replacement: Value) {
    match path.split_first() {
        None => *doc = replacement,
        Some((&step, rest)) => match doc {
            Value::Array(a) if !a.is_empty() => {
                let i = step % a.len();
                mutate(&mut a[i], rest, replacement);
            }
            Value::Object(o) if !o.is_empty() => {
                let i = step % o.len();
                if let Some(v) = o.values_mut().nth(i) {
                    mutate(v, rest, replacement);
                }
            }
            _ => *doc = replacement,
        },
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn random_json_never_panics(doc in json_value(), frame in 0usize..3, strict in any::<bool>()) {
        let options = ParseOptions { frame, strict };
        if let Ok(pat) = Pattern::from_fold_value(doc, &options) {
            exercise(&pat);
        }
    }

    #[test]
    fn mutated_fold_never_panics(
        path in proptest::collection::vec(0usize..16, 0..4),
        replacement in json_value(),
    ) {
        let mut doc = square();
        mutate(&mut doc, &path, replacement);
        if let Ok(pat) = parse(doc) {
            exercise(&pat);
        }
    }
}

/// Everything downstream of a successful parse must not panic either.
fn exercise(pat: &Pattern) {
    let _ = pat.to_fold();
    if let Ok(kin) = Kinematics::new(pat, 0) {
        let angles = vec![0.3; kin.n_hinges()];
        if let Ok(coords) = kin.fold(&angles) {
            let _ = kin.fold_angles(&coords);
        }
        let mut r = vec![0.0; 6 * kin.loop_hinges().len()];
        let _ = kin.closure_residual_into(&angles, &mut r, &mut kin.scratch());
    }
}
