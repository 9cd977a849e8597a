//! The sweep's result tables, from the cached [`RunRecord`]s of a preset:
//! the analogue of the lane-drop paper's Table 3 (average, standard deviation
//! and maximum delay per case and threshold, with the change against the
//! baseline) and of its Tables 4–5 (average delay per 900 s interval), as
//! Markdown and CSV.
//!
//! Like the paper, each statistic is computed per run (over the vehicles
//! that left the section in the analysis period, as VISSIM reports delays) and then averaged over the seeds;
//! the tables also give the standard error of the average over seeds and
//! the number of seeds, so that a difference can be judged against the
//! run-to-run noise.

use super::sweep::{ANALYSIS, INTERVAL_S, Preset, RunRecord, RunSpec, fnv1a64};
use std::fmt::Write as _;

/// Per-seed statistics of one (case, threshold) cell.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cell {
    /// Per run: (mean, sd, max) delay over the analysis period (s).
    pub runs: Vec<(f64, f64, f64)>,
    /// Per run: mean delay per interval (`None` where no vehicle finished).
    pub intervals: Vec<Vec<Option<f64>>>,
    /// Vehicles reported colliding or teleported, over the runs.
    pub trouble: usize,
    /// Vehicles still in the section at the end, over the runs.
    pub unfinished: u64,
    /// Wall time of the runs (s).
    pub wall_s: Vec<f64>,
    /// Advisor evaluations, over the runs.
    pub evaluations: u64,
    /// Lane changes commanded, over the runs.
    pub commanded: u64,
    /// The seed of each entry of `runs`.
    pub run_seeds: Vec<u64>,
    /// Collisions SUMO reported, over the runs.
    pub collisions: u64,
    /// Teleports SUMO reported, over the runs.
    pub teleports: u64,
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

impl Cell {
    /// Seeds in the cell.
    pub fn seeds(&self) -> usize {
        self.runs.len()
    }

    /// Seed averages of the runs' (mean, sd, max).
    pub fn averages(&self) -> Option<(f64, f64, f64)> {
        Some((
            mean(self.runs.iter().map(|r| r.0))?,
            mean(self.runs.iter().map(|r| r.1))?,
            mean(self.runs.iter().map(|r| r.2))?,
        ))
    }

    /// Standard error over seeds of the average delay (s).
    pub fn standard_error(&self) -> Option<f64> {
        let n = self.runs.len();
        if n < 2 {
            return None;
        }
        let m = mean(self.runs.iter().map(|r| r.0))?;
        let var = self.runs.iter().map(|r| (r.0 - m).powi(2)).sum::<f64>() / (n - 1) as f64;
        Some((var / n as f64).sqrt())
    }

    /// Seed average of the mean delay in interval `k`.
    pub fn interval(&self, k: usize) -> Option<f64> {
        mean(
            self.intervals
                .iter()
                .filter_map(|v| v.get(k).copied().flatten()),
        )
    }

    fn add(&mut self, r: &RunRecord) {
        if let (Some(m), Some(sd)) = (r.analysis.mean(), r.analysis.sd()) {
            self.runs.push((m, sd, r.analysis.max));
            self.run_seeds.push(r.spec.seed);
        }
        self.collisions += r.collisions;
        self.teleports += r.teleports;
        self.intervals
            .push(r.intervals.iter().map(|s| s.mean()).collect());
        self.trouble += r.trouble.len();
        self.unfinished += r.unfinished;
        self.wall_s.push(r.wall_s);
        if let Some(c) = &r.control {
            self.evaluations += c.evaluations;
            self.commanded += c.commanded;
        }
    }
}

/// One arm against the baseline, paired by seed (same demand, same seed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Paired {
    /// Seeds with both runs.
    pub seeds: usize,
    /// Mean over seeds of 100·(arm − baseline)/baseline of the run's mean
    /// delay (%).
    pub mean_change_pct: f64,
    /// Seeded percentile-bootstrap 95 % interval of that mean (%).
    pub ci95: (f64, f64),
    /// Change of the mean delay over the paired seeds, 100·(Σ arm /
    /// Σ baseline − 1) of the runs' mean delays (%): the mean paired
    /// difference relative to the baseline's mean, the paper's measure.
    /// Unlike `mean_change_pct` it is not pulled up where the outcome is
    /// chaotic: if advice only re-drew each run from the baseline's own
    /// spread, the mean of per-seed ratios would exceed 0 (E[X′/X] > 1
    /// for independent X, X′ of one law), this would not.
    pub delay_change_pct: f64,
    /// Seeded paired percentile-bootstrap 95 % interval of
    /// `delay_change_pct` (seeds resampled with both their runs) (%).
    pub delay_ci95: (f64, f64),
    /// Collisions SUMO reported in the arm's runs.
    pub collisions: u64,
    /// Teleports SUMO reported in the arm's runs.
    pub teleports: u64,
}

/// One row of the paired tables (`paired.csv`, the results' paired
/// section): a case's baseline (`paired` is `None`) or one of its arms.
struct PairedRow {
    /// (q_p, r).
    case: (f64, f64),
    /// `baseline`, a threshold or `adaptive`.
    arm: String,
    /// Seeds run (the baseline) or paired (an arm).
    seeds: usize,
    /// The arm against the baseline.
    paired: Option<Paired>,
    /// Collisions in the row's runs.
    collisions: u64,
    /// Teleports in the row's runs.
    teleports: u64,
}

/// Resamples of [`bootstrap_ci`].
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;

/// The percentile-bootstrap 95 % interval of the mean of `values`:
/// `resamples` resamples with replacement drawn by SplitMix64 from `seed`,
/// the 2.5th and 97.5th percentiles of their means. `None` when empty.
pub fn bootstrap_ci(values: &[f64], resamples: usize, seed: u64) -> Option<(f64, f64)> {
    stratified_bootstrap_ci(&[values], resamples, seed)
}

/// The stratified percentile-bootstrap 95 % interval of the mean over
/// `groups` of each group's mean: each resample draws every group's values
/// with replacement from that group alone (SplitMix64 from `seed`, groups
/// in order), and averages the groups' means with equal weight. One group
/// gives [`bootstrap_ci`]'s interval bit for bit. `None` without groups or
/// with an empty one.
pub fn stratified_bootstrap_ci(
    groups: &[&[f64]],
    resamples: usize,
    seed: u64,
) -> Option<(f64, f64)> {
    stratified_bootstrap(groups, resamples, seed, |g| {
        Some(g.iter().sum::<f64>() / g.len() as f64)
    })
}

/// The paired percentile-bootstrap 95 % interval of 100·(Σ arm /
/// Σ baseline − 1) over `pairs` of (arm, baseline): each resample draws
/// the pairs with replacement (SplitMix64 from `seed`, as
/// [`bootstrap_ci`]). `None` when empty or when a resample's baseline sums
/// to 0.
pub fn ratio_bootstrap_ci(pairs: &[(f64, f64)], resamples: usize, seed: u64) -> Option<(f64, f64)> {
    stratified_bootstrap(&[pairs], resamples, seed, |g| {
        let (arm, base) = g.iter().fold((0.0, 0.0), |(a, b), &(x, y)| (a + x, b + y));
        (base != 0.0).then(|| 100.0 * (arm / base - 1.0))
    })
}

/// The stratified percentile-bootstrap 95 % interval of the mean over
/// `groups` of `stat` of each group: each resample draws every group's
/// items with replacement from that group alone (SplitMix64 from `seed`,
/// groups in order). `None` without groups, with an empty one, or when
/// `stat` of a resample is `None`.
fn stratified_bootstrap<T: Copy>(
    groups: &[&[T]],
    resamples: usize,
    seed: u64,
    stat: impl Fn(&[T]) -> Option<f64>,
) -> Option<(f64, f64)> {
    if groups.is_empty() || groups.iter().any(|g| g.is_empty()) || resamples == 0 {
        return None;
    }
    let mut draw = Resampler(seed);
    let mut sample = Vec::new();
    let mut values = Vec::with_capacity(resamples);
    for _ in 0..resamples {
        let mut total = 0.0;
        for g in groups {
            sample.clear();
            sample.extend((0..g.len()).map(|_| g[draw.index(g.len())]));
            total += stat(&sample)?;
        }
        values.push(total / groups.len() as f64);
    }
    Some(percentile_interval(values))
}

/// SplitMix64 from a seed, drawing indices below `n` (the bootstrap's
/// resampling stream).
struct Resampler(u64);

impl Resampler {
    fn index(&mut self, n: usize) -> usize {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (((z >> 11) as u128 * n as u128) >> 53) as usize
    }
}

/// The 2.5th and 97.5th percentiles (nearest rank) of non-empty `values`.
fn percentile_interval(mut values: Vec<f64>) -> (f64, f64) {
    values.sort_by(f64::total_cmp);
    let at = |q: f64| values[((values.len() - 1) as f64 * q).round() as usize];
    (at(0.025), at(0.975))
}

/// One arm over all the cases of a report: against the baseline, the mean
/// over cases of its paired change (%); against another arm, the mean over
/// cases of the per-seed difference of the two arms' paired changes
/// (percentage points; negative: the arm's delay is lower).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OverCases {
    /// Cases with at least one seed run in every arm compared.
    pub cases: usize,
    /// Seeds, summed over those cases.
    pub seeds: usize,
    /// Mean over the cases (equal weights) of the per-case mean.
    pub mean: f64,
    /// Stratified percentile-bootstrap 95 % interval of that mean (seeds
    /// resampled within each case), seeded by the two arms' names.
    pub ci95: (f64, f64),
}

/// The results of a preset.
#[derive(Clone, Debug)]
pub struct Report {
    /// The preset.
    pub preset: Preset,
    /// `cells[case][0]` is the baseline, `cells[case][1 + j]` threshold j.
    pub cells: Vec<Vec<Cell>>,
    /// Runs of the preset that are not in the cache.
    pub missing: Vec<RunSpec>,
    /// Records with time-space data.
    pub time_space: Vec<RunRecord>,
}

/// Percent change of `x` against `base`.
fn change(x: f64, base: f64) -> f64 {
    if base.abs() < 1e-12 {
        0.0
    } else {
        100.0 * (x - base) / base
    }
}

impl Report {
    /// Builds the report from `records`, the cached results of `runs` (in
    /// the same order, `None` where missing).
    pub fn new(preset: &Preset, runs: &[RunSpec], records: Vec<Option<RunRecord>>) -> Report {
        let mut cells = vec![vec![Cell::default(); preset.columns()]; preset.cases.len()];
        let mut missing = Vec::new();
        let mut time_space = Vec::new();
        for (spec, rec) in runs.iter().zip(records) {
            let Some(rec) = rec else {
                missing.push(spec.clone());
                continue;
            };
            let case = preset
                .cases
                .iter()
                .position(|&c| c == (spec.peak_flow, spec.smart));
            let column = preset.column_of(spec);
            if let (Some(i), Some(j)) = (case, column) {
                cells[i][j].add(&rec);
            }
            // Plots come from the runs asked to record (another run that
            // recorded may stand in for one that does not).
            if !spec.record_lanes.is_empty() && rec.time_space.is_some() {
                time_space.push(rec);
            }
        }
        Report {
            preset: preset.clone(),
            cells,
            missing,
            time_space,
        }
    }

    /// Arm `j` (1-based threshold index, as in `cells`) of case `i` against
    /// the baseline, paired by seed; `None` without a common seed.
    ///
    /// The intervals are a function of the paired runs alone: the seeds
    /// are taken in increasing order and the bootstrap is seeded by the
    /// case and those runs (seed numbers and mean delays), so the same
    /// runs give the same interval whichever other arms are collected
    /// beside them, in whatever column, name or seed order.
    pub fn paired(&self, i: usize, j: usize) -> Option<Paired> {
        let arm = &self.cells[i][j];
        let mut pairs: Vec<(u64, f64, f64)> = self.paired_seeds(i, j).collect();
        if pairs.is_empty() {
            return None;
        }
        pairs.sort_by_key(|p| p.0);
        let changes: Vec<f64> = pairs.iter().map(|&(_, x, b)| change(x, b)).collect();
        let delays: Vec<(f64, f64)> = pairs.iter().map(|&(_, x, b)| (x, b)).collect();
        let (arm_sum, base_sum) = delays
            .iter()
            .fold((0.0, 0.0), |(a, b), d| (a + d.0, b + d.1));
        let (q, r) = self.preset.cases[i];
        let mut key = format!("paired|{q}|{r}");
        for (seed, x, b) in &pairs {
            let _ = write!(key, "|{seed}:{:016x}:{:016x}", x.to_bits(), b.to_bits());
        }
        let seed = fnv1a64(key.as_bytes());
        Some(Paired {
            seeds: changes.len(),
            mean_change_pct: mean(changes.iter().copied())?,
            ci95: bootstrap_ci(&changes, BOOTSTRAP_RESAMPLES, seed)?,
            delay_change_pct: change(arm_sum, base_sum),
            // The same resampled seeds as `ci95` (the same stream).
            delay_ci95: ratio_bootstrap_ci(&delays, BOOTSTRAP_RESAMPLES, seed)?,
            collisions: arm.collisions,
            teleports: arm.teleports,
        })
    }

    /// (seed, the arm's mean delay, the baseline's) of every seed run in
    /// arm `j` of case `i` and in its baseline, in the arm's order.
    fn paired_seeds(&self, i: usize, j: usize) -> impl Iterator<Item = (u64, f64, f64)> + '_ {
        let (base, arm) = (&self.cells[i][0], &self.cells[i][j]);
        arm.run_seeds
            .iter()
            .zip(&arm.runs)
            .filter_map(|(&seed, r)| {
                let k = base.run_seeds.iter().position(|&s| s == seed)?;
                Some((seed, r.0, base.runs[k].0))
            })
    }

    /// Arm `j` over all cases, against the baseline (`versus` 0) or against
    /// arm `versus`, paired by seed within each case; cases without a
    /// common seed are left out. `None` when no case has one.
    pub fn over_cases(&self, j: usize, versus: usize) -> Option<OverCases> {
        self.over_cases_of(j, versus, "over cases", |g| {
            let sum: f64 = g.iter().map(|&(x, y, b)| change(x, b) - change(y, b)).sum();
            Some(sum / g.len() as f64)
        })
    }

    /// As [`Report::over_cases`] for the change of the mean delay
    /// ([`Paired::delay_change_pct`]): against the baseline, the mean over
    /// cases of each case's 100·(Σ arm / Σ baseline − 1); against arm
    /// `versus`, of 100·(Σ arm − Σ versus) / Σ baseline (percentage
    /// points), sums over the seeds run in both arms and the baseline; the
    /// interval resamples those seeds within each case.
    pub fn over_cases_delay(&self, j: usize, versus: usize) -> Option<OverCases> {
        self.over_cases_of(j, versus, "over cases, mean delay", |g| {
            let (x, y, b) = g
                .iter()
                .fold((0.0, 0.0, 0.0), |s, t| (s.0 + t.0, s.1 + t.1, s.2 + t.2));
            (b != 0.0).then(|| 100.0 * (x - y) / b)
        })
    }

    /// Arm `j` against arm `versus` (0: the baseline) over all cases by
    /// `stat` of each case's (arm, versus, baseline) mean delays per seed
    /// run in all three (versus = baseline when `versus` is 0): the mean
    /// over cases of `stat`, with a stratified bootstrap interval seeded
    /// by `label` and the two arms' names, not by the columns' positions,
    /// so the interval is the same whichever other arms are collected.
    fn over_cases_of(
        &self,
        j: usize,
        versus: usize,
        label: &str,
        stat: impl Fn(&[(f64, f64, f64)]) -> Option<f64>,
    ) -> Option<OverCases> {
        let groups: Vec<Vec<(f64, f64, f64)>> = (0..self.cells.len())
            .filter_map(|i| {
                let other: Vec<(u64, f64, f64)> = match versus {
                    0 => Vec::new(),
                    _ => self.paired_seeds(i, versus).collect(),
                };
                let g: Vec<(f64, f64, f64)> = self
                    .paired_seeds(i, j)
                    .filter_map(|(seed, x, base)| {
                        let y = match versus {
                            0 => base,
                            _ => other.iter().find(|o| o.0 == seed)?.1,
                        };
                        Some((x, y, base))
                    })
                    .collect();
                (!g.is_empty()).then_some(g)
            })
            .collect();
        let slices: Vec<&[(f64, f64, f64)]> = groups.iter().map(Vec::as_slice).collect();
        let seed = fnv1a64(
            format!(
                "{label}|{}|{}",
                self.column_name(j),
                self.column_name(versus)
            )
            .as_bytes(),
        );
        let per_case: Option<Vec<f64>> = slices.iter().map(|g| stat(g)).collect();
        Some(OverCases {
            cases: groups.len(),
            seeds: groups.iter().map(Vec::len).sum(),
            mean: mean(per_case?.into_iter())?,
            ci95: stratified_bootstrap(&slices, BOOTSTRAP_RESAMPLES, seed, stat)?,
        })
    }

    /// The rows a report shows: every arm against the baseline, then every
    /// arm against each arm before it, as (arm name, against name, whether
    /// against the baseline, result), where there is one.
    fn over_cases_rows(
        &self,
        of: impl Fn(&Report, usize, usize) -> Option<OverCases>,
    ) -> Vec<(String, String, bool, OverCases)> {
        let n = self.cells.first().map_or(0, Vec::len);
        (1..n)
            .map(|j| (j, 0))
            .chain((1..n).flat_map(|j| (1..j).map(move |k| (j, k))))
            .filter_map(|(j, k)| {
                let o = of(self, j, k)?;
                Some((self.column_name(j), self.column_name(k), k == 0, o))
            })
            .collect()
    }

    /// The arms over all cases as CSV:
    /// `arm,against,cases,seeds,mean_pct,ci95_low_pct,ci95_high_pct`
    /// (against an arm: percentage points of paired change).
    pub fn over_cases_csv(&self) -> String {
        self.over_cases_csv_of(Report::over_cases)
    }

    /// As [`Report::over_cases_csv`] for the change of the mean delay
    /// ([`Report::over_cases_delay`]), same columns.
    pub fn over_cases_delay_csv(&self) -> String {
        self.over_cases_csv_of(Report::over_cases_delay)
    }

    fn over_cases_csv_of(&self, of: impl Fn(&Report, usize, usize) -> Option<OverCases>) -> String {
        let mut s = String::from("arm,against,cases,seeds,mean_pct,ci95_low_pct,ci95_high_pct\n");
        for (arm, against, _, o) in self.over_cases_rows(of) {
            let _ = writeln!(
                s,
                "{arm},{against},{},{},{:.3},{:.3},{:.3}",
                o.cases, o.seeds, o.mean, o.ci95.0, o.ci95.1
            );
        }
        s
    }

    /// The arms over all cases as Markdown.
    pub fn over_cases_markdown(&self) -> String {
        self.over_cases_markdown_of(Report::over_cases)
    }

    /// As [`Report::over_cases_markdown`] for the change of the mean
    /// delay.
    pub fn over_cases_delay_markdown(&self) -> String {
        self.over_cases_markdown_of(Report::over_cases_delay)
    }

    fn over_cases_markdown_of(
        &self,
        of: impl Fn(&Report, usize, usize) -> Option<OverCases>,
    ) -> String {
        let mut s = String::from(
            "| arm | against | cases | seeds | mean over cases | 95 % CI |\n|---|---|---|---|---|---|\n",
        );
        for (arm, against, to_baseline, o) in self.over_cases_rows(of) {
            let unit = if to_baseline { "%" } else { "points" };
            let _ = writeln!(
                s,
                "| {arm} | {against} | {} | {} | {:+.1} {unit} | [{:+.1}, {:+.1}] {unit} |",
                o.cases, o.seeds, o.mean, o.ci95.0, o.ci95.1
            );
        }
        s
    }

    /// The rows of the paired tables: per case, its baseline (when it has
    /// a run), then every arm with a seed in common with it.
    fn paired_rows(&self) -> Vec<PairedRow> {
        let mut rows = Vec::new();
        for (i, &(q, r)) in self.preset.cases.iter().enumerate() {
            let b = &self.cells[i][0];
            if b.seeds() > 0 {
                rows.push(PairedRow {
                    case: (q, r),
                    arm: self.column_name(0),
                    seeds: b.seeds(),
                    paired: None,
                    collisions: b.collisions,
                    teleports: b.teleports,
                });
            }
            for j in 1..self.cells[i].len() {
                if let Some(p) = self.paired(i, j) {
                    rows.push(PairedRow {
                        case: (q, r),
                        arm: self.column_name(j),
                        seeds: p.seeds,
                        collisions: p.collisions,
                        teleports: p.teleports,
                        paired: Some(p),
                    });
                }
            }
        }
        rows
    }

    /// The paired comparison of every case and arm as CSV:
    /// `peak_flow_veh_h,smart_share,arm,seeds,mean_change_pct,ci95_low_pct,ci95_high_pct,collisions`
    /// (the baseline's own row: change 0, its collisions).
    pub fn paired_csv(&self) -> String {
        self.paired_csv_of("mean_change_pct", |p| (p.mean_change_pct, p.ci95))
    }

    /// As [`Report::paired_csv`], with the change of the mean delay
    /// ([`Paired::delay_change_pct`]) and its interval:
    /// `peak_flow_veh_h,smart_share,arm,seeds,delay_change_pct,ci95_low_pct,ci95_high_pct,collisions`.
    pub fn paired_delay_csv(&self) -> String {
        self.paired_csv_of("delay_change_pct", |p| (p.delay_change_pct, p.delay_ci95))
    }

    /// The paired CSV with the column `name` and its interval from `pick`.
    fn paired_csv_of(&self, name: &str, pick: impl Fn(&Paired) -> (f64, (f64, f64))) -> String {
        let mut s = format!(
            "peak_flow_veh_h,smart_share,arm,seeds,{name},ci95_low_pct,ci95_high_pct,collisions\n"
        );
        for PairedRow {
            case: (q, r),
            arm,
            seeds,
            collisions,
            paired,
            ..
        } in self.paired_rows()
        {
            let _ = match paired.as_ref().map(&pick) {
                None => writeln!(s, "{q},{r},{arm},{seeds},0,0,0,{collisions}"),
                Some((m, (lo, hi))) => writeln!(
                    s,
                    "{q},{r},{arm},{seeds},{m:.3},{lo:.3},{hi:.3},{collisions}"
                ),
            };
        }
        s
    }

    /// The paired comparison as Markdown, with teleports.
    pub fn paired_markdown(&self) -> String {
        let mut s = String::from(
            "| q_p (veh/h) | r | arm | seeds | mean change | 95 % CI | change of the mean delay | 95 % CI | collisions | teleports |\n|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for PairedRow {
            case: (q, r),
            arm,
            seeds,
            collisions,
            teleports,
            paired,
        } in self.paired_rows()
        {
            let share = r * 100.0;
            let _ = match paired {
                None => writeln!(
                    s,
                    "| {q} | {share:.0} % | {arm} | {seeds} | | | | | {collisions} | {teleports} |"
                ),
                Some(p) => writeln!(
                    s,
                    "| {q} | {share:.0} % | {arm} | {seeds} | {:+.1} % | [{:+.1}, {:+.1}] % | {:+.1} % | [{:+.1}, {:+.1}] % | {collisions} | {teleports} |",
                    p.mean_change_pct,
                    p.ci95.0,
                    p.ci95.1,
                    p.delay_change_pct,
                    p.delay_ci95.0,
                    p.delay_ci95.1
                ),
            };
        }
        s
    }

    fn column_name(&self, j: usize) -> String {
        self.preset.column_name(j)
    }

    /// Table 3 as Markdown: one row per case and threshold.
    pub fn table3_markdown(&self) -> String {
        let mut s = String::from(
            "| q_p (veh/h) | r | p_l | seeds | avg (s) | ± SE | std (s) | max (s) |\n|---|---|---|---|---|---|---|---|\n",
        );
        for (i, &(q, r)) in self.preset.cases.iter().enumerate() {
            let base = self.cells[i][0].averages();
            for (j, cell) in self.cells[i].iter().enumerate() {
                let Some((m, sd, mx)) = cell.averages() else {
                    let _ = writeln!(
                        s,
                        "| {q} | {:.0} % | {} | 0 | – | – | – | – |",
                        r * 100.0,
                        self.column_name(j)
                    );
                    continue;
                };
                let fmt = |x: f64, b: Option<f64>| match (j, b) {
                    (0, _) | (_, None) => format!("{x:.1}"),
                    (_, Some(b)) => format!("{x:.1} ({:+.1} %)", change(x, b)),
                };
                let se = cell
                    .standard_error()
                    .map_or("–".to_string(), |e| format!("{e:.1}"));
                let _ = writeln!(
                    s,
                    "| {q} | {:.0} % | {} | {} | {} | {se} | {} | {} |",
                    r * 100.0,
                    self.column_name(j),
                    cell.seeds(),
                    fmt(m, base.map(|b| b.0)),
                    fmt(sd, base.map(|b| b.1)),
                    fmt(mx, base.map(|b| b.2)),
                );
            }
        }
        s
    }

    /// Table 3 as CSV.
    pub fn table3_csv(&self) -> String {
        let mut s = String::from(
            "peak_flow_veh_h,smart_share,threshold,seeds,avg_delay_s,avg_se_s,std_delay_s,max_delay_s,avg_change_pct,std_change_pct,max_change_pct,trouble_vehicles,unfinished_vehicles,mean_wall_s\n",
        );
        for (i, &(q, r)) in self.preset.cases.iter().enumerate() {
            let base = self.cells[i][0].averages();
            for (j, cell) in self.cells[i].iter().enumerate() {
                let a = cell.averages();
                let f = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.3}"));
                let ch = |k: usize| match (j, a, base) {
                    (0, _, _) | (_, None, _) | (_, _, None) => String::new(),
                    (_, Some(a), Some(b)) => {
                        let (x, y) = match k {
                            0 => (a.0, b.0),
                            1 => (a.1, b.1),
                            _ => (a.2, b.2),
                        };
                        format!("{:.2}", change(x, y))
                    }
                };
                let _ = writeln!(
                    s,
                    "{q},{r},{},{},{},{},{},{},{},{},{},{},{},{}",
                    if j == 0 {
                        "baseline".to_string()
                    } else {
                        self.column_name(j)
                    },
                    cell.seeds(),
                    f(a.map(|a| a.0)),
                    f(cell.standard_error()),
                    f(a.map(|a| a.1)),
                    f(a.map(|a| a.2)),
                    ch(0),
                    ch(1),
                    ch(2),
                    cell.trouble,
                    cell.unfinished,
                    f(mean(cell.wall_s.iter().copied())),
                );
            }
        }
        s
    }

    fn intervals(&self) -> usize {
        ((ANALYSIS.1 - ANALYSIS.0) / INTERVAL_S).ceil() as usize
    }

    /// Tables 4–5: average delay per 900 s interval for `case`, Markdown.
    pub fn intervals_markdown(&self, case: (f64, f64)) -> Option<String> {
        let i = self.preset.cases.iter().position(|&c| c == case)?;
        let cols = self.cells[i].len();
        let mut s = String::from("| interval (s) |");
        for j in 0..cols {
            let _ = write!(s, " {} |", self.column_name(j));
        }
        s += "\n|---|";
        s += &"---|".repeat(cols);
        s += "\n";
        for k in 0..self.intervals() {
            let t = ANALYSIS.0 + k as f64 * INTERVAL_S;
            let _ = write!(s, "| {t:.0}–{:.0} |", t + INTERVAL_S);
            let base = self.cells[i][0].interval(k);
            for (j, cell) in self.cells[i].iter().enumerate() {
                let cell = match (cell.interval(k), base, j) {
                    (None, ..) => "–".to_string(),
                    (Some(x), _, 0) | (Some(x), None, _) => format!("{x:.1}"),
                    (Some(x), Some(b), _) => format!("{x:.1} ({:+.1})", change(x, b)),
                };
                let _ = write!(s, " {cell} |");
            }
            s += "\n";
        }
        Some(s)
    }

    /// Tables 4–5 as CSV: `interval_start_s,threshold,seeds,avg_delay_s,change_pct`.
    pub fn intervals_csv(&self, case: (f64, f64)) -> Option<String> {
        let i = self.preset.cases.iter().position(|&c| c == case)?;
        let mut s = String::from("interval_start_s,threshold,seeds,avg_delay_s,change_pct\n");
        for k in 0..self.intervals() {
            let t = ANALYSIS.0 + k as f64 * INTERVAL_S;
            let base = self.cells[i][0].interval(k);
            for (j, cell) in self.cells[i].iter().enumerate() {
                let x = cell.interval(k);
                let _ = writeln!(
                    s,
                    "{t:.0},{},{},{},{}",
                    self.column_name(j),
                    cell.seeds(),
                    x.map_or(String::new(), |v| format!("{v:.3}")),
                    match (x, base, j) {
                        (Some(x), Some(b), 1..) => format!("{:.2}", change(x, b)),
                        _ => String::new(),
                    }
                );
            }
        }
        Some(s)
    }

    /// Cost and control counts: mean wall time of baseline and controlled
    /// runs, their ratio, evaluations and commands.
    pub fn cost_markdown(&self) -> String {
        let mut base = Vec::new();
        let mut ctrl = Vec::new();
        let (mut evals, mut cmds, mut trouble) = (0u64, 0u64, 0usize);
        for row in &self.cells {
            for (j, c) in row.iter().enumerate() {
                if j == 0 {
                    base.extend(&c.wall_s);
                } else {
                    ctrl.extend(&c.wall_s);
                }
                evals += c.evaluations;
                cmds += c.commanded;
                trouble += c.trouble;
            }
        }
        let mb = mean(base.iter().copied());
        let mc = mean(ctrl.iter().copied());
        let mut s = String::new();
        let _ = writeln!(
            s,
            "- runs: {} baseline, {} controlled; {} missing from the cache",
            base.len(),
            ctrl.len(),
            self.missing.len()
        );
        if let (Some(b), Some(c)) = (mb, mc) {
            let _ = writeln!(
                s,
                "- mean wall time per run: baseline {b:.1} s, controlled {c:.1} s ({:.2}×)",
                c / b
            );
        }
        let _ = writeln!(
            s,
            "- advisor evaluations {evals}, lane changes commanded {cmds}, vehicles colliding or teleported {trouble}"
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::super::sweep::{ControlCounts, PlaceboCars, Stats, calibrated_behaviour};
    use super::*;

    fn record(spec: &RunSpec, delays: &[f64]) -> RunRecord {
        let mut st = Stats::default();
        for &d in delays {
            st.push(d);
        }
        RunRecord {
            spec: spec.clone(),
            vehicles: delays.len() as u64,
            analysis: st,
            intervals: vec![st; 8],
            unfinished: 0,
            trouble: Vec::new(),
            collisions: 0,
            teleports: 0,
            sumo_warnings: Vec::new(),
            traffic_csv: None,
            control: spec.threshold.map(|_| ControlCounts::default()),
            time_space: None,
            wall_s: if spec.threshold.is_some() { 3.0 } else { 2.0 },
        }
    }

    /// A run spec of no particular case or seed.
    fn base() -> RunSpec {
        RunSpec {
            scenario_version: 1,
            sumo_version: "x".into(),
            peak_flow: 0.0,
            smart: 0.0,
            seed: 0,
            threshold: None,
            behaviour: calibrated_behaviour(),
            step: 0.5,
            duration: 9000.0,
            table_crc32: Some(1),
            record_lanes: Vec::new(),
            control_period: Some(1.0),
            advice: crate::controller::AdviceMode::Replaces,
            execution: crate::controller::Execution::Sumo,
            reaction: crate::controller::Reaction::Lc2013,
            adaptive: None,
            road_hash: String::new(),
            training_seeds: None,
            placebo_shift: None,
            placebo_cars: PlaceboCars::One,
        }
    }

    /// The bootstrap interval is deterministic, contains the mean, is a
    /// point for identical values, and is about ±1.96 SE for many values.
    #[test]
    fn bootstrap_intervals_follow_the_spread() {
        let v = [-10.0, -20.0, -15.0, -5.0, -12.0, -18.0, -9.0, -11.0];
        let a = bootstrap_ci(&v, 10_000, 1).unwrap();
        assert_eq!(a, bootstrap_ci(&v, 10_000, 1).unwrap());
        let m = v.iter().sum::<f64>() / 8.0;
        assert!(a.0 < m && m < a.1, "{a:?} around {m}");
        assert_eq!(bootstrap_ci(&[3.0; 5], 1000, 9), Some((3.0, 3.0)));
        assert_eq!(bootstrap_ci(&[], 1000, 9), None);
        // 400 values of a known spread: the width is 2·1.96·SE within 10 %.
        let many: Vec<f64> = (0..400).map(|k| f64::from(k % 20)).collect();
        let n = many.len() as f64;
        let mu = many.iter().sum::<f64>() / n;
        let sd = (many.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let (lo, hi) = bootstrap_ci(&many, 10_000, 3).unwrap();
        let want = 2.0 * 1.96 * sd / n.sqrt();
        assert!(
            ((hi - lo) - want).abs() < 0.1 * want,
            "{} vs {want}",
            hi - lo
        );
    }

    #[test]
    fn tables_average_per_run_statistics_and_compare_with_the_baseline() {
        let preset = Preset::named("quick").unwrap();
        let base = base();
        let runs = preset.runs(&base);
        // Baseline runs: delays 10 and 20 (seed 42), 30 and 40 (seed 47);
        // p_l = 0.9: half of that; one p_l = 0.75 run missing.
        let records: Vec<Option<RunRecord>> = runs
            .iter()
            .map(|s| {
                let k = if s.seed == 42 { 10.0 } else { 30.0 };
                match s.threshold {
                    None => Some(record(s, &[k, k + 10.0])),
                    Some(0.9) => Some(record(s, &[k / 2.0, (k + 10.0) / 2.0])),
                    Some(p) if p == 0.75 && s.seed == 47 => None,
                    Some(_) => Some(record(s, &[k, k + 10.0])),
                }
            })
            .collect();
        let rep = Report::new(&preset, &runs, records);
        assert_eq!(rep.missing.len(), 3);
        let a = 1; // case A
        // Baseline: per-run means 15 and 35 → 25; sd 5 → 5; max 20, 40 → 30.
        assert_eq!(rep.cells[a][0].averages(), Some((25.0, 5.0, 30.0)));
        // SE of (15, 35): sd 14.142 / sqrt 2 = 10.
        assert!((rep.cells[a][0].standard_error().unwrap() - 10.0).abs() < 1e-9);
        let p09 = 1 + preset.thresholds.iter().position(|&t| t == 0.9).unwrap();
        assert_eq!(rep.cells[a][p09].averages(), Some((12.5, 2.5, 15.0)));
        let md = rep.table3_markdown();
        assert!(
            md.contains(
                "| 4600 | 40 % | 0.9 | 2 | 12.5 (-50.0 %) | 5.0 | 2.5 (-50.0 %) | 15.0 (-50.0 %) |"
            ),
            "{md}"
        );
        let csv = rep.table3_csv();
        assert!(
            csv.contains("4600,0.4,0.9,2,12.500,5.000,2.500,15.000,-50.00,-50.00,-50.00,0,0,3.000"),
            "{csv}"
        );
        assert!(csv.contains("4600,0.4,0.75,1,"), "{csv}");
        let t4 = rep.intervals_markdown((4600.0, 0.4)).unwrap();
        assert!(t4.contains("| 1800–2700 | 25.0 |"), "{t4}");
        assert!(t4.contains("12.5 (-50.0)"), "{t4}");
        assert_eq!(rep.intervals_markdown((1.0, 0.1)), None);
        let c4 = rep.intervals_csv((4600.0, 0.4)).unwrap();
        assert!(c4.contains("1800,0.9,2,12.500,-50.00"), "{c4}");
        let cost = rep.cost_markdown();
        assert!(
            cost.contains("(1.50×)") && cost.contains("3 missing"),
            "{cost}"
        );
        // Paired by seed: −50 % on both seeds; p_l = 0.75 has one seed.
        let p = rep.paired(a, p09).unwrap();
        assert_eq!(
            (p.seeds, p.mean_change_pct, p.ci95),
            (2, -50.0, (-50.0, -50.0))
        );
        let p075 = 1 + preset.thresholds.iter().position(|&t| t == 0.75).unwrap();
        assert_eq!(rep.paired(a, p075).unwrap().seeds, 1);
        let paired = rep.paired_csv();
        assert!(paired.starts_with(
            "peak_flow_veh_h,smart_share,arm,seeds,mean_change_pct,ci95_low_pct,ci95_high_pct,collisions\n"
        ));
        assert!(
            paired.contains("4600,0.4,0.9,2,-50.000,-50.000,-50.000,0\n"),
            "{paired}"
        );
        assert!(paired.contains("4600,0.4,baseline,2,0,0,0,0\n"), "{paired}");
        assert!(
            rep.paired_markdown().contains(
                "| 4600 | 40 % | 0.9 | 2 | -50.0 % | [-50.0, -50.0] % | -50.0 % | [-50.0, -50.0] % | 0 | 0 |"
            )
        );
        let delay = rep.paired_delay_csv();
        assert!(delay.starts_with(
            "peak_flow_veh_h,smart_share,arm,seeds,delay_change_pct,ci95_low_pct,ci95_high_pct,collisions\n"
        ));
        assert!(
            delay.contains("4600,0.4,0.9,2,-50.000,-50.000,-50.000,0\n")
                && delay.contains("4600,0.4,baseline,2,0,0,0,0\n"),
            "{delay}"
        );
    }

    /// The change of the mean delay is the ratio of the sums, with a
    /// paired interval: a baseline of one value gives the plain bootstrap
    /// of the per-seed changes; an arm that only reshuffles the baseline's
    /// outcomes among the seeds (chaos, no effect) changes the mean delay
    /// by 0, while the mean of per-seed changes is pulled above 0.
    #[test]
    fn the_change_of_the_mean_delay_is_paired_and_unbiased_by_chaos() {
        let arm = [12.0, 7.0, 30.0, 9.5, 18.0, 11.0];
        let flat: Vec<(f64, f64)> = arm.iter().map(|&x| (x, 10.0)).collect();
        let changes: Vec<f64> = arm.iter().map(|&x| change(x, 10.0)).collect();
        for seed in [3, 99] {
            let (a, b) = (
                ratio_bootstrap_ci(&flat, 10_000, seed).unwrap(),
                bootstrap_ci(&changes, 10_000, seed).unwrap(),
            );
            assert!(
                (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9,
                "{a:?} {b:?}"
            );
        }
        // Each seed's outcome moved to the next seed: same values, new pairs.
        let base = [8.0, 40.0, 15.0, 60.0, 10.0, 25.0];
        let shuffled: Vec<(f64, f64)> = (0..base.len())
            .map(|k| (base[(k + 1) % base.len()], base[k]))
            .collect();
        let mean_of_ratios = mean(shuffled.iter().map(|&(x, b)| change(x, b))).unwrap();
        let (arm_sum, base_sum) = shuffled
            .iter()
            .fold((0.0, 0.0), |s, p| (s.0 + p.0, s.1 + p.1));
        assert!(mean_of_ratios > 50.0, "{mean_of_ratios}");
        assert!(change(arm_sum, base_sum).abs() < 1e-12);
        let (lo, hi) = ratio_bootstrap_ci(&shuffled, 10_000, 5).unwrap();
        assert!(lo < 0.0 && hi > 0.0, "{lo} {hi}");
        assert_eq!(ratio_bootstrap_ci(&[], 10, 1), None);
        assert_eq!(ratio_bootstrap_ci(&[(1.0, 0.0)], 10, 1), None);
    }

    /// Stratified intervals: one group is the plain bootstrap bit for bit;
    /// for many groups the width is 2·1.96·SE of the mean of group means,
    /// SE = sqrt(Σ s_i²/n_i) / groups, within 10 % (the bootstrap's own
    /// Monte Carlo error at 10,000 resamples is about 1 %).
    #[test]
    fn stratified_intervals_follow_each_groups_spread() {
        let v = [-10.0, -20.0, -15.0, -5.0, -12.0, -18.0, -9.0, -11.0];
        for seed in [1, 7, 12_345] {
            assert_eq!(
                stratified_bootstrap_ci(&[&v], 10_000, seed),
                bootstrap_ci(&v, 10_000, seed)
            );
        }
        assert_eq!(stratified_bootstrap_ci(&[], 100, 1), None);
        assert_eq!(stratified_bootstrap_ci(&[&v, &[]], 100, 1), None);
        // Three groups of 100 values with spreads 1 : 4 : 10 and
        // different means: the wide group dominates the width.
        let groups: Vec<Vec<f64>> = [(1.0, 0.0), (4.0, 100.0), (10.0, -50.0)]
            .iter()
            .map(|&(scale, shift)| {
                (0..100)
                    .map(|k| shift + scale * (f64::from(k % 10) - 4.5))
                    .collect()
            })
            .collect();
        let slices: Vec<&[f64]> = groups.iter().map(Vec::as_slice).collect();
        let var_of_mean: f64 = groups
            .iter()
            .map(|g| {
                let n = g.len() as f64;
                let m = g.iter().sum::<f64>() / n;
                g.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) / n
            })
            .sum::<f64>()
            / 9.0;
        let want = 2.0 * 1.96 * var_of_mean.sqrt();
        let (lo, hi) = stratified_bootstrap_ci(&slices, 10_000, 5).unwrap();
        assert!(
            ((hi - lo) - want).abs() < 0.1 * want,
            "{} vs {want}",
            hi - lo
        );
        // Centred on the mean of the group means (50/3).
        assert!(
            (0.5 * (lo + hi) - 50.0 / 3.0).abs() < 0.1 * want,
            "{lo} {hi}"
        );
        // Pooling the groups as one would be far wider (their means differ
        // by more than their spreads).
        let pooled: Vec<f64> = groups.concat();
        let (plo, phi) = bootstrap_ci(&pooled, 10_000, 5).unwrap();
        assert!(phi - plo > 2.0 * (hi - lo), "{plo} {phi} vs {lo} {hi}");
    }

    /// Arms over all cases: against the baseline the mean of the per-case
    /// paired changes; against another arm the per-seed difference, only
    /// on seeds both ran; the interval does not move when the columns do.
    #[test]
    fn arms_are_compared_over_all_cases_by_seed() {
        let preset = Preset::named("quick").unwrap();
        // Per case c (0, 1, 2) and seed: baseline 10 · (c + 1) (seed 42)
        // and 20 · (c + 1) (seed 47); p_l = 0.9 is −10 % · (c + 1) on seed
        // 42 and −20 % on seed 47; 0.75 is +10 % and misses seed 47 of
        // case 0.
        let make = |preset: &Preset| {
            let runs = preset.runs(&base());
            let records: Vec<Option<RunRecord>> = runs
                .iter()
                .map(|s| {
                    let c = preset
                        .cases
                        .iter()
                        .position(|&c| c == (s.peak_flow, s.smart))
                        .unwrap() as f64;
                    let b = if s.seed == 42 { 10.0 } else { 20.0 } * (c + 1.0);
                    let f = match s.threshold {
                        None => 1.0,
                        Some(0.9) if s.seed == 42 => 1.0 - 0.1 * (c + 1.0),
                        Some(0.9) => 0.8,
                        Some(p) if p == 0.75 && s.seed == 47 && c == 0.0 => return None,
                        Some(0.75) => 1.1,
                        Some(_) => 1.0,
                    };
                    Some(record(s, &[b * f, b * f]))
                })
                .collect();
            Report::new(preset, &runs, records)
        };
        let rep = make(&preset);
        let col = |p: &Preset, t: f64| 1 + p.thresholds.iter().position(|&x| x == t).unwrap();
        let (c99, c90, c75) = (col(&preset, 0.99), col(&preset, 0.9), col(&preset, 0.75));
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        // 0.9 against the baseline: per case the mean of −10(c+1) and −20:
        // −15, −20, −25 → −20 over the cases.
        let o = rep.over_cases(c90, 0).unwrap();
        assert_eq!((o.cases, o.seeds), (3, 6));
        assert!(close(o.mean, -20.0), "{o:?}");
        assert!(o.ci95.0 < o.mean && o.mean < o.ci95.1, "{o:?}");
        // 0.99 is the baseline: 0 with a point interval.
        let z = rep.over_cases(c99, 0).unwrap();
        assert!(close(z.mean, 0.0) && z.ci95 == (0.0, 0.0), "{z:?}");
        // 0.75 − 0.9, per seed both ran. Case 0, seed 42 only:
        // 10 − (−10) = 20. Case 1: (10 + 20, 10 + 20) → 30. Case 2:
        // (10 + 30, 10 + 20) → 35. Mean 85/3.
        let d = rep.over_cases(c75, c90).unwrap();
        assert_eq!((d.cases, d.seeds), (3, 5));
        assert!(close(d.mean, 85.0 / 3.0), "{d:?}");
        // The reverse comparison is the negative.
        let r = rep.over_cases(c90, c75).unwrap();
        assert!(close(r.mean, -d.mean), "{r:?}");
        // The same comparisons with the thresholds in another order give
        // the same intervals (seeded by names, not column positions).
        let mut other = preset.clone();
        other.thresholds.rotate_left(1);
        let rep2 = make(&other);
        let (d99, d90, d75) = (col(&other, 0.99), col(&other, 0.9), col(&other, 0.75));
        assert_ne!(d90, c90);
        assert_eq!(rep2.over_cases(d90, 0), rep.over_cases(c90, 0));
        assert_eq!(rep2.over_cases(d75, d90), rep.over_cases(c75, c90));
        assert_eq!(rep2.over_cases(d99, 0), rep.over_cases(c99, 0));
        let csv = rep.over_cases_csv();
        assert!(
            csv.starts_with("arm,against,cases,seeds,mean_pct,ci95_low_pct,ci95_high_pct\n"),
            "{csv}"
        );
        assert!(csv.contains("\n0.9,baseline,3,6,-20.000,"), "{csv}");
        assert!(csv.contains("\n0.75,0.9,3,5,28.333,"), "{csv}");
        let md = rep.over_cases_markdown();
        assert!(md.contains("| 0.9 | baseline | 3 | 6 | -20.0 % |"), "{md}");
        assert!(md.contains("| 0.75 | 0.9 | 3 | 5 | +28.3 points |"), "{md}");
        // The change of the mean delay. 0.9 per case c: (10(c+1)(1 −
        // 0.1(c+1)) + 16(c+1)) / 30(c+1) − 1 = −16.7, −20, −23.3 % → −20.
        let o = rep.over_cases_delay(c90, 0).unwrap();
        assert_eq!((o.cases, o.seeds), (3, 6));
        assert!(close(o.mean, -20.0), "{o:?}");
        assert!(o.ci95.0 < o.mean && o.mean < o.ci95.1, "{o:?}");
        let z = rep.over_cases_delay(c99, 0).unwrap();
        assert!(close(z.mean, 0.0) && z.ci95 == (0.0, 0.0), "{z:?}");
        // 0.75 − 0.9 as 100·(Σ 0.75 − Σ 0.9) / Σ baseline: case 0 (seed 42)
        // 100·(11 − 9)/10 = 20; case 1 100·(66 − 48)/60 = 30; case 2
        // 100·(99 − 69)/90 = 33.3; mean 250/9, not the 85/3 of the per-seed
        // changes.
        let d = rep.over_cases_delay(c75, c90).unwrap();
        assert_eq!((d.cases, d.seeds), (3, 5));
        assert!(close(d.mean, 250.0 / 9.0), "{d:?}");
        let r = rep.over_cases_delay(c90, c75).unwrap();
        assert!(close(r.mean, -d.mean), "{r:?}");
        assert_eq!(
            rep2.over_cases_delay(d75, d90),
            rep.over_cases_delay(c75, c90)
        );
        assert_ne!(rep.over_cases_delay(c75, c90), rep.over_cases(c75, c90));
        let csv = rep.over_cases_delay_csv();
        assert!(
            csv.starts_with("arm,against,cases,seeds,mean_pct,ci95_low_pct,ci95_high_pct\n")
                && csv.contains("\n0.75,0.9,3,5,27.778,"),
            "{csv}"
        );
        let md = rep.over_cases_delay_markdown();
        assert!(md.contains("| 0.75 | 0.9 | 3 | 5 | +27.8 points |"), "{md}");
        // A report with no seeds in common has nothing to compare.
        let empty = Report::new(&preset, &[], Vec::new());
        assert_eq!(empty.over_cases(c90, 0), None);
        assert_eq!(empty.over_cases_delay(c90, 0), None);
    }

    /// A case's interval against the baseline is a function of the arm's
    /// paired runs alone, not of where its column is: the same runs
    /// collected with the thresholds in another order, with one arm left
    /// out, or with the seeds listed in another order give the same
    /// intervals bit for bit, and two arms with the same runs (under
    /// different names) the same interval.
    #[test]
    fn case_intervals_do_not_depend_on_the_column_layout() {
        let mut preset = Preset::named("quick").unwrap();
        preset.seeds = (0..12).map(|k| 42 + 5 * k).collect();
        preset.thresholds = vec![0.99, 0.9, 0.75, 0.5];
        // Spread baselines and arms (no two seeds alike), so that the
        // percentiles of 10,000 resamples depend on which are drawn; 0.5
        // has the runs of 0.9.
        let make = |preset: &Preset| {
            let runs = preset.runs(&base());
            let records: Vec<Option<RunRecord>> = runs
                .iter()
                .map(|s| {
                    let k = (s.seed - 42) as f64 / 5.0;
                    let b = 40.0 + 7.0 * ((k * 1.7).sin() + 1.0) + s.peak_flow / 1000.0;
                    let x = match s.threshold {
                        None => b,
                        Some(p) => {
                            let p = if p == 0.5 { 0.9 } else { p };
                            b * (1.0 + 0.2 * (k * 2.3 + 10.0 * p).cos())
                        }
                    };
                    Some(record(s, &[x]))
                })
                .collect();
            Report::new(preset, &runs, records)
        };
        let rep = make(&preset);
        let col = |p: &Preset, t: f64| 1 + p.thresholds.iter().position(|&x| x == t).unwrap();
        let mut rotated = preset.clone();
        rotated.thresholds.rotate_left(1);
        let mut fewer = preset.clone();
        fewer.thresholds.retain(|&t| t != 0.99);
        let mut reordered = preset.clone();
        reordered.seeds.reverse();
        let others = [make(&rotated), make(&fewer), make(&reordered)];
        let presets = [&rotated, &fewer, &reordered];
        let mut intervals = Vec::new();
        for i in 0..preset.cases.len() {
            for t in [0.99, 0.9, 0.75] {
                let p = rep.paired(i, col(&preset, t)).unwrap();
                assert!(
                    p.ci95.0 < p.ci95.1 && p.delay_ci95.0 < p.delay_ci95.1,
                    "{p:?}"
                );
                for (other, pr) in others.iter().zip(presets) {
                    if pr.thresholds.contains(&t) {
                        assert_eq!(other.paired(i, col(pr, t)), Some(p), "case {i}, {t}");
                    }
                }
                intervals.push(p.ci95);
            }
            assert_eq!(
                rep.paired(i, col(&preset, 0.5)),
                rep.paired(i, col(&preset, 0.9))
            );
        }
        // Different runs, different resamples: no two intervals alike.
        for (k, a) in intervals.iter().enumerate() {
            assert!(intervals[k + 1..].iter().all(|b| b != a), "{intervals:?}");
        }
    }

    /// The placebo arms are the last columns, named `placebo` and
    /// `placebo-smart`, and are paired with the baseline like any arm.
    #[test]
    fn the_placebos_are_columns_paired_with_the_baseline() {
        let mut preset = Preset::named("quick").unwrap();
        preset.placebo = true;
        preset.placebo_smart = true;
        let runs = preset.runs(&base());
        let records: Vec<Option<RunRecord>> = runs
            .iter()
            .map(|s| {
                let k = if s.seed == 42 { 10.0 } else { 30.0 };
                let f = match (s.placebo_shift, s.placebo_cars) {
                    (None, _) => 1.0,
                    (Some(_), PlaceboCars::One) => 1.1,
                    (Some(_), PlaceboCars::Smart) => 0.8,
                };
                Some(record(s, &[k * f, (k + 10.0) * f]))
            })
            .collect();
        let rep = Report::new(&preset, &runs, records);
        assert!(rep.missing.is_empty());
        let j = preset.thresholds.len() + 1;
        assert_eq!(rep.cells[0].len(), j + 2);
        assert_eq!(rep.column_name(j), "placebo");
        assert_eq!(rep.column_name(j + 1), "placebo-smart");
        let p = rep.paired(0, j).unwrap();
        assert_eq!(p.seeds, 2);
        assert!((p.mean_change_pct - 10.0).abs() < 1e-9, "{p:?}");
        let p = rep.paired(0, j + 1).unwrap();
        assert!((p.mean_change_pct + 20.0).abs() < 1e-9, "{p:?}");
        let csv = rep.paired_csv();
        assert!(
            csv.contains("4400,0.7,placebo,2,10.000,10.000,10.000,0"),
            "{csv}"
        );
        assert!(
            csv.contains("4400,0.7,placebo-smart,2,-20.000,-20.000,-20.000,0"),
            "{csv}"
        );
        // The smart placebo against the one-car placebo, over all cases:
        // -30 points of the baseline in every case.
        let o = rep.over_cases_delay(j + 1, j).unwrap();
        assert!((o.mean + 30.0).abs() < 1e-9, "{o:?}");
        assert!(
            rep.over_cases_delay_csv()
                .contains("placebo-smart,placebo,")
        );
    }

    /// A run that recorded lanes may stand in for one that did not (the
    /// cache's `get_same_run`): it fills the tables, but the plots come
    /// only from the runs asked to record.
    #[test]
    fn only_runs_asked_to_record_make_plots() {
        let preset = Preset::named("quick").unwrap();
        let runs = preset.runs(&base());
        let asked = runs.iter().filter(|s| !s.record_lanes.is_empty()).count();
        assert!(asked > 0 && asked < runs.len());
        let records: Vec<Option<RunRecord>> = runs
            .iter()
            .map(|s| {
                let mut r = record(s, &[10.0, 20.0]);
                r.time_space = Some(crate::timespace::TimeSpace { lanes: Vec::new() });
                Some(r)
            })
            .collect();
        let rep = Report::new(&preset, &runs, records);
        assert_eq!(rep.time_space.len(), asked);
        assert!(rep.missing.is_empty());
        assert_eq!(rep.cells[1][0].averages(), Some((15.0, 5.0, 20.0)));
    }
}
