//! Patterns shared by the benches: the bundled FOLD files and a generated flat Miura-ori.

#![allow(dead_code)]

/// A flat Miura-ori crease pattern of `rows` x `cols` parallelogram tiles as FOLD text (zigzag columns).
pub fn miura_fold(rows: usize, cols: usize) -> String {
    let (a, b, shift) = (10.0, 10.0, 5.77);
    let mut coords = Vec::new();
    for j in 0..=rows {
        for i in 0..=cols {
            let y = j as f64 * b + if i % 2 == 1 { shift } else { 0.0 };
            coords.push(format!("[{},{}]", i as f64 * a, y));
        }
    }
    let id = |i: usize, j: usize| j * (cols + 1) + i;
    let mut faces = Vec::new();
    for j in 0..rows {
        for i in 0..cols {
            faces.push(format!(
                "[{},{},{},{}]",
                id(i, j),
                id(i + 1, j),
                id(i + 1, j + 1),
                id(i, j + 1)
            ));
        }
    }
    format!(
        r#"{{"frame_unit":"mm","vertices_coords":[{}],"faces_vertices":[{}]}}"#,
        coords.join(","),
        faces.join(",")
    )
}

pub fn bundled(name: &str) -> String {
    let path = format!(
        "{}/../../python/origami/patterns/{name}.fold",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}
