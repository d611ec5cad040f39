//! Criterion benches of the physics world: the cost of one 1/30 s frame (default settings, gravity on, tile
//! contacts on) for sheet16, dual_tetra and flat Miura sheets of 16x16 and 32x32 tiles, released from a
//! folded start against 0.01 N m/rad hinge springs. A row without a suffix steps at what Python's
//! `origami.Simulation` defaults to for that pattern ([`JointMode::default_steps`]); `_SxI` rows at S
//! substeps x I solver iterations. `_contact_free` rows have no tile contacts, so a loop-free multibody
//! steps as a tree (`physics::tree`); `_via_rapier` adds a fingertip far away, which makes rapier step the
//! same world. Run with `cargo bench -p origami_core --bench physics`; the real-time
//! factor is 33.3 ms divided by the time per frame.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use origami_core::pattern::{ParseOptions, Pattern};
use origami_core::physics::{JointMode, Settings, Simulation};

mod common;
use common::{bundled, miura_fold};

/// How a bench row builds its world beyond steps and joint mode.
#[derive(Clone, Copy, PartialEq)]
enum Contacts {
    /// Tile contacts on (the default).
    On,
    /// Tile contacts off.
    Off,
    /// Tile contacts off, and a fingertip 5 m away that never touches.
    OffFarFingertip,
}

fn world(
    pattern: &Pattern,
    steps: Option<(usize, usize)>,
    joint_mode: JointMode,
    contacts: Contacts,
) -> Simulation {
    let h = pattern.n_hinges();
    // A folded start, released: every hinge at 30 deg, alternating in sign, springing back to flat.
    let start: Vec<f64> = (0..h).map(|i| if i % 2 == 0 { 0.5 } else { -0.5 }).collect();
    let defaults = Settings::default();
    let (substeps, solver_iterations) =
        steps.unwrap_or_else(|| joint_mode.resolve(pattern).default_steps(pattern));
    let settings = Settings {
        initial_angles: Some(start),
        substeps,
        solver_iterations,
        joint_mode,
        tile_contacts: contacts == Contacts::On,
        ..defaults
    };
    let mut sim = Simulation::new(pattern, settings).expect("pattern builds");
    if contacts == Contacts::OffFarFingertip {
        sim.add_fingertip([0.0, 0.0, 5.0], 0.001)
            .expect("a valid fingertip");
    }
    sim.set_hinge_springs(&vec![0.01; h], &vec![0.0; h])
        .expect("valid springs");
    sim
}

fn frame(c: &mut Criterion) {
    let opts = ParseOptions::default();
    // `auto` gives sheet16 and dual_tetra the multibody (2 x 2 with loops, 2 x 8 without) and the Miura
    // sheets projected joints (above 64 tiles, 1 x 4). The suffixed rows are earlier defaults, and
    // projected joints on the small models.
    let (auto, projected) = (JointMode::Auto, JointMode::Projected);
    let (on, off, far) = (Contacts::On, Contacts::Off, Contacts::OffFarFingertip);
    let models = [
        ("sheet16", bundled("sheet16"), None, auto, on),
        ("sheet16_8x8", bundled("sheet16"), Some((8, 8)), auto, on),
        ("dual_tetra", bundled("dual_tetra"), None, auto, on),
        ("dual_tetra_8x8", bundled("dual_tetra"), Some((8, 8)), auto, on),
        ("dual_tetra_contact_free", bundled("dual_tetra"), None, auto, off),
        (
            "dual_tetra_contact_free_via_rapier",
            bundled("dual_tetra"),
            None,
            auto,
            far,
        ),
        ("miura_16x16", miura_fold(16, 16), None, auto, on),
        ("miura_32x32", miura_fold(32, 32), None, auto, on),
        ("miura_16x16_2x2", miura_fold(16, 16), Some((2, 2)), auto, on),
        ("miura_32x32_2x2", miura_fold(32, 32), Some((2, 2)), auto, on),
        (
            "sheet16_projected_2x2",
            bundled("sheet16"),
            Some((2, 2)),
            projected,
            on,
        ),
        (
            "dual_tetra_projected_2x2",
            bundled("dual_tetra"),
            Some((2, 2)),
            projected,
            on,
        ),
    ];
    let mut group = c.benchmark_group("physics_frame");
    group.sample_size(10);
    for (name, text, steps, mode, contacts) in models {
        let pattern = Pattern::from_fold_str(&text, &opts).expect("valid pattern");
        let mut sim = world(&pattern, steps, mode, contacts);
        group.bench_function(name, |b| {
            b.iter(|| {
                // A world that diverged is rebuilt, so the bench measures stepping, not error paths.
                if sim.step(1).is_err() {
                    sim = world(&pattern, steps, mode, contacts);
                }
                black_box(sim.time_s())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, frame);
criterion_main!(benches);
