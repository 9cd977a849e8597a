//! The lane-drop advisor: fitted parameters, decisions, the speed guard and
//! the safety check.

use crate::common::table;

use lanecast::advisor::road::{FOOT, Road};
use lanecast::advisor::traffic::{LaneTraffic, TrafficError, TrafficParams};
use lanecast::advisor::{
    Advisor, AdvisorConfig, Decision, Neighbours, Reason, SafetyRng, Vehicle, critical_lag_gap,
    critical_lead_gap, gaps_are_safe,
};
use lanecast::model::{Evaluator, Lane};
use rand::SeedableRng;
use rand_distr::{Distribution, LogNormal};

const I81: &str = include_str!("../../examples/i81.json");

/// Every link and lane of the I-81 road with the same traffic for 0..3600 s.
fn params(speed: f64, mu_t: f64, sigma: f64) -> TrafficParams {
    let mut p = TrafficParams::default();
    for link in ["1", "2", "3", "4", "5"] {
        for lane in 0..4 {
            p.push(LaneTraffic {
                link: link.into(),
                lane,
                start: 0.0,
                end: 3600.0,
                fit: Some((speed, mu_t, sigma)),
                count: 500,
            });
        }
    }
    p
}

#[test]
fn fitter_recovers_known_lognormal_headways() {
    let (mu_t, sigma) = (1.1f64, 0.6f64);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let h = LogNormal::new(mu_t, sigma).unwrap();
    let mut csv = String::from("time_s,detector,lane,speed_mps,extra\n");
    let mut t = 0.0;
    let mut n = 0usize;
    loop {
        t += h.sample(&mut rng);
        if t >= 9000.0 {
            break;
        }
        csv += &format!("{t},2,1,{},x\n", 30.0 + (n % 5) as f64);
        n += 1;
    }
    let p = TrafficParams::fit(&csv, 900.0, 30).unwrap();
    let rows: Vec<_> = p.rows().collect();
    assert_eq!(rows.len(), 10);
    for r in &rows {
        let (v, m, s) = r.fit.unwrap();
        let k = r.count as f64;
        // Standard errors of the maximum-likelihood estimates.
        assert!((m - mu_t).abs() < 4.0 * sigma / k.sqrt(), "{r:?}");
        assert!((s - sigma).abs() < 4.0 * sigma / (2.0 * k).sqrt(), "{r:?}");
        assert!((v - 32.0).abs() < 0.5, "{r:?}");
    }
    // Round trip through the parameter file.
    let back = TrafficParams::from_csv(&p.to_csv()).unwrap();
    assert_eq!(back.rows().count(), 10);
    let a = p.at("2", 1, 1000.0).unwrap().fit.unwrap();
    let b = back.at("2", 1, 1000.0).unwrap().fit.unwrap();
    assert!((a.1 - b.1).abs() < 1e-6 && (a.2 - b.2).abs() < 1e-6);
}

#[test]
fn sparse_intervals_are_flagged_not_fitted() {
    let csv = "detector,lane,time_s,speed_mps\n1,0,1,30\n1,0,5,30\n1,0,9,31\n1,0,1000,30\n";
    let p = TrafficParams::fit(csv, 900.0, 30).unwrap();
    assert!(p.rows().all(|r| r.fit.is_none()));
    assert!(p.to_csv().contains("too_few_vehicles"));
}

#[test]
fn malformed_records_name_their_line() {
    for (csv, line, msg) in [
        (
            "detector,lane,time_s,speed_mps\n1,0,1,30\n1,0,abc,30\n",
            3,
            "not a number",
        ),
        (
            "detector,lane,time_s,speed_mps\n1,0,1,30\n1,-1,2,30\n",
            3,
            "lane",
        ),
        (
            "detector,lane,time_s,speed_mps\n1,0,1,30\n\n1,0,1,30\n",
            4,
            "same time",
        ),
        (
            "detector,lane,time_s,speed_mps\n1,0,1\n",
            2,
            "3 fields, but the header has 4",
        ),
        (
            "detector,lane,time_s,speed_mps\n1,0,1,30,extra\n",
            2,
            "5 fields, but the header has 4",
        ),
        (
            "detector,lane,time_s,speed_mps\n1,0,1,-3\n",
            2,
            "non-negative",
        ),
        (
            "detector,lane,time_s,speed_mps\n1,0,1e300,30\n",
            2,
            "within 2^52 intervals",
        ),
    ] {
        match TrafficParams::fit(csv, 900.0, 2) {
            Err(TrafficError::Line { line: l, why }) => {
                assert_eq!(l, line, "{csv:?}: {why}");
                assert!(why.contains(msg), "{csv:?}: {why}");
            }
            other => panic!("{csv:?}: {other:?}"),
        }
    }
    assert!(matches!(
        TrafficParams::fit("detector,lane,time\n", 900.0, 2),
        Err(TrafficError::Line { line: 1, .. })
    ));
    assert!(
        TrafficParams::from_csv(
            "link,lane,start_s,end_s,speed_mps,mu_t,sigma,count,flag\n1,0,0,900,-2,1,0.5,40,\n"
        )
        .unwrap_err()
        .to_string()
        .contains("line 2")
    );
}

#[test]
fn decisions_match_the_evaluator_by_hand() {
    let t = table();
    let v = t.view();
    let road = Road::from_json(I81).unwrap();
    let mut adv = Advisor::new(
        &v,
        road.clone(),
        params(25.0, 1.0, 0.6),
        AdvisorConfig::default(),
    );
    let ev = Evaluator::new(&v);
    // Leftmost lane (3) of link 1, 600 m before the first drop, at 31 m/s:
    // the adjacent lane runs at 25 m/s (6 m/s slower: no guard).
    let x = road.drops[0].position - 600.0;
    let a = adv
        .advise(
            &Vehicle {
                lane: 3,
                position: x,
                speed: 31.0,
                time: 100.0,
            },
            None,
        )
        .unwrap();
    let want = ev
        .two_lane(31.0, &Lane::with_defaults(25.0, 1.0, 0.6), 600.0)
        .unwrap()
        .probability;
    assert_eq!(a.probability, Some(want));
    assert!((a.distance_to_lane_end.unwrap() - 600.0).abs() < 1e-9);
    assert_eq!(a.lane_changes, 1);
    assert!(!a.speed_guard_applied);
    let expected = if want < 0.9 {
        Decision::ChangeLanes
    } else {
        Decision::Stay
    };
    assert_eq!(a.decision, expected);
    // The second-leftmost lane ends at the second drop.
    let a = adv
        .advise(
            &Vehicle {
                lane: 2,
                position: 100.0,
                speed: 31.0,
                time: 100.0,
            },
            None,
        )
        .unwrap();
    assert!((a.distance_to_lane_end.unwrap() - (road.drops[1].position - 100.0)).abs() < 1e-9);
    // The two rightmost lanes never end.
    for lane in [0, 1] {
        let a = adv
            .advise(
                &Vehicle {
                    lane,
                    position: 100.0,
                    speed: 31.0,
                    time: 100.0,
                },
                None,
            )
            .unwrap();
        assert_eq!(
            (a.decision, a.reason),
            (Decision::Stay, Reason::NotOnEndingLane)
        );
    }
    // No parameters at 4000 s.
    let a = adv
        .advise(
            &Vehicle {
                lane: 3,
                position: x,
                speed: 31.0,
                time: 4000.0,
            },
            None,
        )
        .unwrap();
    assert!(matches!(a.reason, Reason::ParametersMissing(_)));
    // Off the road, or a lane that does not exist there.
    assert!(
        adv.advise(
            &Vehicle {
                lane: 3,
                position: -5.0,
                speed: 31.0,
                time: 1.0
            },
            None
        )
        .is_err()
    );
    assert!(
        adv.advise(
            &Vehicle {
                lane: 3,
                position: road.length() - 1.0,
                speed: 31.0,
                time: 1.0
            },
            None
        )
        .is_err()
    );
}

#[test]
fn close_to_the_end_it_warns_far_away_it_does_not() {
    let t = table();
    let v = t.view();
    let road = Road::from_json(I81).unwrap();
    let mut adv = Advisor::new(
        &v,
        road.clone(),
        params(25.0, 1.0, 0.6),
        AdvisorConfig::default(),
    );
    let drop = road.drops[0].position;
    let near = adv
        .advise(
            &Vehicle {
                lane: 3,
                position: drop - 120.0,
                speed: 31.0,
                time: 1.0,
            },
            None,
        )
        .unwrap();
    assert_eq!(
        (near.decision, near.reason),
        (Decision::ChangeLanes, Reason::ThresholdCrossed)
    );
    let far = adv
        .advise(
            &Vehicle {
                lane: 3,
                position: 10.0,
                speed: 31.0,
                time: 1.0,
            },
            None,
        )
        .unwrap();
    assert_eq!(
        (far.decision, far.reason.clone()),
        (Decision::Stay, Reason::AboveThreshold),
        "P = {:?}",
        far.probability
    );
}

#[test]
fn a_higher_threshold_never_warns_later() {
    let t = table();
    let v = t.view();
    let road = Road::from_json(I81).unwrap();
    let drop = road.drops[0].position;
    let mut adv = Advisor::new(&v, road, params(24.0, 1.2, 0.7), AdvisorConfig::default());
    let mut last_first_warning = f64::INFINITY;
    let mut firsts = Vec::new();
    for threshold in [0.5, 0.8, 0.9, 0.95, 0.99, 0.999] {
        adv.set_threshold(threshold);
        // Drive towards the lane end; note the first position with a warning.
        let first = (0..2000)
            .map(|k| drop - 1900.0 + k as f64)
            .find(|&x| {
                adv.advise(
                    &Vehicle {
                        lane: 3,
                        position: x,
                        speed: 31.0,
                        time: 1.0,
                    },
                    None,
                )
                .unwrap()
                .decision
                    == Decision::ChangeLanes
            })
            .unwrap_or(drop);
        assert!(
            first <= last_first_warning,
            "threshold {threshold} warned at {first}, later than {last_first_warning}"
        );
        last_first_warning = first;
        firsts.push(drop - first);
    }
    eprintln!("first warning, metres before the lane end: {firsts:?}");
    // Not vacuous: the thresholds warn at clearly different places.
    assert!(firsts[5] > firsts[1] + 100.0, "{firsts:?}");
}

#[test]
fn the_speed_guard_applies_exactly_when_speeds_are_close() {
    let t = table();
    let v = t.view();
    let road = Road::from_json(I81).unwrap();
    let x = road.drops[0].position - 800.0;
    let ev = Evaluator::new(&v);
    for (lane_speed, guarded) in [
        (28.0, true),
        (27.0, true),
        (34.0, true),
        (26.9, false),
        (35.1, false),
    ] {
        let mut adv = Advisor::new(
            &v,
            road.clone(),
            params(lane_speed, 1.0, 0.6),
            AdvisorConfig::default(),
        );
        let a = adv
            .advise(
                &Vehicle {
                    lane: 3,
                    position: x,
                    speed: 31.0,
                    time: 1.0,
                },
                None,
            )
            .unwrap();
        assert_eq!(a.speed_guard_applied, guarded, "lane speed {lane_speed}");
        let used = if guarded { 35.0 } else { lane_speed };
        let want = ev
            .two_lane(31.0, &Lane::with_defaults(used, 1.0, 0.6), 800.0)
            .unwrap()
            .probability;
        assert_eq!(a.probability, Some(want), "lane speed {lane_speed}");
    }
}

#[test]
fn toledo_critical_gaps_at_known_inputs() {
    assert!((critical_lead_gap(0.0, 0.0) - 1.353f64.exp()).abs() < 1e-12);
    assert!((critical_lead_gap(1.0, 0.0) - (1.353f64 - 2.7).exp()).abs() < 1e-12);
    assert!((critical_lead_gap(-2.0, 0.0) - (1.353f64 + 0.462).exp()).abs() < 1e-12);
    assert!((critical_lead_gap(0.0, 0.5) - 1.853f64.exp()).abs() < 1e-12);
    assert!((critical_lag_gap(0.0, 0.0) - 1.429f64.exp()).abs() < 1e-12);
    assert!((critical_lag_gap(2.0, 0.0) - (1.429f64 + 0.942).exp()).abs() < 1e-12);
    assert!(
        (critical_lag_gap(-3.0, 0.0) - 1.429f64.exp()).abs() < 1e-12,
        "a slower lag vehicle does not shrink the gap"
    );
}

#[test]
fn the_safety_check_refuses_short_gaps() {
    // With the random terms at zero: lead needs 3.87 m, lag 4.17 m at equal speeds.
    let n = |lead: f64, lag: f64| Neighbours {
        lead: Some((lead, 30.0)),
        lag: Some((lag, 30.0)),
    };
    assert_eq!(
        gaps_are_safe(30.0, &n(3.0, 10.0), (0.0, 0.0)),
        (false, true)
    );
    assert_eq!(
        gaps_are_safe(30.0, &n(10.0, 4.0), (0.0, 0.0)),
        (true, false)
    );
    assert_eq!(
        gaps_are_safe(30.0, &n(10.0, 10.0), (0.0, 0.0)),
        (true, true)
    );
    // A fast lag vehicle needs a longer gap.
    assert_eq!(
        gaps_are_safe(
            30.0,
            &Neighbours {
                lead: None,
                lag: Some((10.0, 33.0))
            },
            (0.0, 0.0)
        ),
        (true, false)
    );
    // In the advisor: below the threshold, but the lead gap is 1 m.
    let t = table();
    let v = t.view();
    let road = Road::from_json(I81).unwrap();
    let drop = road.drops[0].position;
    let mut adv = Advisor::new(&v, road, params(25.0, 1.0, 0.6), AdvisorConfig::default());
    let ego = Vehicle {
        lane: 3,
        position: drop - 120.0,
        speed: 31.0,
        time: 1.0,
    };
    let mut rng = SafetyRng::new(3);
    let short = Neighbours {
        lead: Some((1.0, 31.0)),
        lag: Some((200.0, 31.0)),
    };
    let a = adv.advise(&ego, Some((&short, &mut rng))).unwrap();
    assert_eq!(a.decision, Decision::Stay);
    assert!(
        matches!(
            a.reason,
            Reason::UnsafeGap {
                lead: true,
                lag: false
            }
        ),
        "{:?}",
        a.reason
    );
    let wide = Neighbours {
        lead: Some((300.0, 31.0)),
        lag: Some((300.0, 31.0)),
    };
    let a = adv.advise(&ego, Some((&wide, &mut rng))).unwrap();
    assert_eq!(a.decision, Decision::ChangeLanes);
}

#[test]
fn safety_random_terms_are_seeded_and_have_the_right_spread() {
    let mut a = SafetyRng::new(9);
    let mut b = SafetyRng::new(9);
    let n = 40_000;
    let (mut s_lead, mut s_lag) = (0.0, 0.0);
    for _ in 0..n {
        let x = a.draw();
        assert_eq!(x, b.draw());
        s_lead += x.0 * x.0;
        s_lag += x.1 * x.1;
    }
    let (sd_lead, sd_lag) = ((s_lead / n as f64).sqrt(), (s_lag / n as f64).sqrt());
    // SE of a sample sd: sd / sqrt(2n).
    assert!(
        (sd_lead - 1.112).abs() < 4.0 * 1.112 / (2.0 * n as f64).sqrt(),
        "{sd_lead}"
    );
    assert!(
        (sd_lag - 0.742).abs() < 4.0 * 0.742 / (2.0 * n as f64).sqrt(),
        "{sd_lag}"
    );
    assert_ne!(SafetyRng::new(10).draw(), SafetyRng::new(9).draw());
}

#[test]
fn i81_link_lengths_are_the_papers() {
    let road = Road::from_json(I81).unwrap();
    let ft: Vec<f64> = road.links.iter().map(|l| l.length / FOOT).collect();
    for (got, want) in ft
        .iter()
        .zip([3275.312, 2998.360, 2490.507, 1798.360, 1632.506])
    {
        assert!((got - want).abs() < 1e-9);
    }
    let lanes: Vec<u32> = road.links.iter().map(|l| l.lanes).collect();
    assert_eq!(lanes, [4, 4, 3, 3, 2]);
}

#[test]
fn two_lanes_from_a_continuing_lane_use_the_several_lane_model() {
    let t = table();
    let v = t.view();
    // Four lanes to two at once: the leftmost lane needs two changes.
    let road = Road::from_json(
        r#"{"links": [{"id": "a", "length": 2000, "lanes": 4}, {"id": "b", "length": 500, "lanes": 2}],
            "drops": [{"after_link": "a", "sign_distance": 800}]}"#,
    )
    .unwrap();
    let mut p = TrafficParams::default();
    // Speeds 31 -> 24 -> 18 differ by more than the guard (4 m/s) at each step.
    for (lane, speed, mu_t, sigma) in [(2, 24.0, 1.1, 0.6), (1, 18.0, 1.0, 0.5)] {
        p.push(LaneTraffic {
            link: "a".into(),
            lane,
            start: 0.0,
            end: 900.0,
            fit: Some((speed, mu_t, sigma)),
            count: 300,
        });
    }
    let mut adv = Advisor::new(&v, road, p, AdvisorConfig::default());
    let a = adv
        .advise(
            &Vehicle {
                lane: 3,
                position: 900.0,
                speed: 31.0,
                time: 10.0,
            },
            None,
        )
        .unwrap();
    assert_eq!(a.lane_changes, 2);
    let mut ev = Evaluator::new(&v);
    assert!(!a.speed_guard_applied);
    let lanes = [
        Lane::with_defaults(24.0, 1.1, 0.6),
        Lane::with_defaults(18.0, 1.0, 0.5),
    ];
    let want = ev.probability(31.0, &lanes, 1100.0).unwrap().probability;
    assert_eq!(a.probability, Some(want));
    assert!(
        want < ev.two_lane(31.0, &lanes[0], 1100.0).unwrap().probability,
        "two changes are harder than one"
    );
    // Lane 2 needs one change, into lane 1.
    let a = adv
        .advise(
            &Vehicle {
                lane: 2,
                position: 900.0,
                speed: 31.0,
                time: 10.0,
            },
            None,
        )
        .unwrap();
    assert_eq!(a.lane_changes, 1);
    let want = ev
        .two_lane(31.0, &Lane::with_defaults(18.0, 1.0, 0.5), 1100.0)
        .unwrap()
        .probability;
    assert_eq!(a.probability, Some(want));
    // The guard applies pair by pair: an ego at 21 m/s sees lane 2 at 24
    // (within 4: used as 25), then lane 1 at 18, 7 below 25 (kept).
    let a = adv
        .advise(
            &Vehicle {
                lane: 3,
                position: 900.0,
                speed: 21.0,
                time: 10.0,
            },
            None,
        )
        .unwrap();
    assert!(a.speed_guard_applied);
    let guarded = [
        Lane::with_defaults(25.0, 1.1, 0.6),
        Lane::with_defaults(18.0, 1.0, 0.5),
    ];
    assert_eq!(
        a.probability,
        Some(ev.probability(21.0, &guarded, 1100.0).unwrap().probability)
    );
}

/// Averaging weights each fit by its headway count, sums the counts, keeps
/// an interval no part fitted unfitted, and leaves one part as it is.
#[test]
fn traffic_averages_are_count_weighted_per_interval() {
    use lanecast::advisor::traffic::{LaneTraffic, TrafficParams};
    let row = |fit: Option<(f64, f64, f64)>, count| LaneTraffic {
        link: "1".into(),
        lane: 0,
        start: 0.0,
        end: 900.0,
        fit,
        count,
    };
    let mut a = TrafficParams::default();
    a.push(row(Some((30.0, 1.0, 0.5)), 100));
    let mut b = TrafficParams::default();
    b.push(row(Some((20.0, 2.0, 1.0)), 300));
    let mut c = TrafficParams::default();
    c.push(row(None, 7));
    let m = TrafficParams::average(&[a.clone(), b, c.clone()]);
    let r = m.at("1", 0, 10.0).unwrap();
    assert_eq!(r.count, 407);
    let (v, mu, sg) = r.fit.unwrap();
    assert!((v - 22.5).abs() < 1e-12 && (mu - 1.75).abs() < 1e-12 && (sg - 0.875).abs() < 1e-12);
    assert_eq!(TrafficParams::average(std::slice::from_ref(&a)), a);
    assert_eq!(
        TrafficParams::average(&[c]).at("1", 0, 0.0).unwrap().fit,
        None
    );
}
