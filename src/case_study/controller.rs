//! The advisory's controller, without the simulator: each control round it
//! is given where every vehicle is, and it answers with the commands for
//! the simulator (lane-change modes and lane changes). The TraCI loop of
//! [`super::run::controlled`] only moves positions in and commands out, so
//! everything the advisory decides is tested here on hand-made traffic.
//!
//! A smart car on a lane that ends ahead is *armed* for that lane end: the
//! advisor is asked every round until P falls below the threshold (the car
//! is then *released*: SUMO's own lane changing may move it) and the
//! safety check passes (the change is *commanded*). When the car's lane or
//! the lane end ahead of it changes — it changed lanes, or passed a drop
//! its lane survives — it is re-armed for the next lane end, so a car
//! advised at the first drop is advised again at the second (the seed
//! paper keeps the advisor on for the leftmost lane of links 3 and 4).

use super::demand::Kind;
use super::run::{AdviceMode, LANE_CHANGE_MODE_ADVISED, LANE_CHANGE_MODE_DEFAULT};
use crate::advisor::road::Road;
use crate::advisor::{Advisor, Decision, Neighbours, Reason, SafetyRng, Vehicle};
use crate::model::ModelError;

/// How a commanded lane change is carried out.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Execution {
    /// SUMO's own gap acceptance decides when the requested change happens
    /// (lane-change mode bits 8–9 = 2: respect the others' speed and brake
    /// gaps).
    #[default]
    Sumo,
    /// The change is executed at once: the advisor's check of Toledo's lead
    /// and lag gaps is the gate, as in the seed paper's VISSIM runs; SUMO
    /// only avoids immediate collisions (bits 8–9 = 1).
    Toledo,
}

impl Execution {
    /// Whether this is the default, [`Execution::Sumo`].
    pub fn is_sumo(&self) -> bool {
        *self == Execution::Sumo
    }
}

/// How plain cars react to a lane that ends ahead.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Reaction {
    /// SUMO's LC2013 model throughout: its strategic look-ahead decides
    /// when a car leaves the ending lane (in the peak, within about 1200 ft
    /// of the entry).
    #[default]
    Lc2013,
    /// VISSIM-like: a plain car keeps the ending lane (strategic and
    /// keep-right changes off on it) until it passes the drop's first
    /// lane-end sign, then SUMO's model decides.
    Signs,
}

impl Reaction {
    /// Whether this is the default, [`Reaction::Lc2013`].
    pub fn is_lc2013(&self) -> bool {
        *self == Reaction::Lc2013
    }
}

/// SUMO's default mode without strategic and keep-right changes (bits 0–1
/// and 6–7 = 0): a plain car before the first sign under [`Reaction::Signs`].
pub const LANE_CHANGE_MODE_HOLD: i32 = LANE_CHANGE_MODE_DEFAULT - 1 - 64;

/// SUMO's lane-change mode with bits 8–9 set to 1 (avoid immediate
/// collisions, ignore safe gaps): for [`Execution::Toledo`] changes.
pub fn immediate(mode: i32) -> i32 {
    (mode & !0b11_0000_0000) | 0b01_0000_0000
}

/// One vehicle seen in a control round.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// Vehicle index (`v{index}`).
    pub vehicle: u32,
    /// Road coordinate of the front (m).
    pub x: f64,
    /// Lane, 0 = rightmost.
    pub lane: u32,
}

/// What the simulator is to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    /// Set the vehicle's lane-change mode (SUMO's bit set).
    LaneChangeMode {
        /// Vehicle index.
        vehicle: u32,
        /// The mode.
        mode: i32,
    },
    /// Change to `lane` (one to the right of the current lane).
    ChangeLane {
        /// Vehicle index.
        vehicle: u32,
        /// Target lane, 0 = rightmost.
        lane: u32,
    },
}

/// What the controller has done so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Advisor evaluations.
    pub evaluations: u64,
    /// Lane changes commanded.
    pub commanded: u64,
    /// Evaluations below the threshold held back by the safety check.
    pub held_back: u64,
    /// Releases (a car may be released once per lane end).
    pub advised: u64,
    /// Distinct cars released at least once.
    pub advised_vehicles: u64,
    /// Times a car was re-armed for a further lane end.
    pub rearmed: u64,
}

#[derive(Clone, Debug)]
struct Tracked {
    smart: bool,
    length: f64,
    x: f64,
    lane: u32,
    /// Mean speed over the last control period (m/s).
    speed: f64,
    /// The (lane, drop) the current advice belongs to; `None` on a lane
    /// that does not end ahead.
    armed_for: Option<(u32, usize)>,
    released: bool,
    commanded: bool,
    ever_released: bool,
    /// The lane-change mode last set (smart cars).
    mode: i32,
    round: u64,
}

/// The controller of one run.
#[derive(Debug)]
pub struct Controller<'a, 't> {
    road: Road,
    /// `None`: no advice (a baseline that only needs [`Reaction::Signs`]).
    advisor: Option<&'a mut Advisor<'t>>,
    reaction: Reaction,
    advice: AdviceMode,
    execution: Execution,
    rng: SafetyRng,
    /// (kind, desired speed) by vehicle index.
    kinds: Vec<(Kind, f64)>,
    /// Each index's rank in the order of the ids as strings ("v10" < "v2"),
    /// so that the safety check draws its random terms in one order.
    rank: Vec<u32>,
    tracked: Vec<Option<Tracked>>,
    active: Vec<u32>,
    previous: Vec<u32>,
    by_lane: Vec<Vec<(f64, f64, f64)>>,
    round: u64,
    time: f64,
    counts: Counts,
}

impl<'a, 't> Controller<'a, 't> {
    /// A controller for vehicles `v0..` with `kinds[i]` = (kind, desired
    /// speed) of `v{i}`; `seed` seeds the safety check.
    pub fn new(
        road: &Road,
        advisor: &'a mut Advisor<'t>,
        kinds: Vec<(Kind, f64)>,
        seed: u64,
        advice: AdviceMode,
        execution: Execution,
    ) -> Controller<'a, 't> {
        Controller::with_reaction(
            road,
            Some(advisor),
            kinds,
            seed,
            advice,
            execution,
            Reaction::Lc2013,
        )
    }

    /// [`Controller::new`] with plain cars reacting by `reaction`, and
    /// without advice when `advisor` is `None` (smart cars then drive as
    /// plain cars).
    pub fn with_reaction(
        road: &Road,
        advisor: Option<&'a mut Advisor<'t>>,
        kinds: Vec<(Kind, f64)>,
        seed: u64,
        advice: AdviceMode,
        execution: Execution,
        reaction: Reaction,
    ) -> Controller<'a, 't> {
        let slots = kinds.len();
        let ids: Vec<String> = (0..slots).map(|i| format!("v{i}")).collect();
        let mut by_id: Vec<u32> = (0..slots as u32).collect();
        by_id.sort_unstable_by(|&a, &b| ids[a as usize].cmp(&ids[b as usize]));
        let mut rank = vec![0u32; slots];
        for (r, &i) in by_id.iter().enumerate() {
            rank[i as usize] = r as u32;
        }
        let lanes = road.links.iter().map(|l| l.lanes).max().unwrap_or(1) as usize;
        Controller {
            road: road.clone(),
            advisor,
            reaction,
            advice,
            execution,
            rng: SafetyRng::new(seed),
            kinds,
            rank,
            tracked: vec![None; slots],
            active: Vec::new(),
            previous: Vec::new(),
            by_lane: vec![Vec::new(); lanes],
            round: 0,
            time: 0.0,
            counts: Counts::default(),
        }
    }

    /// The counts so far.
    pub fn counts(&self) -> Counts {
        self.counts
    }

    /// Whether vehicle `i` is released (for tests and reports).
    pub fn is_released(&self, i: u32) -> bool {
        self.tracked
            .get(i as usize)
            .and_then(Option::as_ref)
            .is_some_and(|t| t.released)
    }

    fn set_mode(t: &mut Tracked, vehicle: u32, mode: i32, out: &mut Vec<Command>) {
        if t.mode != mode {
            t.mode = mode;
            out.push(Command::LaneChangeMode { vehicle, mode });
        }
    }

    /// The mode of a smart car that is armed (not released) on a lane that
    /// ends: strategic changes off when the advice replaces them.
    fn armed_mode(&self) -> i32 {
        match self.advice {
            AdviceMode::Replaces => LANE_CHANGE_MODE_ADVISED,
            AdviceMode::Adds => LANE_CHANGE_MODE_DEFAULT,
        }
    }

    /// One control round at `time`: the vehicles now in the network (any
    /// order; indices beyond the kinds given to [`Controller::new`] are
    /// ignored). Appends the commands to `out`.
    pub fn step(
        &mut self,
        time: f64,
        observed: &[Observation],
        out: &mut Vec<Command>,
    ) -> Result<(), ModelError> {
        self.round += 1;
        let round = self.round;
        let dt = (time - self.time).max(1e-9);
        self.time = time;
        std::mem::swap(&mut self.active, &mut self.previous);
        self.active.clear();
        let lanes = self.by_lane.len() as u32;
        for o in observed {
            let i = o.vehicle as usize;
            if i >= self.kinds.len() {
                continue;
            }
            let lane = o.lane.min(lanes - 1);
            self.active.push(o.vehicle);
            match &mut self.tracked[i] {
                Some(t) => {
                    t.speed = ((o.x - t.x) / dt).max(0.0);
                    t.x = o.x;
                    t.lane = lane;
                    t.round = round;
                }
                slot @ None => {
                    let (kind, desired) = self.kinds[i];
                    *slot = Some(Tracked {
                        smart: kind == Kind::Smart,
                        length: if kind == Kind::Hgv { 16.5 } else { 4.9 },
                        x: o.x,
                        lane,
                        // Inserted at the desired speed.
                        speed: desired,
                        armed_for: None,
                        released: false,
                        commanded: false,
                        ever_released: false,
                        mode: LANE_CHANGE_MODE_DEFAULT,
                        round,
                    });
                }
            }
        }
        let rank = &self.rank;
        self.active.sort_unstable_by_key(|&i| rank[i as usize]);
        // Vehicles that left the network are not observed any more.
        for &i in &self.previous {
            if self.tracked[i as usize]
                .as_ref()
                .is_some_and(|t| t.round != round)
            {
                self.tracked[i as usize] = None;
            }
        }
        // Each lane's vehicles by road position: lane -> [(x, length, speed)].
        for v in &mut self.by_lane {
            v.clear();
        }
        for &i in &self.active {
            if let Some(t) = &self.tracked[i as usize] {
                self.by_lane[t.lane as usize].push((t.x, t.length, t.speed));
            }
        }
        for v in &mut self.by_lane {
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        let armed_mode = self.armed_mode();
        for k in 0..self.active.len() {
            let i = self.active[k];
            let Some(mut t) = self.tracked[i as usize].take() else {
                continue;
            };
            let r = self.round_for(i, &mut t, time, armed_mode, out);
            self.tracked[i as usize] = Some(t);
            r?;
        }
        Ok(())
    }

    /// The advisory for one smart car in one round.
    fn round_for(
        &mut self,
        i: u32,
        t: &mut Tracked,
        time: f64,
        armed_mode: i32,
        out: &mut Vec<Command>,
    ) -> Result<(), ModelError> {
        if !t.smart || self.advisor.is_none() {
            if self.reaction == Reaction::Signs {
                // Hold the ending lane until the drop's first sign.
                let hold = self
                    .road
                    .lane_end(t.lane, t.x)
                    .is_some_and(|e| t.x < self.road.drops[e.drop].sign_position);
                let mode = if hold {
                    LANE_CHANGE_MODE_HOLD
                } else {
                    LANE_CHANGE_MODE_DEFAULT
                };
                Self::set_mode(t, i, mode, out);
            }
            return Ok(());
        }
        // The lane end this car's advice is for; re-armed when it changes.
        let end = if self.road.link_at(t.x).is_some() && t.lane < self.lanes_at(t.x) {
            self.road.lane_end(t.lane, t.x).map(|e| (t.lane, e.drop))
        } else {
            None
        };
        if end != t.armed_for {
            if (t.released || t.commanded) && end.is_some() {
                self.counts.rearmed += 1;
            }
            t.armed_for = end;
            t.released = false;
            t.commanded = false;
            let mode = if end.is_some() {
                armed_mode
            } else {
                LANE_CHANGE_MODE_DEFAULT
            };
            Self::set_mode(t, i, mode, out);
        }
        if end.is_none() || t.commanded || t.lane < 1 || t.speed <= 0.0 {
            return Ok(());
        }
        let target = &self.by_lane[t.lane as usize - 1];
        let lead = target
            .iter()
            .find(|&&(p, _, _)| p > t.x)
            .map(|&(p, len, v)| (p - len - t.x, v));
        let lag = target
            .iter()
            .rev()
            .find(|&&(p, _, _)| p <= t.x)
            .map(|&(p, _, v)| (t.x - t.length - p, v));
        let n = Neighbours { lead, lag };
        let v = Vehicle {
            lane: t.lane,
            position: t.x,
            speed: t.speed,
            time,
        };
        self.counts.evaluations += 1;
        let Some(advisor) = self.advisor.as_deref_mut() else {
            return Ok(());
        };
        let advice = advisor.advise(&v, Some((&n, &mut self.rng)))?;
        // Once P is below the threshold (or cannot be evaluated) the car may
        // leave: SUMO's own model takes over, and the change is commanded
        // as soon as the safety check passes.
        let release = !matches!(advice.reason, Reason::AboveThreshold);
        let command = advice.decision == Decision::ChangeLanes;
        if matches!(advice.reason, Reason::UnsafeGap { .. }) {
            self.counts.held_back += 1;
        }
        if release && !t.released {
            t.released = true;
            self.counts.advised += 1;
            if !t.ever_released {
                t.ever_released = true;
                self.counts.advised_vehicles += 1;
            }
            Self::set_mode(t, i, LANE_CHANGE_MODE_DEFAULT, out);
        }
        if command {
            t.commanded = true;
            if self.execution == Execution::Toledo {
                let m = immediate(t.mode);
                Self::set_mode(t, i, m, out);
            }
            out.push(Command::ChangeLane {
                vehicle: i,
                lane: t.lane - 1,
            });
            self.counts.commanded += 1;
        }
        Ok(())
    }

    fn lanes_at(&self, x: f64) -> u32 {
        self.road.link_at(x).map_or(0, |l| self.road.links[l].lanes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::advisor::traffic::TrafficParams;
    use crate::advisor::{AdvisorConfig, road::Road};

    /// Four lanes to three at 1000 m, three to two at 2000 m, 3000 m long.
    fn road() -> Road {
        Road::from_json(
            r#"{"name": "test", "length_unit": "m", "links": [
                {"id": "a", "length": 1000, "lanes": 4},
                {"id": "b", "length": 1000, "lanes": 3},
                {"id": "c", "length": 1000, "lanes": 2}
            ], "drops": [
                {"after_link": "a", "sign_distance": 800},
                {"after_link": "b", "sign_distance": 500}
            ]}"#,
        )
        .expect("test road")
    }

    fn params(road: &Road) -> TrafficParams {
        let mut csv = String::from("link,lane,start_s,end_s,speed_mps,mu_t,sigma,count,flag\n");
        for l in &road.links {
            for lane in 0..l.lanes {
                csv += &format!("{},{lane},0,100000,30,1.2,0.5,100,\n", l.id);
            }
        }
        TrafficParams::from_csv(&csv).expect("params")
    }

    fn run_one(
        execution: Execution,
        threshold: f64,
        path: impl Fn(u32) -> (f64, u32),
        rounds: u32,
    ) -> (Vec<(u32, Command)>, Counts) {
        let road = road();
        let table = crate::format::shipped_table();
        let view = table.view();
        let config = AdvisorConfig {
            threshold,
            ..AdvisorConfig::default()
        };
        let mut advisor = Advisor::new(&view, road.clone(), params(&road), config);
        let kinds = vec![(Kind::Smart, 30.0), (Kind::Car, 30.0)];
        let mut c = Controller::new(
            &road,
            &mut advisor,
            kinds,
            7,
            AdviceMode::Replaces,
            execution,
        );
        let mut all = Vec::new();
        let mut out = Vec::new();
        for r in 0..rounds {
            let (x, lane) = path(r);
            out.clear();
            // A plain car far behind in the target lanes (free gaps).
            let obs = [
                Observation {
                    vehicle: 0,
                    x,
                    lane,
                },
                Observation {
                    vehicle: 1,
                    x: 5.0,
                    lane: 0,
                },
            ];
            c.step(f64::from(r), &obs, &mut out).unwrap();
            all.extend(out.iter().map(|&o| (r, o)));
        }
        (all, c.counts())
    }

    /// One smart car drives in the leftmost lane towards drop 1 at 30 m/s;
    /// after the commanded change it is in lane 2, which ends at drop 2:
    /// it is re-armed, advised and commanded again there.
    #[test]
    fn a_smart_car_is_advised_and_commanded_at_both_drops() {
        // Lane 3 until the first command, then lane 2 (the change is
        // instantaneous here), then lane 1 after the second.
        let changes = std::cell::RefCell::new(Vec::<u32>::new());
        let path = |r: u32| {
            let x = 100.0 + 30.0 * f64::from(r);
            let c = changes.borrow();
            let lane = 3 - c.len() as u32;
            (x, lane)
        };
        // Drive, feeding back each ChangeLane into the path.
        let road = road();
        let table = crate::format::shipped_table();
        let view = table.view();
        let config = AdvisorConfig {
            threshold: 0.99,
            ..AdvisorConfig::default()
        };
        let mut advisor = Advisor::new(&view, road.clone(), params(&road), config);
        let kinds = vec![(Kind::Smart, 30.0)];
        let mut c = Controller::new(
            &road,
            &mut advisor,
            kinds,
            7,
            AdviceMode::Replaces,
            Execution::Sumo,
        );
        let mut out = Vec::new();
        let mut log = Vec::new();
        for r in 0..95 {
            let (x, lane) = path(r);
            out.clear();
            c.step(
                f64::from(r),
                &[Observation {
                    vehicle: 0,
                    x,
                    lane,
                }],
                &mut out,
            )
            .unwrap();
            for cmd in &out {
                log.push((r, x, *cmd));
                if let Command::ChangeLane { lane, .. } = cmd {
                    changes.borrow_mut().push(*lane);
                }
            }
        }
        let commanded: Vec<(f64, u32)> = log
            .iter()
            .filter_map(|&(_, x, c)| match c {
                Command::ChangeLane { lane, .. } => Some((x, lane)),
                _ => None,
            })
            .collect();
        assert_eq!(commanded.len(), 2, "{log:?}");
        assert_eq!(commanded[0].1, 2);
        assert!(
            commanded[0].0 < 1000.0,
            "first change before drop 1: {log:?}"
        );
        assert_eq!(commanded[1].1, 1);
        assert!(
            commanded[1].0 > 1000.0 && commanded[1].0 < 2000.0,
            "second change between the drops: {log:?}"
        );
        let k = c.counts();
        assert_eq!(
            (k.commanded, k.advised, k.advised_vehicles, k.rearmed),
            (2, 2, 1, 1)
        );
        // Strategic changes off on entry, back on at each release, off again
        // when re-armed on lane 2, and on for good in lane 1 (it continues).
        let modes: Vec<i32> = log
            .iter()
            .filter_map(|&(_, _, c)| match c {
                Command::LaneChangeMode { mode, .. } => Some(mode),
                _ => None,
            })
            .collect();
        assert_eq!(
            modes,
            [
                LANE_CHANGE_MODE_ADVISED,
                LANE_CHANGE_MODE_DEFAULT,
                LANE_CHANGE_MODE_ADVISED,
                LANE_CHANGE_MODE_DEFAULT
            ]
        );
    }

    /// Under `Reaction::Signs` a plain car on the ending lane holds it
    /// (strategic and keep-right off) until the first sign, then gets
    /// SUMO's mode back; on a lane that continues it is left alone.
    #[test]
    fn plain_cars_hold_the_ending_lane_until_the_sign() {
        let road = road();
        let sign = road.drops[0].sign_position;
        assert_eq!(sign, 200.0);
        let mut c = Controller::with_reaction(
            &road,
            None,
            vec![(Kind::Car, 30.0), (Kind::Smart, 30.0)],
            1,
            AdviceMode::Replaces,
            Execution::Sumo,
            Reaction::Signs,
        );
        let mut log = Vec::new();
        for r in 0..20u32 {
            let x = 20.0 * f64::from(r);
            let mut out = Vec::new();
            let obs = [
                Observation {
                    vehicle: 0,
                    x,
                    lane: 3,
                },
                Observation {
                    vehicle: 1,
                    x,
                    lane: 0,
                },
            ];
            c.step(f64::from(r), &obs, &mut out).unwrap();
            log.extend(out.into_iter().map(|o| (x, o)));
        }
        assert_eq!(
            log,
            [
                (
                    0.0,
                    Command::LaneChangeMode {
                        vehicle: 0,
                        mode: LANE_CHANGE_MODE_HOLD
                    }
                ),
                (
                    200.0,
                    Command::LaneChangeMode {
                        vehicle: 0,
                        mode: LANE_CHANGE_MODE_DEFAULT
                    }
                ),
            ]
        );
        assert_eq!(LANE_CHANGE_MODE_HOLD, 1556);
    }

    /// Far from the lane end P is above the threshold: no command; a plain
    /// car is never advised; with the Toledo execution a command comes with
    /// a mode whose bits 8–9 are 1.
    #[test]
    fn commands_follow_the_threshold_and_the_execution() {
        // Standing still at x = 100 in lane 3 (speed 0 after the first
        // round): evaluated only in the first round, far from the end.
        let (cmds, counts) = run_one(Execution::Sumo, 0.5, |_| (100.0, 3), 5);
        assert_eq!(counts.commanded, 0);
        assert_eq!(counts.evaluations, 1);
        assert_eq!(
            cmds,
            [(
                0,
                Command::LaneChangeMode {
                    vehicle: 0,
                    mode: LANE_CHANGE_MODE_ADVISED
                }
            )]
        );
        // Close to the end with p_l = 0.999999: released and commanded at
        // once (the target lane is empty next to it).
        let (cmds, counts) = run_one(
            Execution::Toledo,
            0.999_999,
            |r| (900.0 + 30.0 * f64::from(r), 3),
            2,
        );
        assert_eq!(counts.commanded, 1, "{cmds:?}");
        // Armed (strategic off), released (SUMO's model on), then the
        // change with bits 8-9 = 1 (executed at once).
        let mode = |mode| Command::LaneChangeMode { vehicle: 0, mode };
        assert_eq!(
            cmds,
            [
                (0, mode(LANE_CHANGE_MODE_ADVISED)),
                (0, mode(LANE_CHANGE_MODE_DEFAULT)),
                (0, mode(immediate(LANE_CHANGE_MODE_DEFAULT))),
                (
                    0,
                    Command::ChangeLane {
                        vehicle: 0,
                        lane: 2
                    }
                ),
            ]
        );
        assert_eq!(immediate(LANE_CHANGE_MODE_DEFAULT), 1365);
        assert!(cmds.iter().all(|(_, c)| match c {
            Command::ChangeLane { vehicle, .. } | Command::LaneChangeMode { vehicle, .. } =>
                *vehicle == 0,
        }));
    }
}
