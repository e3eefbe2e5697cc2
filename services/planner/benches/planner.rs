//! Planner benchmarks: one search step among the 64 obstacles of Fig. 2(b) with N_s = 32,
//! and the whole Fig. 2(b) plan. `cargo bench -p oats-planner`.

use criterion::{criterion_main, Criterion};
use nalgebra::Point3;
use oats_mission::config::WorldFile;
use oats_planner::Planner;
use std::hint::black_box;
use std::path::Path;

fn fig2b() -> (Planner, Point3<f64>, Point3<f64>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/fig2b-grid64.toml");
    let f = WorldFile::load(&path).unwrap();
    let p = |v: Option<oats_mission::config::Point<3>>| Point3::from(v.unwrap().0);
    (
        Planner::new(f.world(), f.planner).unwrap(),
        p(f.start),
        p(f.goal),
    )
}

fn benches(c: &mut Criterion) {
    let (planner, start, goal) = fig2b();
    assert_eq!(planner.world().obstacles.len(), 64);
    // Mid-grid, between four boxes: the densest neighbourhood of the world.
    let mid = Point3::new(9.0, 9.0, 1.0);
    let mut state = planner.start(mid).unwrap();
    c.bench_function("step, 64 obstacles, N_s = 32", |b| {
        b.iter(|| {
            state.position = mid;
            black_box(planner.step(&mut state, black_box(&goal)))
        })
    });
    c.bench_function("whole Fig. 2(b) plan", |b| {
        b.iter(|| black_box(planner.plan(black_box(start), goal).unwrap()))
    });
}

/// The planner's benchmarks, configured from the command line (`cargo bench -- FILTER`);
/// what `criterion_group!` would write, with its doc.
pub fn planner_benches() {
    let mut c = Criterion::default().configure_from_args();
    benches(&mut c);
}

criterion_main!(planner_benches);
