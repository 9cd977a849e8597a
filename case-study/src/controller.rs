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
//! advised at the first drop is advised again at the second (the lane-drop
//! paper keeps the advisor on for the leftmost lane of links 3 and 4).

use super::CaseStudyError;
use super::demand::Kind;
use lanecast::advisor::road::Road;
use lanecast::advisor::{Advisor, Decision, Neighbours, Reason, SafetyRng, Vehicle};
use lanecast::model::ModelError;

/// SUMO's default lane-change mode.
pub const LANE_CHANGE_MODE_DEFAULT: i32 = 1621;
/// The default without strategic lane changes: a smart car leaves an ending
/// lane when the advisor says so, not when SUMO's model would.
pub const LANE_CHANGE_MODE_ADVISED: i32 = 1620;

/// How the advisor's advice combines with SUMO's own lane-change model for
/// a smart car on an ending lane.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AdviceMode {
    /// The advisor decides when the car starts leaving: SUMO's strategic
    /// changes are off until P falls below p_l (the issue's reading of the
    /// paper's smart cars).
    #[default]
    Replaces,
    /// SUMO's own model stays on and the advice comes on top: the car also
    /// leaves as soon as P falls below p_l and the gap is safe, so advice
    /// can only make a departure earlier.
    Adds,
}

impl AdviceMode {
    /// Whether this is the default, [`AdviceMode::Replaces`].
    pub fn is_replaces(&self) -> bool {
        *self == AdviceMode::Replaces
    }
}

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
    /// and lag gaps is the gate, as in the lane-drop paper's VISSIM runs; SUMO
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

/// The adaptive threshold: p_l for the cars armed for a drop, set every
/// round from what a roadside unit at the drop measures — the density and
/// mean speed of the target lane (the leftmost lane that continues) over
/// `zone_m` before the drop, smoothed over `smoothing_s` — and the share
/// of equipped cars:
///
/// * share < `min_share`: **no advice** (the car is left to SUMO's own lane
///   changing, like a plain car);
/// * density ≤ `free_density` without a queue: `p_free`, by default **no
///   advice**: in free flow every lane end is passed without trouble, and
///   an early merge only moves a car into a lane that is no faster — or
///   the early advice that keeps the stream from breaking down, when
///   `p_free` is given;
/// * share > `max_share`: **no advice** either: when most cars are
///   equipped, early merges crowd the continuing lanes upstream of the
///   drop instead of spreading the merges (the lane-drop paper's reading of its
///   4600 and 4800 veh/h results at r = 70 %);
/// * a queue (mean speed below `queue_speed_ratio` × the speed limit):
///   `p_high` (merge as early as the gaps allow), or no advice with
///   `silent_in_queue` (once the queue has formed, cars that merge early
///   only join it sooner);
/// * in between, p_l rises linearly from `p_low` at `free_density` to
///   `p_high` at `full_density`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdaptiveRule {
    /// Length of the measurement zone before each drop (m).
    pub zone_m: f64,
    /// Target-lane density (veh/km) at or below which there is no advice.
    pub free_density: f64,
    /// Target-lane density (veh/km) from which p_l = `p_high`.
    pub full_density: f64,
    /// p_l just above `free_density`.
    pub p_low: f64,
    /// p_l in dense traffic or a queue.
    pub p_high: f64,
    /// Mean speed / speed limit below which the zone holds a queue.
    pub queue_speed_ratio: f64,
    /// Equipped share below which there is no advice.
    pub min_share: f64,
    /// Equipped share above which there is no advice (1: no limit; left out
    /// of the serialised rule, and so of the run keys, when 1).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub max_share: f64,
    /// p_l in free flow (density ≤ `free_density`, no queue); `None`, the
    /// default (left out of the serialised rule): no advice.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p_free: Option<f64>,
    /// No advice in a queue instead of `p_high` (false, the default, is
    /// left out of the serialised rule).
    #[serde(default, skip_serializing_if = "is_false")]
    pub silent_in_queue: bool,
    /// Time constant of the smoothing of density and speed (s).
    pub smoothing_s: f64,
    /// Which controller semantics a run of this rule used, so that its run
    /// key changes with them: 1 (records without the field) kept the mode
    /// of a car the rule did not advise when it stood still or had been
    /// released, so "no advice" was not quite a plain car; 2
    /// ([`ADAPTIVE_REVISION`]) makes it exactly one.
    #[serde(default = "revision_1")]
    pub revision: u32,
}

/// The controller semantics of the adaptive rule that this lanecast runs
/// (see [`AdaptiveRule::revision`]).
pub const ADAPTIVE_REVISION: u32 = 2;

fn revision_1() -> u32 {
    1
}

fn one() -> f64 {
    1.0
}

fn is_one(x: &f64) -> bool {
    *x == 1.0
}

fn is_false(x: &bool) -> bool {
    !*x
}

impl Default for AdaptiveRule {
    fn default() -> AdaptiveRule {
        AdaptiveRule {
            zone_m: 500.0,
            free_density: 12.0,
            full_density: 30.0,
            p_low: 0.75,
            p_high: 0.99,
            queue_speed_ratio: 0.6,
            min_share: 0.05,
            max_share: 1.0,
            p_free: None,
            silent_in_queue: false,
            smoothing_s: 60.0,
            revision: ADAPTIVE_REVISION,
        }
    }
}

impl AdaptiveRule {
    /// p_l for a zone with `density` (veh/km) and mean `speed` (m/s), a
    /// speed limit `limit` and an equipped `share`; `None`: no advice.
    pub fn threshold(&self, density: f64, speed: f64, limit: f64, share: f64) -> Option<f64> {
        if share < self.min_share || share > self.max_share {
            return None;
        }
        if speed < self.queue_speed_ratio * limit {
            return (!self.silent_in_queue).then_some(self.p_high);
        }
        if density <= self.free_density {
            return self.p_free;
        }
        let w = ((density - self.free_density) / (self.full_density - self.free_density).max(1e-9))
            .clamp(0.0, 1.0);
        Some(self.p_low + (self.p_high - self.p_low) * w)
    }

    /// The keys of [`AdaptiveRule::with_overrides`], in the order of the
    /// fields they set.
    pub const KEYS: [&'static str; 11] = [
        "zone",
        "free",
        "full",
        "low",
        "high",
        "queue",
        "share",
        "max_share",
        "p_free",
        "silent_in_queue",
        "smoothing",
    ];

    /// This rule with the `KEY=NUMBER,...` pairs of `text` (the text of
    /// `--adaptive-rule`) set, checked as a whole by
    /// [`AdaptiveRule::validate`]. The keys ([`AdaptiveRule::KEYS`]) set
    /// `zone_m`, `free_density`, `full_density`, `p_low`, `p_high`,
    /// `queue_speed_ratio`, `min_share`, `max_share`, `p_free`,
    /// `silent_in_queue` (0 or 1) and `smoothing_s`; the error names the
    /// pair that is wrong, or what the rule as a whole lacks.
    pub fn with_overrides(&self, text: &str) -> Result<AdaptiveRule, CaseStudyError> {
        let mut r = *self;
        for super::pairs::KeyNumber {
            pair,
            key,
            value: v,
        } in super::pairs::key_numbers(text, &AdaptiveRule::KEYS)?
        {
            let field = match key {
                "zone" => &mut r.zone_m,
                "free" => &mut r.free_density,
                "full" => &mut r.full_density,
                "low" => &mut r.p_low,
                "high" => &mut r.p_high,
                "queue" => &mut r.queue_speed_ratio,
                "share" => &mut r.min_share,
                "max_share" => &mut r.max_share,
                "smoothing" => &mut r.smoothing_s,
                "p_free" => {
                    r.p_free = Some(v);
                    continue;
                }
                "silent_in_queue" => {
                    if v != 0.0 && v != 1.0 {
                        return Err(CaseStudyError::invalid(format!(
                            "`{pair}`: silent_in_queue must be 0 or 1"
                        )));
                    }
                    r.silent_in_queue = v == 1.0;
                    continue;
                }
                _ => {
                    return Err(CaseStudyError::invalid(format!(
                        "`{pair}`: key `{key}` is in AdaptiveRule::KEYS but has no field (a bug in lanecast: please report it)"
                    )));
                }
            };
            *field = v;
        }
        r.validate()?;
        Ok(r)
    }

    /// Checks the parameters; the error names every condition the rule
    /// breaks, in the keys of [`AdaptiveRule::with_overrides`].
    pub fn validate(&self) -> Result<(), CaseStudyError> {
        let r = self;
        let revision = format!("revision {ADAPTIVE_REVISION} (the rule this lanecast runs)");
        let checks = [
            (r.zone_m > 0.0, "zone > 0"),
            (r.free_density >= 0.0, "free >= 0"),
            (r.full_density > r.free_density, "free < full"),
            ((0.0..=1.0).contains(&r.p_low), "0 <= low <= 1"),
            ((r.p_low..=1.0).contains(&r.p_high), "low <= high <= 1"),
            (
                (0.0..=1.0).contains(&r.queue_speed_ratio),
                "0 <= queue <= 1",
            ),
            ((0.0..=1.0).contains(&r.min_share), "0 <= share <= 1"),
            (
                (r.min_share..=1.0).contains(&r.max_share),
                "share <= max_share <= 1",
            ),
            (
                r.p_free.is_none_or(|p| (0.0..=1.0).contains(&p)),
                "0 <= p_free <= 1",
            ),
            (r.smoothing_s >= 0.0, "smoothing >= 0"),
            (r.revision == ADAPTIVE_REVISION, revision.as_str()),
        ];
        let broken: Vec<&str> = checks.iter().filter(|c| !c.0).map(|c| c.1).collect();
        if broken.is_empty() {
            Ok(())
        } else {
            Err(CaseStudyError::invalid(format!(
                "adaptive rule {self:?} needs {}",
                broken.join(", ")
            )))
        }
    }
}

/// The smoothed measurements of one drop's zone.
#[derive(Clone, Copy, Debug, Default)]
struct Zone {
    density: f64,
    speed: f64,
    seen: bool,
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
    /// The adaptive threshold, the speed limit (m/s) and the equipped share.
    adaptive: Option<(AdaptiveRule, f64, f64)>,
    zones: Vec<Zone>,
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
            adaptive: None,
            zones: vec![Zone::default(); road.drops.len()],
        }
    }

    /// The same controller with p_l set by `rule` every round (speed limit
    /// `limit` in m/s); the equipped share is that of the kinds given.
    pub fn with_adaptive(mut self, rule: AdaptiveRule, limit: f64) -> Controller<'a, 't> {
        let smart = self.kinds.iter().filter(|k| k.0 == Kind::Smart).count();
        let share = smart as f64 / self.kinds.len().max(1) as f64;
        self.adaptive = Some((rule, limit, share));
        self
    }

    /// The adaptive threshold's current p_l at drop `k` (`None`: no
    /// advice, or no adaptive rule).
    pub fn adaptive_threshold(&self, k: usize) -> Option<f64> {
        let (rule, limit, share) = self.adaptive?;
        let z = self.zones.get(k)?;
        rule.threshold(
            z.density,
            if z.seen { z.speed } else { limit },
            limit,
            share,
        )
    }

    /// Updates the zones' smoothed density and speed from this round.
    fn measure(&mut self, dt: f64) {
        let Some((rule, limit, _)) = self.adaptive else {
            return;
        };
        let alpha = if rule.smoothing_s > 0.0 {
            (dt / rule.smoothing_s).min(1.0)
        } else {
            1.0
        };
        for (k, d) in self.road.drops.iter().enumerate() {
            let target = d.lanes_after.saturating_sub(1) as usize;
            let lo = d.position - rule.zone_m;
            let (mut n, mut v) = (0usize, 0.0);
            for &(x, _, speed) in self.by_lane.get(target).into_iter().flatten() {
                if x >= lo && x <= d.position {
                    n += 1;
                    v += speed;
                }
            }
            let density = n as f64 / (rule.zone_m / 1000.0);
            let speed = if n > 0 { v / n as f64 } else { limit };
            let z = &mut self.zones[k];
            if z.seen {
                z.density += alpha * (density - z.density);
                z.speed += alpha * (speed - z.speed);
            } else {
                *z = Zone {
                    density,
                    speed,
                    seen: true,
                };
            }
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

    /// The mode of a plain car at `t`: SUMO's default, or under
    /// [`Reaction::Signs`] [`LANE_CHANGE_MODE_HOLD`] on an ending lane
    /// before the drop's first sign.
    fn plain_mode(&self, t: &Tracked) -> i32 {
        let hold = self.reaction == Reaction::Signs
            && self
                .road
                .lane_end(t.lane, t.x)
                .is_some_and(|e| t.x < self.road.drops[e.drop].sign_position);
        if hold {
            LANE_CHANGE_MODE_HOLD
        } else {
            LANE_CHANGE_MODE_DEFAULT
        }
    }

    /// The mode of a smart car that is armed (not released) on a lane that
    /// ends. `replaces`: strategic changes off until the advice releases
    /// it (under [`Reaction::Signs`] keep-right changes too, as for a held
    /// plain car, and the sign does not release it). `adds`: a plain car's
    /// mode, so that the advice can only make a departure earlier.
    fn armed_mode(&self, t: &Tracked) -> i32 {
        match (self.advice, self.reaction) {
            (AdviceMode::Replaces, Reaction::Lc2013) => LANE_CHANGE_MODE_ADVISED,
            (AdviceMode::Replaces, Reaction::Signs) => LANE_CHANGE_MODE_HOLD,
            (AdviceMode::Adds, _) => self.plain_mode(t),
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
        self.measure(dt);
        for k in 0..self.active.len() {
            let i = self.active[k];
            let Some(mut t) = self.tracked[i as usize].take() else {
                continue;
            };
            let r = self.round_for(i, &mut t, time, out);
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
        out: &mut Vec<Command>,
    ) -> Result<(), ModelError> {
        if !t.smart || self.advisor.is_none() {
            // Under `signs`, hold the ending lane until the drop's first sign.
            let mode = self.plain_mode(t);
            Self::set_mode(t, i, mode, out);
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
        }
        if let (Some(_), Some((_, drop))) = (self.adaptive, end) {
            match self.adaptive_threshold(drop) {
                // No advice: exactly a plain car (its mode, no evaluation),
                // until the zone asks for advice again; so a run in which
                // the rule never advises is its baseline, command for
                // command.
                None => {
                    let mode = self.plain_mode(t);
                    Self::set_mode(t, i, mode, out);
                    return Ok(());
                }
                Some(p) => {
                    if let Some(a) = self.advisor.as_deref_mut() {
                        a.set_threshold(p);
                    }
                }
            }
        }
        // The mode while not released; a released car has SUMO's default.
        if !t.released {
            let mode = if end.is_some() {
                self.armed_mode(t)
            } else {
                self.plain_mode(t)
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
    use lanecast::advisor::traffic::TrafficParams;
    use lanecast::advisor::{AdvisorConfig, road::Road};

    /// The shipped default table (built into lanecast by its default
    /// `bundled-table` feature).
    fn shipped_table() -> lanecast::format::Table {
        lanecast::format::bundled_table().expect("lanecast's bundled table")
    }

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
        run_with(
            AdviceMode::Replaces,
            Reaction::Lc2013,
            execution,
            threshold,
            path,
            rounds,
        )
    }

    fn run_with(
        advice: AdviceMode,
        reaction: Reaction,
        execution: Execution,
        threshold: f64,
        path: impl Fn(u32) -> (f64, u32),
        rounds: u32,
    ) -> (Vec<(u32, Command)>, Counts) {
        let road = road();
        let table = shipped_table();
        let view = table.view();
        let config = AdvisorConfig {
            threshold,
            ..AdvisorConfig::default()
        };
        let mut advisor = Advisor::new(&view, road.clone(), params(&road), config);
        let kinds = vec![(Kind::Smart, 30.0), (Kind::Car, 30.0)];
        let mut c = Controller::with_reaction(
            &road,
            Some(&mut advisor),
            kinds,
            7,
            advice,
            execution,
            reaction,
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
        let table = shipped_table();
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

    /// Every key of `--adaptive-rule` sets its own field and only it; a bad
    /// pair or a rule that fails [`AdaptiveRule::validate`] is refused with
    /// the pair or the rule named.
    #[test]
    fn adaptive_rule_overrides_set_each_named_field() {
        let d = AdaptiveRule::default();
        let text = "zone=300,free=8,full=40,low=0.8,high=0.97,queue=0.5,share=0.1,max_share=0.9,p_free=0.95,silent_in_queue=1,smoothing=30";
        assert_eq!(text.split(',').count(), AdaptiveRule::KEYS.len());
        let r = d.with_overrides(text).unwrap();
        let want = AdaptiveRule {
            zone_m: 300.0,
            free_density: 8.0,
            full_density: 40.0,
            p_low: 0.8,
            p_high: 0.97,
            queue_speed_ratio: 0.5,
            min_share: 0.1,
            max_share: 0.9,
            p_free: Some(0.95),
            silent_in_queue: true,
            smoothing_s: 30.0,
            revision: ADAPTIVE_REVISION,
        };
        assert_eq!(r, want);
        // Each pair alone changes its field and leaves the others.
        for (pair, key) in text.split(',').zip(AdaptiveRule::KEYS) {
            let one = d.with_overrides(pair).unwrap();
            assert_ne!(one, d, "{key}");
            let json = |x: &AdaptiveRule| serde_json::to_value(x).unwrap();
            let (a, b) = (json(&one), json(&d));
            let changed: Vec<_> = a
                .as_object()
                .unwrap()
                .iter()
                .filter(|(k, v)| b.get(k.as_str()) != Some(*v))
                .collect();
            assert_eq!(changed.len(), 1, "{key}: {changed:?}");
        }
        assert_eq!(d.with_overrides("").unwrap(), d);
        for (bad, says) in [
            ("silent_in_queue=2", "0 or 1"),
            ("speed=3", "unknown key `speed`"),
            ("low=inf", "not a finite number"),
            ("low", "KEY=NUMBER"),
            ("free=50", "needs free < full"),
            ("high=1.5", "needs low <= high <= 1"),
        ] {
            let e = d.with_overrides(bad).unwrap_err().to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    /// The rule: no advice below the share or in free flow, p_high in a
    /// queue, linear in between; bad parameters are refused.
    #[test]
    fn the_adaptive_rule_follows_density_queue_and_share() {
        let r = AdaptiveRule::default();
        assert_eq!(r.threshold(30.0, 30.0, 31.3, 0.01), None);
        assert_eq!(r.threshold(5.0, 30.0, 31.3, 0.4), None);
        assert_eq!(r.threshold(5.0, 10.0, 31.3, 0.4), Some(0.99));
        assert_eq!(r.threshold(21.0, 30.0, 31.3, 0.4), Some(0.75 + 0.24 * 0.5));
        assert_eq!(r.threshold(80.0, 30.0, 31.3, 0.4), Some(0.99));
        assert!(r.validate().is_ok());
        let bad = AdaptiveRule {
            full_density: 5.0,
            ..r
        };
        assert!(bad.validate().is_err());
        // Above max_share: no advice, even in a queue.
        let capped = AdaptiveRule {
            max_share: 0.5,
            ..r
        };
        assert_eq!(capped.threshold(80.0, 10.0, 31.3, 0.7), None);
        assert_eq!(capped.threshold(80.0, 10.0, 31.3, 0.4), Some(0.99));
        assert!(
            AdaptiveRule {
                max_share: 0.01,
                ..r
            }
            .validate()
            .is_err()
        );
        // p_free advises in free flow; silent_in_queue withholds advice in
        // a queue; neither touches the dense band.
        let early = AdaptiveRule {
            p_free: Some(0.99),
            silent_in_queue: true,
            ..r
        };
        assert_eq!(early.threshold(5.0, 30.0, 31.3, 0.4), Some(0.99));
        assert_eq!(early.threshold(5.0, 10.0, 31.3, 0.4), None);
        assert_eq!(early.threshold(80.0, 10.0, 31.3, 0.4), None);
        assert_eq!(
            early.threshold(21.0, 30.0, 31.3, 0.4),
            r.threshold(21.0, 30.0, 31.3, 0.4)
        );
        assert_eq!(early.threshold(5.0, 30.0, 31.3, 0.01), None);
        assert!(
            AdaptiveRule {
                p_free: Some(1.5),
                ..r
            }
            .validate()
            .is_err()
        );
        let json = serde_json::to_string(&early).unwrap();
        assert!(
            json.contains("\"p_free\":0.99") && json.contains("\"silent_in_queue\":true"),
            "{json}"
        );
        assert_eq!(serde_json::from_str::<AdaptiveRule>(&json).unwrap(), early);
        // The default max_share (1) is left out of the serialised rule; the
        // revision is always in it, and a rule serialised before it existed
        // reads as revision 1 (so its records are never served for this
        // controller).
        let json = serde_json::to_string(&r).unwrap();
        assert!(!json.contains("max_share"), "{json}");
        assert!(
            !json.contains("p_free") && !json.contains("silent_in_queue"),
            "{json}"
        );
        assert!(json.contains("\"revision\":2"), "{json}");
        let back: AdaptiveRule = serde_json::from_str(&json).unwrap();
        assert_eq!(back, r);
        let old: AdaptiveRule = serde_json::from_str(&json.replace(",\"revision\":2", "")).unwrap();
        assert_eq!(old.revision, 1);
        assert!(old.validate().is_err());
        assert!(
            serde_json::to_string(&capped)
                .unwrap()
                .contains("\"max_share\":0.5")
        );
    }

    /// In a controller the zone before drop 1 is measured from the target
    /// lane: empty, there is no advice and the armed car keeps SUMO's mode;
    /// a dense, slow target lane makes p_l = p_high and the car is armed.
    #[test]
    fn the_adaptive_controller_measures_the_zone_before_the_drop() {
        let road = road();
        let table = shipped_table();
        let view = table.view();
        let mut advisor =
            Advisor::new(&view, road.clone(), params(&road), AdvisorConfig::default());
        // v0 smart; v1..=20 plain cars.
        let mut kinds = vec![(Kind::Smart, 30.0)];
        kinds.extend(std::iter::repeat_n((Kind::Car, 30.0), 20));
        // (One equipped car in 21: below the default minimum share.)
        let rule = AdaptiveRule {
            smoothing_s: 0.0,
            min_share: 0.0,
            ..AdaptiveRule::default()
        };
        let mut c = Controller::new(
            &road,
            &mut advisor,
            kinds,
            3,
            AdviceMode::Replaces,
            Execution::Sumo,
        )
        .with_adaptive(rule, 31.3);
        let mut out = Vec::new();
        c.step(
            0.0,
            &[Observation {
                vehicle: 0,
                x: 100.0,
                lane: 3,
            }],
            &mut out,
        )
        .unwrap();
        assert_eq!(c.adaptive_threshold(0), None);
        assert!(out.iter().all(|c| *c
            != Command::LaneChangeMode {
                vehicle: 0,
                mode: LANE_CHANGE_MODE_ADVISED
            }));
        // 20 cars in lane 2 within 500 m of the drop, crawling (2 m/s).
        let mut obs = vec![Observation {
            vehicle: 0,
            x: 101.0,
            lane: 3,
        }];
        for k in 1..=20u32 {
            obs.push(Observation {
                vehicle: k,
                x: 520.0 + 20.0 * f64::from(k),
                lane: 2,
            });
        }
        out.clear();
        c.step(1.0, &obs, &mut out).unwrap();
        for o in &mut obs[1..] {
            o.x += 2.0;
        }
        obs[0].x += 2.0;
        out.clear();
        c.step(2.0, &obs, &mut out).unwrap();
        assert_eq!(c.adaptive_threshold(0), Some(0.99));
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

    /// Under `Reaction::Signs` an armed smart car holds the ending lane like
    /// a plain car: with `adds` until the first sign (200 m) or its release,
    /// whichever comes first; with `replaces` the sign does not release it.
    #[test]
    fn smart_cars_under_signs_hold_until_the_sign_or_the_advice() {
        let mode = |mode| Command::LaneChangeMode { vehicle: 0, mode };
        let drive = |r: u32| (20.0 * f64::from(r), 3);
        // p_l so low that the advice never releases the car before 400 m.
        let (adds, counts) = run_with(
            AdviceMode::Adds,
            Reaction::Signs,
            Execution::Sumo,
            1e-9,
            drive,
            20,
        );
        assert_eq!(counts.advised, 0);
        assert_eq!(
            adds,
            [
                (0, mode(LANE_CHANGE_MODE_HOLD)),
                (10, mode(LANE_CHANGE_MODE_DEFAULT))
            ]
        );
        let (replaces, _) = run_with(
            AdviceMode::Replaces,
            Reaction::Signs,
            Execution::Sumo,
            1e-9,
            drive,
            20,
        );
        assert_eq!(replaces, [(0, mode(LANE_CHANGE_MODE_HOLD))]);
        // p_l = 0.999999: released (SUMO's model) and commanded at once,
        // before the sign.
        let (early, counts) = run_with(
            AdviceMode::Adds,
            Reaction::Signs,
            Execution::Sumo,
            0.999_999,
            |r| (100.0 + 20.0 * f64::from(r), 3),
            3,
        );
        assert_eq!(counts.commanded, 1, "{early:?}");
        assert_eq!(
            early,
            [
                (0, mode(LANE_CHANGE_MODE_HOLD)),
                (0, mode(LANE_CHANGE_MODE_DEFAULT)),
                (
                    0,
                    Command::ChangeLane {
                        vehicle: 0,
                        lane: 2
                    }
                ),
            ]
        );
    }

    /// With the adaptive rule saying "no advice" (the share is above
    /// `max_share`), a controlled run sends SUMO exactly the commands of
    /// the baseline controller (no advisor): its paired change is zero by
    /// construction, not by luck. Random traffic: cars that stop, start,
    /// change lanes and pass both drops and both signs.
    #[test]
    fn no_advice_from_the_adaptive_rule_is_the_baseline() {
        let road = road();
        let table = shipped_table();
        let view = table.view();
        let mut advisor =
            Advisor::new(&view, road.clone(), params(&road), AdvisorConfig::default());
        let n = 40u32;
        let kinds: Vec<(Kind, f64)> = (0..n)
            .map(|i| (if i % 5 == 0 { Kind::Car } else { Kind::Smart }, 30.0))
            .collect();
        for advice in [AdviceMode::Adds, AdviceMode::Replaces] {
            let mut base = Controller::with_reaction(
                &road,
                None,
                kinds.clone(),
                3,
                advice,
                Execution::Sumo,
                Reaction::Signs,
            );
            let rule = AdaptiveRule {
                max_share: 0.5,
                ..AdaptiveRule::default()
            };
            let mut adaptive = Controller::with_reaction(
                &road,
                Some(&mut advisor),
                kinds.clone(),
                3,
                advice,
                Execution::Sumo,
                Reaction::Signs,
            )
            .with_adaptive(rule, 31.3);
            // A small counter-based stream for the traffic.
            let mut state = 0x9e37_79b9_7f4a_7c15u64;
            let mut next = move || {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 33) as f64 / f64::from(1u32 << 31)
            };
            let mut pos: Vec<(f64, u32)> =
                (0..n).map(|i| (-20.0 * f64::from(i), 3 - i % 4)).collect();
            let (mut a_log, mut b_log) = (Vec::new(), Vec::new());
            for r in 0..200u32 {
                let mut obs = Vec::new();
                for (i, p) in pos.iter_mut().enumerate() {
                    // Stop one round in four, else 0..40 m.
                    let dx = if next() < 0.25 { 0.0 } else { 40.0 * next() };
                    p.0 += dx;
                    let lanes = road
                        .link_at(p.0.max(0.0))
                        .map_or(2, |l| road.links[l].lanes);
                    if p.0 >= 0.0 && next() < 0.05 && p.1 > 0 {
                        p.1 -= 1;
                    }
                    p.1 = p.1.min(lanes - 1);
                    if p.0 >= 0.0 && p.0 < 3000.0 {
                        obs.push(Observation {
                            vehicle: i as u32,
                            x: p.0,
                            lane: p.1,
                        });
                    }
                }
                let (mut a, mut b) = (Vec::new(), Vec::new());
                adaptive.step(f64::from(r), &obs, &mut a).unwrap();
                base.step(f64::from(r), &obs, &mut b).unwrap();
                a_log.push(a);
                b_log.push(b);
            }
            assert_eq!(adaptive.counts().evaluations, 0);
            let sent: usize = b_log.iter().map(Vec::len).sum();
            assert!(sent > 40, "traffic too thin: {sent} commands");
            for (r, (a, b)) in a_log.iter().zip(&b_log).enumerate() {
                assert_eq!(a, b, "{advice:?}: round {r} differs");
            }
        }
    }
}
