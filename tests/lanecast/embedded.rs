//! The no_std API (free functions over an `Interpolator` with any ln d
//! storage, caller scratch) against the std `Evaluator`: the std build runs
//! the same code, so a point query is bit-identical and the direct-sum
//! recursion agrees with the FFT one to the FFT's round-off.

use lanecast::export;
use lanecast::format::TableView;
use lanecast::interp::{Interpolator, LnDComputed, LnDTable};
use lanecast::model::{
    self, Evaluator, InputError, Lane, ModelError, scratch_len, several_lanes, two_lane,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn point_queries_are_identical_whatever_the_ln_d_storage() {
    let table = crate::common::table();
    let view = table.view();
    let eval = Evaluator::new(&view);
    let computed = Interpolator::with_ln_d(&view, LnDComputed::new(&view.grid().d));
    let mut storage = [0.0f64; 256];
    let on_stack = Interpolator::with_ln_d(
        &view,
        LnDTable::fill(&view.grid().d, &mut storage[..]).expect("256 >= 201 values"),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..10_000 {
        let ego = rng.random_range(3.0..40.0);
        let lane = Lane::with_defaults(
            rng.random_range(3.0..40.0),
            rng.random_range(-0.5..2.5),
            rng.random_range(0.0..2.2),
        );
        let d = rng.random_range(0.0..5000.0);
        let want = eval.two_lane(ego, &lane, d).unwrap();
        assert_eq!(two_lane(&computed, ego, &lane, d).unwrap(), want);
        assert_eq!(two_lane(&on_stack, ego, &lane, d).unwrap(), want);
    }
    // Too little storage is handed back.
    let mut short = [0.0f64; 10];
    assert!(LnDTable::fill(&view.grid().d, &mut short[..]).is_err());
}

#[test]
fn direct_recursion_in_scratch_matches_the_fft_evaluator() {
    let table = crate::common::table();
    let view = table.view();
    let mut eval = Evaluator::new(&view);
    let interp = Interpolator::with_ln_d(&view, LnDComputed::new(&view.grid().d));
    let rule = |v: f64| 7.0 + 2.0 * v;
    let lanes: Vec<Lane> = [(33.0, 1.15, 0.65), (32.0, 1.1, 0.6), (31.0, 1.0, 0.5)]
        .iter()
        .map(|&(v, mu, s)| Lane {
            speed: v,
            mu_t: mu,
            sigma: s,
            critical_gap: rule(v),
            lane_change_time: 3.0,
        })
        .collect();
    let step = 5.0;
    let mut scratch = vec![0.0; scratch_len(3200.0, step).unwrap()];
    let mut worst = 0f64;
    for n in [2usize, 3] {
        let curve = eval.curve(34.0, &lanes[..n], 3200.0, step).unwrap();
        for k in (0..=640).step_by(40) {
            let dist = k as f64 * step;
            let direct =
                several_lanes(&interp, 34.0, &lanes[..n], dist, step, &mut scratch).unwrap();
            let fft = curve.by_lanes[n - 1][k];
            worst = worst.max((direct.probability - fft).abs());
        }
    }
    eprintln!("direct (no_std) vs FFT (std) recursion: largest |Δp| = {worst:e}");
    assert!(worst < 1e-5, "{worst}");
    // One lane: the recursion reduces to the point query.
    let one = several_lanes(&interp, 34.0, &lanes[..1], 1000.0, step, &mut scratch).unwrap();
    let point = eval.two_lane(34.0, &lanes[0], 1000.0).unwrap();
    assert!((one.probability - point.probability).abs() < 1e-12);
}

#[test]
fn short_scratch_and_bad_inputs_are_errors() {
    let table = crate::common::table();
    let view = table.view();
    let interp = Interpolator::with_ln_d(&view, LnDComputed::new(&view.grid().d));
    let lane = Lane::with_defaults(30.0, 1.0, 0.5);
    let mut scratch = [0.0; 100];
    match several_lanes(&interp, 31.0, &[lane, lane], 1000.0, 1.0, &mut scratch) {
        Err(ModelError::BadInput(InputError::Scratch { need, got })) => {
            assert_eq!((need, got), (4 * 1001, 100));
        }
        other => panic!("{other:?}"),
    }
    let msg = several_lanes(&interp, 31.0, &[lane], 1000.0, 1.0, &mut scratch)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("scratch buffer holds 100 values"), "{msg}");
    assert!(matches!(
        several_lanes(&interp, 31.0, &[], 10.0, 1.0, &mut scratch),
        Err(ModelError::BadInput(InputError::NoLanes))
    ));
    assert!(matches!(
        two_lane(&interp, -1.0, &lane, 10.0),
        Err(ModelError::BadInput(InputError::Speed { .. }))
    ));
    assert!(matches!(
        several_lanes(&interp, 31.0, &[lane], 10.0, 0.0, &mut scratch),
        Err(ModelError::BadInput(InputError::Step(_)))
    ));
    let _ = model::DEFAULT_STEP;
}

#[test]
fn rust_export_holds_the_artifact_bytes() {
    let table = crate::common::table();
    let view = table.view();
    let spec = export::ExportSpec {
        mu_range: (-2.0, 0.0),
        sigma_range: (0.2, 0.6),
        mu_step: Some(0.1),
        sigma_step: Some(0.1),
        d_step: 0.05,
        encoding: lanecast::format::Encoding::Unorm8,
        scheme: lanecast::interp::Scheme::Cubic,
        mu_margin: None,
    };
    let e = export::export(&view, &spec, "{}", 1000).unwrap();
    let src = export::to_rust_source(&e.table, "lanecast_table", "comment");
    let bytes: Vec<u8> = src
        .split("0x")
        .skip(1)
        .map(|t| u8::from_str_radix(&t[..2], 16).unwrap())
        .collect();
    assert_eq!(bytes, e.table.bytes());
    assert!(TableView::parse(&bytes).is_ok());
    assert!(src.contains(&format!(
        "pub struct LanecastTableBytes(pub [u8; {}]);",
        bytes.len()
    )));
}
