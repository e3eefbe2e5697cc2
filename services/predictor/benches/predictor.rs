//! Predictor benchmarks on the paper's figure-of-eight (d = 5, N_buff = 500):
//! one LM epoch of one net, cold training of both nets (in parallel) to the stopping rule,
//! warm retrains (to the stopping rule, and capped as the online predictor runs them), and one
//! prediction step. `cargo bench -p oats-predictor`.

use criterion::{criterion_main, Criterion};
use nalgebra::Point2;
use oats_predictor::dataset::{buffer_pairs, scaled, Scaling};
use oats_predictor::init::nguyen_widrow;
use oats_predictor::lm::{train, LmParams};
use oats_predictor::model::{Model, TrainRequest};
use oats_predictor::online::{OnlineConfig, OnlinePredictor};
use oats_tracker::{Behaviour, BehaviourKind};
use rand::SeedableRng;
use std::hint::black_box;

const D: usize = 5;
const BUFFER: usize = 500;
/// t_fill in ticks: the buffer's N_buff coordinates are d ticks apart (eq. 6).
const FILL: usize = BUFFER * D;

fn benches(c: &mut Criterion) {
    let dt = 0.05;
    let track: Vec<Point2<f64>> =
        Behaviour::new(BehaviourKind::Figure8, Point2::origin(), 1.0, dt, 0)
            .unwrap()
            .generate(FILL + 200, dt)
            .positions()
            .collect();
    let buffer = &track[..FILL];
    let observed = vec![true; FILL];

    // One epoch of one net on the training split of a full buffer (70 % of the pairs), from
    // weights 10 epochs into training, so that μ is settled as in a typical epoch.
    let xs: Vec<f64> = buffer.iter().map(|p| p.x).collect();
    let (ins, outs) = buffer_pairs(&xs, &observed, D);
    let all = scaled(&Scaling::fit(&ins, &outs), &ins, &outs);
    let split: Vec<usize> = (0..all.len() * 70 / 100).collect();
    let data = all.subset(&split);
    let mut start = nguyen_widrow(&mut rand_chacha::ChaCha8Rng::seed_from_u64(1));
    let warmup = LmParams {
        epochs: 10,
        ..LmParams::default()
    };
    train(&mut start, &data, &Default::default(), &warmup);
    {
        use oats_predictor::normal_equations::{normal_equations, sse, Prepared};
        let prep = Prepared::new(&data);
        c.bench_function("parts: normal equations (with forward pass)", |b| {
            b.iter(|| black_box(normal_equations(&start, &data, &prep)))
        });
        let (jtj, jte, _) = normal_equations(&start, &data, &prep);
        c.bench_function("parts: cholesky solve", |b| {
            b.iter(|| {
                let mut a = jtj.clone();
                for d in 0..a.nrows() {
                    a[(d, d)] += 1e-3;
                }
                black_box(a.cholesky().unwrap().solve(&jte))
            })
        });
        let mut mine = oats_predictor::cholesky::Cholesky::new(jtj.nrows());
        let mut x = vec![0.0; jtj.nrows()];
        c.bench_function("parts: own cholesky solve", |b| {
            b.iter(|| {
                assert!(mine.factor(jtj.as_slice(), 1e-3));
                mine.solve(jte.as_slice(), &mut x);
                black_box(x[0])
            })
        });
        c.bench_function("parts: sse", |b| b.iter(|| black_box(sse(&start, &data))));
    }
    // Ten epochs from there: per epoch, one Jacobian and as many μ trials as LM needs.
    let ten_epochs = LmParams {
        epochs: 10,
        goal: 0.0,
        min_grad: 0.0,
        ..LmParams::default()
    };
    c.bench_function(
        &format!("LM, 10 epochs, one net, {} training pairs", data.len()),
        |b| {
            b.iter(|| {
                let mut net = start.clone();
                black_box(train(&mut net, &data, &Default::default(), &ten_epochs))
            })
        },
    );

    let req = |warm| TrainRequest {
        positions: buffer,
        observed: &observed,
        delay: D,
        params: LmParams::default(),
        seed: 1,
        warm,
        parallel: true,
    };
    let (model, summary) = Model::train(&req(None)).unwrap();
    println!(
        "cold training: epochs {:?}, stops {:?}",
        summary.epochs(),
        summary.stops()
    );
    println!("cold trials {:?}", summary.reports.map(|r| r.trials));
    let mut group = c.benchmark_group("training");
    group.sample_size(20);
    group.bench_function("cold, both nets in parallel, to the stopping rule", |b| {
        b.iter(|| black_box(Model::train(&req(None)).unwrap()))
    });
    // A warm retrain after the target changed behaviour: the buffer holds 70 % of the eight
    // and 30 % of a circle, and training starts from the eight's weights.
    let mut changed: Vec<Point2<f64>> = track[FILL * 3 / 10..FILL].to_vec();
    let mut circle =
        Behaviour::new(BehaviourKind::Circle, *changed.last().unwrap(), 1.0, dt, 0).unwrap();
    circle.advance(dt);
    changed.extend(circle.generate(FILL * 3 / 10, dt).positions());
    let warm_req = TrainRequest {
        positions: &changed,
        warm: Some(&model),
        ..req(None)
    };
    // As the online predictor runs it: at most `retrain_max_epochs`.
    let cap = OnlineConfig::new(D, BUFFER).retrain_max_epochs;
    let capped_req = TrainRequest {
        params: LmParams {
            epochs: cap,
            ..LmParams::default()
        },
        ..warm_req
    };
    let (_, warm_summary) = Model::train(&warm_req).unwrap();
    println!(
        "warm retraining: epochs {:?}, stops {:?}",
        warm_summary.epochs(),
        warm_summary.stops()
    );
    println!("warm trials {:?}", warm_summary.reports.map(|r| r.trials));
    group.bench_function(
        "warm retrain after a change to a circle, both nets, to the stopping rule",
        |b| b.iter(|| black_box(Model::train(&warm_req).unwrap())),
    );
    let (_, capped) = Model::train(&capped_req).unwrap();
    println!(
        "warm retraining capped at {cap} epochs: epochs {:?}, validation MSE {:?} (uncapped {:?})",
        capped.epochs(),
        capped.reports.map(|r| r.val_mse),
        warm_summary.reports.map(|r| r.val_mse)
    );
    group.bench_function(
        format!("warm retrain after a change to a circle, both nets, online cap {cap} epochs"),
        |b| b.iter(|| black_box(Model::train(&capped_req).unwrap())),
    );
    // A warm retrain after the target sped up: the same eight, 25 % faster.
    let mut fast = oats_tracker::figure8::Figure8::paper(dt * 1.25);
    let faster: Vec<Point2<f64>> = (0..FILL)
        .map(|_| {
            let p = fast.position();
            fast.advance(dt);
            p
        })
        .collect();
    let sped_req = TrainRequest {
        positions: &faster,
        warm: Some(&model),
        ..req(None)
    };
    let (_, sped) = Model::train(&sped_req).unwrap();
    println!(
        "warm (sped up) retraining: epochs {:?}, trials {:?}, stops {:?}",
        sped.epochs(),
        sped.reports.map(|r| r.trials),
        sped.stops()
    );
    group.bench_function("warm retrain after a 25 % speed-up, both nets", |b| {
        b.iter(|| black_box(Model::train(&sped_req).unwrap()))
    });
    group.finish();

    let mut online = OnlinePredictor::new(OnlineConfig::new(D, BUFFER), Some(model));
    for p in &track[..BUFFER] {
        online.step(Some(*p));
    }
    let mut i = BUFFER;
    c.bench_function("one prediction step (observe, score, predict)", |b| {
        b.iter(|| {
            i = if i + 1 < track.len() { i + 1 } else { BUFFER };
            black_box(online.step(Some(track[i])))
        })
    });
}

/// The predictor's benchmarks, configured from the command line (`cargo bench -- FILTER`);
/// what `criterion_group!` would write, with its doc.
pub fn predictor_benches() {
    let mut c = Criterion::default().configure_from_args();
    benches(&mut c);
}

criterion_main!(predictor_benches);
