//! Traffic demand of the case study (lane-drop paper, Section 2.2.1): vehicles
//! generated here with a seeded counter-based RNG, so that every run of a
//! seed inserts the same vehicles, and SUMO's route file written from them.
//!
//! * Arrivals: a Poisson process of `base_flow` veh/h, `peak_flow` between
//!   the peak's start and end.
//! * Kinds: heavy goods vehicles (HGV) at `hgv_offpeak` / `hgv_peak` of all
//!   vehicles, smart cars at `smart` of all vehicles, the rest plain cars.
//! * Desired speeds uniform between 67 and 80 mph, as explicit speed
//!   factors over the 70 mph limit (SUMO rejects a uniform speedFactor
//!   distribution).
//! * Each vehicle enters on a uniformly random lane at its desired speed.

use super::CaseStudyError;
use lanecast::rng::philox4x32_10;
use std::fmt::Write as _;

/// Metres per second in one mph.
pub const MPH: f64 = 0.447_04;

/// Vehicle kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    /// A car with SUMO's own lane-change model.
    Car,
    /// A car whose lane changes at lane drops the advisor starts.
    Smart,
    /// A heavy goods vehicle.
    Hgv,
}

impl Kind {
    /// The SUMO vType id.
    pub fn type_id(self) -> &'static str {
        match self {
            Kind::Car => "car",
            Kind::Smart => "smart",
            Kind::Hgv => "hgv",
        }
    }
}

/// What to generate.
#[derive(Clone, Debug, PartialEq)]
pub struct DemandSpec {
    /// Flow outside the peak (veh/h).
    pub base_flow: f64,
    /// Flow in the peak (veh/h).
    pub peak_flow: f64,
    /// Peak start and end (s).
    pub peak: (f64, f64),
    /// Simulated duration (s).
    pub duration: f64,
    /// HGV share outside the peak.
    pub hgv_offpeak: f64,
    /// HGV share in the peak.
    pub hgv_peak: f64,
    /// Smart-car share r.
    pub smart: f64,
    /// Desired speeds, uniform between these (m/s).
    pub desired_speed: (f64, f64),
    /// Speed limit (m/s): speed factors are desired speed / limit.
    pub speed_limit: f64,
    /// Lanes of the first link.
    pub entry_lanes: u32,
    /// RNG seed.
    pub seed: u64,
}

impl DemandSpec {
    /// The lane-drop paper's demand for peak flow `q_p` veh/h and smart share `r`.
    pub fn paper(q_p: f64, r: f64, seed: u64) -> DemandSpec {
        DemandSpec {
            base_flow: 2400.0,
            peak_flow: q_p,
            peak: (3600.0, 7200.0),
            duration: 9000.0,
            hgv_offpeak: 0.20,
            hgv_peak: 0.15,
            smart: r,
            desired_speed: (67.0 * MPH, 80.0 * MPH),
            speed_limit: 70.0 * MPH,
            entry_lanes: 4,
            seed,
        }
    }

    /// Checks the numbers: flows positive, shares in [0, 1] and adding up.
    pub fn validate(&self) -> Result<(), CaseStudyError> {
        let ok = |x: f64| x.is_finite() && x >= 0.0;
        if !(ok(self.base_flow) && ok(self.peak_flow) && self.base_flow + self.peak_flow > 0.0) {
            return Err(CaseStudyError::invalid(format!(
                "flows {} and {} veh/h must be >= 0 and not both 0",
                self.base_flow, self.peak_flow
            )));
        }
        for (name, share) in [
            ("HGV off-peak", self.hgv_offpeak),
            ("HGV peak", self.hgv_peak),
            ("smart", self.smart),
        ] {
            if !(0.0..=1.0).contains(&share) {
                return Err(CaseStudyError::invalid(format!(
                    "{name} share {share} must be in [0, 1]"
                )));
            }
        }
        if self.smart + self.hgv_offpeak.max(self.hgv_peak) > 1.0 + 1e-12 {
            return Err(CaseStudyError::invalid(format!(
                "smart share {} plus HGV share {} exceeds 1",
                self.smart,
                self.hgv_offpeak.max(self.hgv_peak)
            )));
        }
        let (lo, hi) = self.desired_speed;
        if !(lo > 0.0 && hi >= lo && self.speed_limit > 0.0) {
            return Err(CaseStudyError::invalid(
                "desired speeds and the speed limit must be positive, low first",
            ));
        }
        if self.entry_lanes == 0
            || !self.duration.is_finite()
            || self.duration <= 0.0
            || self.peak.0 > self.peak.1
        {
            return Err(CaseStudyError::invalid(
                "need at least one entry lane, a positive duration and peak start <= end",
            ));
        }
        Ok(())
    }
}

/// One inserted vehicle.
#[derive(Clone, Debug, PartialEq)]
pub struct Departure {
    /// Index in order of departure (the id is `v{index}`).
    pub index: u64,
    /// Departure time (s).
    pub time: f64,
    /// Kind.
    pub kind: Kind,
    /// Desired speed / speed limit.
    pub speed_factor: f64,
    /// Entry lane (0 = rightmost).
    pub lane: u32,
}

/// Uniform in (0, 1) with 53 random bits, from one Philox block.
fn uniform(w0: u32, w1: u32) -> f64 {
    let bits = (u64::from(w0) << 21) | u64::from(w1 >> 11);
    (bits as f64 + 0.5) / 9_007_199_254_740_992.0
}

/// Generates the departures of `spec` (which must be valid), in time order.
pub fn generate(spec: &DemandSpec) -> Vec<Departure> {
    let key = [spec.seed as u32, (spec.seed >> 32) as u32];
    let mut out = Vec::new();
    let mut t = 0.0f64;
    let mut k = 0u64;
    loop {
        let w = philox4x32_10([k as u32, (k >> 32) as u32, 0, 0x6465_6d61], key);
        let v = philox4x32_10([k as u32, (k >> 32) as u32, 1, 0x6465_6d61], key);
        let in_peak = |t: f64| t >= spec.peak.0 && t < spec.peak.1;
        let rate = if in_peak(t) {
            spec.peak_flow
        } else {
            spec.base_flow
        } / 3600.0;
        // Exponential gap at the current rate; a gap that crosses a rate
        // change restarts there (memorylessness keeps the process exact).
        let gap = if rate > 0.0 {
            -uniform(w[0], w[1]).ln() / rate
        } else {
            f64::INFINITY
        };
        let boundary = [spec.peak.0, spec.peak.1]
            .into_iter()
            .filter(|&b| b > t)
            .fold(f64::INFINITY, f64::min);
        if t + gap >= boundary && boundary < spec.duration {
            t = boundary;
            k += 1;
            continue;
        }
        t += gap;
        if t >= spec.duration {
            break;
        }
        let hgv = if in_peak(t) {
            spec.hgv_peak
        } else {
            spec.hgv_offpeak
        };
        let u = uniform(w[2], w[3]);
        let kind = if u < spec.smart {
            Kind::Smart
        } else if u < spec.smart + hgv {
            Kind::Hgv
        } else {
            Kind::Car
        };
        let (lo, hi) = spec.desired_speed;
        let speed = lo + (hi - lo) * uniform(v[0], v[1]);
        let lane =
            ((uniform(v[2], v[3]) * f64::from(spec.entry_lanes)) as u32).min(spec.entry_lanes - 1);
        out.push(Departure {
            index: out.len() as u64,
            time: t,
            kind,
            speed_factor: speed / spec.speed_limit,
            lane,
        });
        k += 1;
    }
    out
}

/// The calibration knobs: SUMO's LC2013 lane-change parameters, its
/// simulation-wide lane-change options and the heavy goods vehicles'
/// Wiedemann 99 accelerations.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Behaviour {
    /// `lcStrategic`: eagerness for strategic changes (a larger value starts
    /// leaving an ending lane earlier; SUMO looks about 10 s × speed × this
    /// far ahead).
    pub lc_strategic: f64,
    /// `lcCooperative`: willingness to make room (0..1).
    pub lc_cooperative: f64,
    /// `lcSpeedGain`: eagerness for changes that gain speed.
    pub lc_speed_gain: f64,
    /// `lcAssertive`: acceptance of smaller gaps (>= 1).
    pub lc_assertive: f64,
    /// `lcKeepRight`: eagerness to keep to the right lane (SUMO's default 1).
    pub lc_keep_right: f64,
    /// SUMO's `--lanechange.overtake-right`: vehicles may pass on the right,
    /// as on a US freeway and in VISSIM's "free lane selection" (SUMO's
    /// default forbids it: a right lane then keeps below the speed of the
    /// lane to its left).
    #[serde(default)]
    pub overtake_right: bool,
    /// SUMO's `--lanechange.duration` (s): how long a lane change takes;
    /// 0 (SUMO's default) changes lanes within one step.
    #[serde(default)]
    pub lane_change_duration: f64,
    /// HGVs' W99 `cc8`, the desired acceleration from standstill (m/s²).
    /// SUMO's W99 takes its accelerations from cc8/cc9 alone (a vType's
    /// `accel` does not limit them), so without this HGVs would accelerate
    /// like cars (SUMO's default 3.5 m/s²).
    #[serde(default = "w99_cc8")]
    pub hgv_cc8: f64,
    /// HGVs' W99 `cc9`, the desired acceleration at 80 km/h (m/s²; SUMO's
    /// default 1.5).
    #[serde(default = "w99_cc9")]
    pub hgv_cc9: f64,
}

fn w99_cc8() -> f64 {
    3.5
}

fn w99_cc9() -> f64 {
    1.5
}

impl Behaviour {
    /// The simulation-wide options of this behaviour, for SUMO's command line.
    pub fn sumo_options(&self) -> Vec<String> {
        let mut v = Vec::new();
        if self.overtake_right {
            v.extend(["--lanechange.overtake-right".into(), "true".into()]);
        }
        if self.lane_change_duration > 0.0 {
            v.extend([
                "--lanechange.duration".into(),
                self.lane_change_duration.to_string(),
            ]);
        }
        v
    }
}

impl Behaviour {
    /// The keys of [`Behaviour::with_overrides`], in the order of the fields.
    pub const KEYS: [&'static str; 9] = [
        "lc_strategic",
        "lc_cooperative",
        "lc_speed_gain",
        "lc_assertive",
        "lc_keep_right",
        "overtake_right",
        "lane_change_duration",
        "hgv_cc8",
        "hgv_cc9",
    ];

    /// This behaviour with the `KEY=VALUE` pairs of `text` (separated by
    /// commas) changed, e.g. `lc_strategic=2,hgv_cc8=1.2`: the keys are the
    /// field names ([`Behaviour::KEYS`]), `overtake_right` takes 0 or 1.
    /// Every value is checked against what SUMO accepts (lcCooperative in
    /// 0..=1, lcAssertive and the HGV accelerations above 0, the others at
    /// least 0, all finite); the error names the pair and what it must be.
    pub fn with_overrides(&self, text: &str) -> Result<Behaviour, CaseStudyError> {
        let mut b = *self;
        for super::pairs::KeyNumber {
            pair,
            key,
            value: v,
        } in super::pairs::key_numbers(text, &Behaviour::KEYS)?
        {
            let (field, ok, what) = match key {
                "lc_strategic" => (&mut b.lc_strategic, v >= 0.0, "at least 0"),
                "lc_cooperative" => (&mut b.lc_cooperative, (0.0..=1.0).contains(&v), "in 0..=1"),
                "lc_speed_gain" => (&mut b.lc_speed_gain, v >= 0.0, "at least 0"),
                "lc_assertive" => (&mut b.lc_assertive, v > 0.0, "above 0"),
                "lc_keep_right" => (&mut b.lc_keep_right, v >= 0.0, "at least 0"),
                "lane_change_duration" => (&mut b.lane_change_duration, v >= 0.0, "at least 0 s"),
                "hgv_cc8" => (&mut b.hgv_cc8, v > 0.0, "above 0 m/s²"),
                "hgv_cc9" => (&mut b.hgv_cc9, v > 0.0, "above 0 m/s²"),
                "overtake_right" => {
                    if v != 0.0 && v != 1.0 {
                        return Err(CaseStudyError::invalid(format!(
                            "`{pair}`: overtake_right must be 0 or 1"
                        )));
                    }
                    b.overtake_right = v == 1.0;
                    continue;
                }
                _ => {
                    return Err(CaseStudyError::invalid(format!(
                        "`{pair}`: key `{key}` is in Behaviour::KEYS but has no field (a bug in lanecast: please report it)"
                    )));
                }
            };
            if !ok {
                return Err(CaseStudyError::invalid(format!(
                    "`{pair}`: {key} must be {what}"
                )));
            }
            *field = v;
        }
        Ok(b)
    }
}

impl Default for Behaviour {
    /// SUMO's defaults.
    fn default() -> Behaviour {
        Behaviour {
            lc_strategic: 1.0,
            lc_cooperative: 1.0,
            lc_speed_gain: 1.0,
            lc_assertive: 1.0,
            lc_keep_right: 1.0,
            overtake_right: false,
            lane_change_duration: 0.0,
            hgv_cc8: w99_cc8(),
            hgv_cc9: w99_cc9(),
        }
    }
}

/// The vehicle types: North American dimensions, Wiedemann 99 car following
/// with the lane-drop paper's Table 2 values (CC0 = 4.92 ft = 1.5 m standstill
/// distance as SUMO's minGap, CC1 = 0.9 s, CC2 = 13.12 ft = 4.0 m), the
/// lane-change parameters of `b` and its HGV accelerations (cc8, cc9).
pub fn vtypes_xml(b: &Behaviour) -> String {
    let w99 = format!(
        r#"carFollowModel="W99" minGap="1.50" cc1="0.90" cc2="4.00" laneChangeModel="LC2013" lcStrategic="{}" lcCooperative="{}" lcSpeedGain="{}" lcAssertive="{}" lcKeepRight="{}""#,
        b.lc_strategic, b.lc_cooperative, b.lc_speed_gain, b.lc_assertive, b.lc_keep_right
    );
    let mut s = String::new();
    let hgv = format!(r#" cc8="{}" cc9="{}""#, b.hgv_cc8, b.hgv_cc9);
    for (id, class, length, width, accel, decel, w99_accel) in [
        ("car", "passenger", 4.90, 1.90, 2.6, 4.0, ""),
        ("smart", "passenger", 4.90, 1.90, 2.6, 4.0, ""),
        ("hgv", "truck", 16.50, 2.60, 1.0, 3.0, hgv.as_str()),
    ] {
        let _ = writeln!(
            s,
            r#"    <vType id="{id}" vClass="{class}" length="{length:.2}" width="{width:.2}" accel="{accel}" decel="{decel}" maxSpeed="40" {w99}{w99_accel}/>"#
        );
    }
    s
}

/// The route file: vehicle types, the route over `edges`, and every
/// departure with its explicit speed factor and lane.
pub fn routes_xml(departures: &[Departure], edges: &[String], behaviour: &Behaviour) -> String {
    let mut s = String::from("<routes>\n");
    s += &vtypes_xml(behaviour);
    let _ = writeln!(s, r#"    <route id="road" edges="{}"/>"#, edges.join(" "));
    for d in departures {
        let _ = writeln!(
            s,
            r#"    <vehicle id="v{}" type="{}" route="road" depart="{:.2}" departLane="{}" departSpeed="desired" speedFactor="{:.4}"/>"#,
            d.index,
            d.kind.type_id(),
            d.time,
            d.lane,
            d.speed_factor
        );
    }
    s += "</routes>\n";
    s
}

/// The placebo perturbation: delays one departure by `shift` seconds —
/// the first at or after `from` that stays before the next departure by
/// more than `shift` + 0.01 s (the route file writes times to 0.01 s, so
/// the order is kept). Returns the index of the delayed departure, or
/// `None` where there is none (nothing is changed then).
///
/// A car that leaves half a second late changes nothing a driver would
/// notice, so the paired change of a run with it against its baseline
/// measures how far chance alone moves a paired result.
pub fn delay_one_departure(deps: &mut [Departure], from: f64, shift: f64) -> Option<usize> {
    let i = (0..deps.len()).find(|&i| {
        deps[i].time >= from
            && deps
                .get(i + 1)
                .is_none_or(|next| next.time - deps[i].time > shift + 0.01)
    })?;
    deps[i].time += shift;
    Some(i)
}

/// The placebo perturbation as large as the advice: each smart car that
/// departs at or after `from` leaves `shift` seconds later with
/// probability 1/2 — a coin per car drawn from `seed` and the car's index
/// (its own Philox stream, so the rest of the demand is unchanged) —
/// where that keeps it more than 0.01 s before the next departure (as
/// finally placed; the route file writes times to 0.01 s, so the order is
/// kept). Returns how many departures were delayed.
///
/// The advice reaches the smart cars only; this touches each of them with
/// even odds and tells none of them anything, so the paired change of a
/// run with it against its baseline shows what chance does to an arm
/// that changes as many cars' trajectories as the advice can.
pub fn delay_smart_departures(deps: &mut [Departure], from: f64, shift: f64, seed: u64) -> usize {
    let key = [seed as u32, (seed >> 32) as u32];
    let mut delayed = 0;
    // From the last departure back, so that each car's successor already
    // has its final time.
    for i in (0..deps.len()).rev() {
        let d = &deps[i];
        if d.kind != Kind::Smart || d.time < from {
            continue;
        }
        let coin = philox4x32_10(
            [d.index as u32, (d.index >> 32) as u32, 2, 0x706c_6163],
            key,
        );
        let room = deps
            .get(i + 1)
            .is_none_or(|next| next.time - d.time > shift + 0.01);
        if coin[0] & 1 == 1 && room {
            deps[i].time += shift;
            delayed += 1;
        }
    }
    delayed
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Overrides change only the named fields, and every bad pair is
    /// refused with a message that names it.
    #[test]
    fn behaviour_overrides_change_only_the_named_fields() {
        let base = Behaviour {
            lc_assertive: 2.0,
            hgv_cc8: 1.15,
            ..Behaviour::default()
        };
        let b = base
            .with_overrides(" lc_strategic=2.5, hgv_cc8 = 1.2,overtake_right=1,")
            .unwrap();
        assert_eq!(b.lc_strategic, 2.5);
        assert_eq!(b.hgv_cc8, 1.2);
        assert!(b.overtake_right);
        let back = Behaviour {
            lc_strategic: base.lc_strategic,
            hgv_cc8: base.hgv_cc8,
            overtake_right: base.overtake_right,
            ..b
        };
        assert_eq!(back, base);
        assert_eq!(base.with_overrides("").unwrap(), base);
        for (text, needle) in [
            ("lc_strategic", "KEY=NUMBER"),
            ("lc_strategic=fast", "not a finite number"),
            ("lc_strategic=inf", "not a finite number"),
            ("lc_strategic=-1", "at least 0"),
            ("lc_cooperative=1.5", "in 0..=1"),
            ("lc_assertive=0", "above 0"),
            ("hgv_cc9=0", "above 0"),
            ("overtake_right=0.5", "0 or 1"),
            ("lc_lookahead=2", "unknown key `lc_lookahead`"),
        ] {
            let e = base.with_overrides(text).unwrap_err().to_string();
            assert!(e.contains(needle), "{text}: {e}");
        }
    }

    /// The smart-car placebo delays about half the smart cars after
    /// `from` (within 4 standard errors of a fair coin), only smart cars,
    /// only by the shift, keeps the order, and is the same for the same
    /// seed and different for another.
    #[test]
    fn the_smart_placebo_delays_half_the_smart_cars_and_keeps_the_order() {
        let spec = DemandSpec::paper(4400.0, 0.7, 42);
        let before = generate(&spec);
        let mut after = before.clone();
        let n = delay_smart_departures(&mut after, 1800.0, 0.5, 42);
        let changed: Vec<usize> = (0..before.len())
            .filter(|&k| before[k] != after[k])
            .collect();
        assert_eq!(changed.len(), n);
        for &k in &changed {
            assert_eq!(before[k].kind, Kind::Smart);
            assert!(before[k].time >= 1800.0);
            assert!((after[k].time - before[k].time - 0.5).abs() < 1e-12);
            assert_eq!(
                (before[k].index, before[k].lane, before[k].speed_factor),
                (after[k].index, after[k].lane, after[k].speed_factor)
            );
            assert!(
                after
                    .get(k + 1)
                    .is_none_or(|next| next.time - after[k].time > 0.01)
            );
        }
        assert!(after.windows(2).all(|w| w[1].time >= w[0].time));
        // A smart car after 1800 s whose successor left more than 0.51 s
        // after it always has room (the successor can only move later),
        // so it is delayed on its coin alone: among those cars the count
        // is a fair coin's, within 4 standard errors.
        let roomy: Vec<usize> = (0..before.len())
            .filter(|&k| {
                before[k].kind == Kind::Smart
                    && before[k].time >= 1800.0
                    && before
                        .get(k + 1)
                        .is_none_or(|next| next.time - before[k].time > 0.51)
            })
            .collect();
        let delayed = roomy.iter().filter(|k| changed.contains(k)).count() as f64;
        let m = roomy.len() as f64;
        assert!(m > 2000.0, "{m}");
        assert!(
            (delayed - m / 2.0).abs() <= 4.0 * (m * 0.25).sqrt(),
            "{delayed} of {m} smart cars with room delayed"
        );
        let mut again = before.clone();
        assert_eq!(delay_smart_departures(&mut again, 1800.0, 0.5, 42), n);
        assert_eq!(again, after);
        let mut other = before.clone();
        delay_smart_departures(&mut other, 1800.0, 0.5, 47);
        assert_ne!(other, after);
    }

    /// The placebo delays exactly one departure, the first after `from`
    /// with room before its successor, and keeps the time order.
    #[test]
    fn the_placebo_delays_one_departure_and_keeps_the_order() {
        let spec = DemandSpec::paper(4400.0, 0.7, 42);
        let before = generate(&spec);
        let mut after = before.clone();
        let i = delay_one_departure(&mut after, 1800.0, 0.1).unwrap();
        assert!(before[i].time >= 1800.0);
        let changed: Vec<usize> = (0..before.len())
            .filter(|&k| before[k] != after[k])
            .collect();
        assert_eq!(changed, vec![i]);
        assert!((after[i].time - before[i].time - 0.1).abs() < 1e-12);
        assert!(after.windows(2).all(|w| w[1].time >= w[0].time));
        assert!(after[i + 1].time - after[i].time > 0.01);
        // Every earlier departure at or after 1800 s had no room.
        for k in 0..i {
            if before[k].time >= 1800.0 {
                assert!(before[k + 1].time - before[k].time <= 0.11);
            }
        }
        // Departures packed closer than the shift: nothing to delay.
        let mut tight: Vec<Departure> = (0..5)
            .map(|k| Departure {
                time: 1800.0 + 0.05 * k as f64,
                ..before[0].clone()
            })
            .collect();
        let copy = tight.clone();
        assert_eq!(delay_one_departure(&mut tight[..4], 1800.0, 0.1), Some(3));
        let mut tight2 = copy.clone();
        assert_eq!(delay_one_departure(&mut tight2[..0], 1800.0, 0.1), None);
        assert_eq!(delay_one_departure(&mut tight2, 1900.0, 0.1), None);
        assert_eq!(tight2, copy);
    }
}
