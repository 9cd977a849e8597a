//! `lanecast._lanecast`: the extension module behind the `lanecast` Python
//! package (python/lanecast/).
//!
//! The Python layer converts its inputs once (`numpy.asarray(x, float64)`,
//! which copies only what is not float64 already) and hands over arrays of
//! any shape and strides; this module broadcasts them in place
//! (`ndarray` views with zero strides, never materialised), releases the
//! GIL and computes with the same library calls as the `lanecast` command
//! line, so every value is bit for bit the CLI's. Large arrays are split
//! across a rayon pool; every element is computed on its own, so any
//! thread count gives the same array.
//!
//! The path of the library stays visible: `Table` (the artifact),
//! `lookup` (table → probability), `prob`/`curve` (physical → normalised →
//! probability), `Advisor` (probability → advice), `generate` (the Monte
//! Carlo that fills a table).

use lanecast::advisor::road::Road;
use lanecast::advisor::traffic::TrafficParams;
use lanecast::advisor::{self, AdvisorConfig, Decision, Neighbours, SafetyRng, Vehicle};
use lanecast::format::{Encoding, LoadError, Table as CoreTable, TableView};
use lanecast::generator::{Control, GenerateError, Workload, cpu, generate_in_blocks};
use lanecast::interp::{Interpolator, LANES, Lookup, Scheme, SigmaMajor, check_point};
use lanecast::model::{Clamped, Evaluator, GapRule, Lane, ModelError};
use ndarray::{ArrayViewD, IxDyn, Zip};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn};
use pyo3::exceptions::{
    PyFileNotFoundError, PyIsADirectoryError, PyKeyboardInterrupt, PyOSError, PyPermissionError,
    PyRuntimeError, PyValueError,
};
use pyo3::prelude::*;
use rayon::prelude::*;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

pyo3::create_exception!(
    _lanecast,
    TableError,
    PyValueError,
    "A table file that is damaged, truncated, foreign (not a lanecast table) or partial (a shard)."
);

/// Below this many points a call runs on the calling thread: a pool's
/// start-up would cost more than it saves.
const PARALLEL_MIN_POINTS: usize = 1 << 15;

/// The whole error chain, "context: cause: its cause", as the CLI prints it.
fn chain(e: &(dyn std::error::Error + 'static)) -> String {
    lanecast::error::Chain(e).to_string()
}

fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// An OSError of the class Python uses for `kind`.
fn io_error(kind: std::io::ErrorKind, msg: String) -> PyErr {
    match kind {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
        std::io::ErrorKind::IsADirectory => PyIsADirectoryError::new_err(msg),
        _ => PyOSError::new_err(msg),
    }
}

fn load_error(e: &LoadError) -> PyErr {
    match e {
        LoadError::Io(_, io) => io_error(io.kind(), chain(e)),
        _ => TableError::new_err(chain(e)),
    }
}

/// Reads a text input whole, as the CLI does: at most
/// `lanecast::cli::MAX_TEXT_INPUT` bytes, UTF-8, and errors that name the
/// file.
fn read_text(path: &Path, what: &str) -> PyResult<String> {
    use std::io::Read;
    let shown = path.display();
    let failed = |e: std::io::Error| io_error(e.kind(), format!("cannot read {what} {shown}: {e}"));
    if std::fs::metadata(path).map_err(failed)?.is_dir() {
        return Err(PyIsADirectoryError::new_err(format!(
            "cannot read {what} {shown}: it is a folder; give a file"
        )));
    }
    // Read at most one byte past the limit: a device or pipe has no length
    // to check first (/dev/zero never ends).
    let limit = lanecast::cli::MAX_TEXT_INPUT;
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(limit + 1).read_to_end(&mut bytes))
        .map_err(failed)?;
    if bytes.len() as u64 > limit {
        return Err(value_error(format!(
            "{what} {shown} holds more than {} GiB of text, the most lanecast reads at once; split it, e.g. by detector or by day",
            limit >> 30
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        value_error(format!(
            "cannot read {what} {shown}: not UTF-8 text (the first bad byte is at offset {})",
            e.utf8_error().valid_up_to()
        ))
    })
}

fn scheme(name: &str) -> PyResult<Scheme> {
    Scheme::from_name(name).ok_or_else(|| {
        value_error(format!(
            "interp {name:?} is not a scheme: use \"cubic\" (the default) or \"trilinear\""
        ))
    })
}

/// Rayon pools by thread count, built once each.
fn pool(threads: usize) -> PyResult<Arc<rayon::ThreadPool>> {
    static POOLS: OnceLock<Mutex<HashMap<usize, Arc<rayon::ThreadPool>>>> = OnceLock::new();
    let mut pools = POOLS
        .get_or_init(Mutex::default)
        .lock()
        .unwrap_or_else(|p| p.into_inner());
    if let Some(p) = pools.get(&threads) {
        return Ok(Arc::clone(p));
    }
    let p = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("lanecast-{i}"))
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start {threads} threads: {e}")))?;
    let p = Arc::new(p);
    pools.insert(threads, Arc::clone(&p));
    Ok(p)
}

/// The threads for `points` elements when `threads` were asked for (0 =
/// one per core), checked as `generate --threads` checks them.
fn threads_for(threads: usize, points: usize) -> PyResult<usize> {
    let n = cpu::check_threads(threads).map_err(|e| value_error(format!("threads: {e}")))?;
    Ok(if points < PARALLEL_MIN_POINTS { 1 } else { n })
}

/// The broadcast shape of `shapes` by numpy's rules.
fn broadcast_shape(names: &[&str], shapes: &[&[usize]]) -> PyResult<Vec<usize>> {
    let rank = shapes.iter().map(|s| s.len()).max().unwrap_or(0);
    let mut out = vec![1usize; rank];
    for s in shapes {
        for (k, &n) in s.iter().rev().enumerate() {
            let o = &mut out[rank - 1 - k];
            if *o == 1 {
                *o = n;
            } else if n != 1 && n != *o {
                let shown: Vec<String> = names
                    .iter()
                    .zip(shapes)
                    .map(|(name, s)| format!("{name} {s:?}"))
                    .collect();
                return Err(value_error(format!(
                    "shapes do not broadcast together: {}",
                    shown.join(", ")
                )));
            }
        }
    }
    Ok(out)
}

fn broadcast<'a>(v: &'a ArrayViewD<'a, f64>, shape: &[usize]) -> PyResult<ArrayViewD<'a, f64>> {
    v.broadcast(IxDyn(shape))
        .ok_or_else(|| value_error("internal error: a shape that broadcasts did not"))
}

/// Points moved to the table's edge, by axis.
#[derive(Clone, Copy, Debug, Default)]
struct ClampCount {
    points: usize,
    mu: usize,
    sigma: usize,
    d: usize,
}

/// The probability at one point, counting a clamped point in `c` and
/// flagging a bad one (NaN, σ < 0, d outside [0, 1]) in `bad`, whose value
/// is then NaN: the batch raises afterwards, naming the first such point.
#[inline(always)]
fn checked(
    interp: &Interpolator<'_>,
    (m, s, d): (f64, f64, f64),
    c: &mut ClampCount,
    bad: &AtomicBool,
) -> f64 {
    match interp.checked_point(m, s, d) {
        Ok(l) => {
            c.add(&l);
            l.probability
        }
        Err(_) => {
            bad.store(true, Ordering::Relaxed);
            f64::NAN
        }
    }
}

impl ClampCount {
    #[inline(always)]
    fn add(&mut self, l: &Lookup) {
        let (m, s, d) = (
            usize::from(l.clamped_mu),
            usize::from(l.clamped_sigma),
            usize::from(l.clamped_d),
        );
        self.points += m | s | d;
        self.mu += m;
        self.sigma += s;
        self.d += d;
    }
    fn merge(a: ClampCount, b: ClampCount) -> ClampCount {
        ClampCount {
            points: a.points + b.points,
            mu: a.mu + b.mu,
            sigma: a.sigma + b.sigma,
            d: a.d + b.d,
        }
    }
}

/// One input of a batch, read by flat (C-order) index without copying: a
/// C-contiguous array of the full shape, a single value broadcast
/// everywhere, or a strided 1-D view.
enum Flat<'a> {
    Slice(&'a [f64]),
    Scalar(f64),
    Strided(ndarray::ArrayView1<'a, f64>),
}

impl Flat<'_> {
    #[inline(always)]
    fn get(&self, i: usize) -> f64 {
        match self {
            Flat::Slice(s) => s[i],
            Flat::Scalar(x) => *x,
            Flat::Strided(v) => v[i],
        }
    }
}

/// `v` as a [`Flat`] input of a batch of `shape`, when it is one.
fn flat<'a>(v: &ArrayViewD<'a, f64>, shape: &[usize]) -> Option<Flat<'a>> {
    if v.len() == 1 {
        return v.iter().next().map(|&x| Flat::Scalar(x));
    }
    if v.shape() != shape {
        return None;
    }
    if let Some(s) = v.to_slice() {
        return Some(Flat::Slice(s));
    }
    v.clone()
        .into_dimensionality::<ndarray::Ix1>()
        .ok()
        .map(Flat::Strided)
}

/// The most points [`lookup_blocked`] sorts at once (per thread): 2^18
/// points are 8 MiB of (μ, σ, d, index) sorted by μ cell, which stay in
/// L3 with the table's working set. Smaller inputs go in one chunk per
/// thread. (Chunks of 2^14–2^17 measured 7–10 % slower on this VM, 2^20
/// slower too, with four times the memory.)
const MAX_CHUNK: usize = 1 << 18;

/// The cell index along one axis, for sorting only: any index in
/// `0..count` would give the same values (a NaN or out-of-table coordinate
/// goes to an edge cell).
#[derive(Clone, Copy)]
struct CellKey {
    start: f64,
    inv_step: f64,
    last: f64,
}

impl CellKey {
    fn new(a: &lanecast::grid::Axis) -> CellKey {
        CellKey {
            start: a.start,
            inv_step: 1.0 / a.step,
            last: f64::from(a.count - 1),
        }
    }

    #[inline(always)]
    fn of(&self, x: f64) -> usize {
        let t = (x - self.start) * self.inv_step;
        // NaN fails the comparison.
        if t > 0.0 {
            // SAFETY: 0 < t ≤ last < 2^32, so its integer part is a u32.
            (unsafe { t.min(self.last).to_int_unchecked::<u32>() }) as usize
        } else {
            0
        }
    }
}

/// One point of a chunk while it is sorted by μ cell.
#[derive(Clone, Copy, Default)]
struct Pending {
    mu: f64,
    sigma: f64,
    d: f64,
    index: u32,
}

/// One thread's buffers for [`lookup_blocked`], kept from chunk to chunk.
#[derive(Default)]
struct SortScratch {
    keys: Vec<u32>,
    by_mu_cell: Vec<u32>,
    count: Vec<u32>,
    by_mu: Vec<Pending>,
    mu: Vec<f64>,
    sigma: Vec<f64>,
    d: Vec<f64>,
    index: Vec<u32>,
    got: Vec<Lookup>,
}

/// Makes `v` at least `n` long (new slots default), keeping what it holds.
fn grow<T: Clone + Default>(v: &mut Vec<T>, n: usize) {
    if v.len() < n {
        v.resize(n, T::default());
    }
}

/// `count[c]` ← the number of keys below c (a counting sort's starts).
fn starts(count: &mut [u32]) {
    let mut total = 0;
    for c in count {
        (*c, total) = (total, total + *c);
    }
}

/// Fills `w.by_mu` with a chunk's `n` points (point k of the chunk is
/// `(mu(k), sigma(k), d(k))`) in order of μ cell, by a counting sort: keys,
/// counts, then the scatter. `w.by_mu_cell[c]` is then where cell c ends.
#[inline(always)]
fn sort_by_mu(
    w: &mut SortScratch,
    km: &CellKey,
    n_mu: usize,
    n: usize,
    (mu, sigma, d): (
        impl Fn(usize) -> f64,
        impl Fn(usize) -> f64,
        impl Fn(usize) -> f64,
    ),
) {
    w.by_mu_cell.clear();
    w.by_mu_cell.resize(n_mu, 0);
    // Every slot below n is written before it is read (the keys in order,
    // the counting sort as a permutation), so these buffers only grow,
    // never refill.
    grow(&mut w.keys, n);
    for (k, key) in w.keys[..n].iter_mut().enumerate() {
        let c = km.of(mu(k));
        *key = c as u32;
        w.by_mu_cell[c] += 1;
    }
    starts(&mut w.by_mu_cell);
    grow(&mut w.by_mu, n);
    for (k, &key) in w.keys[..n].iter().enumerate() {
        let slot = &mut w.by_mu_cell[key as usize];
        w.by_mu[*slot as usize] = Pending {
            mu: mu(k),
            sigma: sigma(k),
            d: d(k),
            index: k as u32,
        };
        *slot += 1;
    }
}

/// How [`lookup_blocked`] orders the points of a chunk after sorting them
/// by μ cell.
#[derive(Clone, Copy, PartialEq)]
enum Within {
    /// In the μ sort's order, looked up with `Interpolator::points`, which
    /// asks for the table's lines ahead: the cubic scheme on the σ-major
    /// copy, where a μ cell's nodes (4 μ columns × every d row) stay in L2.
    /// 80.8 against 103.3 ns a point, when it came, for the μ-then-d sort
    /// it replaced (one thread; 43.4 against 52.1 on two).
    MuOrder,
    /// By σ cell into columns, four at a time with `point_x4`: the file's
    /// layout ([μ][σ][d]), read by trilinear lookups and by cubic ones
    /// without the copy (trilinear: 69.3 against 86.5 ns in μ order).
    BySigma,
}

/// Points a [`Within::MuOrder`] chunk gathers, checks and looks up at once.
const BLOCK: usize = 1 << 10;

/// Lookups at flat points, visited cell by cell: each chunk's points are
/// sorted by μ cell (a counting sort of (μ, σ, d, index)), then taken as
/// [`Within`] says, each value written back at its index. Each point is
/// computed on its own, so the values are those of any other order; only
/// the cache sees a difference (the table is read about once per chunk
/// instead of missing at every point). Returns the clamp counts and
/// whether any point was bad.
fn lookup_blocked(
    interp: &Interpolator<'_>,
    grid: &lanecast::grid::Grid,
    (mu, sigma, d): (&Flat<'_>, &Flat<'_>, &Flat<'_>),
    out: &mut [f64],
    threads: usize,
    within: Within,
) -> PyResult<(ClampCount, bool)> {
    let (km, ks) = (CellKey::new(&grid.mu), CellKey::new(&grid.sigma));
    let (n_mu, n_sigma) = (grid.mu.count as usize, grid.sigma.count as usize);
    let chunk = out.len().div_ceil(threads).clamp(1, MAX_CHUNK);
    let bad = AtomicBool::new(false);
    let run = |w: &mut SortScratch, (b, out): (usize, &mut [f64])| -> ClampCount {
        let first = b * chunk;
        let n = out.len();
        // Three C-contiguous inputs (the usual case) are read as slices,
        // without matching on `Flat` at every point.
        match (mu, sigma, d) {
            (Flat::Slice(m), Flat::Slice(s), Flat::Slice(x)) => {
                let (m, s, x) = (
                    &m[first..first + n],
                    &s[first..first + n],
                    &x[first..first + n],
                );
                sort_by_mu(w, &km, n_mu, n, (|k| m[k], |k| s[k], |k| x[k]));
            }
            _ => sort_by_mu(
                w,
                &km,
                n_mu,
                n,
                (
                    |k| mu.get(first + k),
                    |k| sigma.get(first + k),
                    |k| d.get(first + k),
                ),
            ),
        }
        let mut c = ClampCount::default();
        if within == Within::MuOrder {
            for v in [&mut w.mu, &mut w.sigma, &mut w.d] {
                grow(v, BLOCK);
            }
            grow(&mut w.got, BLOCK);
            for block in w.by_mu[..n].chunks(BLOCK) {
                let k = block.len();
                let mut any_bad = false;
                for (i, p) in block.iter().enumerate() {
                    // A bad point is looked up at a good one and replaced.
                    let ok = check_point(p.mu, p.sigma, p.d).is_ok();
                    any_bad |= !ok;
                    (w.mu[i], w.sigma[i], w.d[i]) = if ok {
                        (p.mu, p.sigma, p.d)
                    } else {
                        (0.0, 0.0, 0.5)
                    };
                }
                interp.points(&w.mu[..k], &w.sigma[..k], &w.d[..k], &mut w.got[..k]);
                for (p, g) in block.iter().zip(&w.got[..k]) {
                    out[p.index as usize] = g.probability;
                    c.add(g);
                }
                if any_bad {
                    for p in block {
                        if check_point(p.mu, p.sigma, p.d).is_err() {
                            out[p.index as usize] = f64::NAN;
                            bad.store(true, Ordering::Relaxed);
                        }
                    }
                }
            }
            return c;
        }
        let mut lo = 0usize;
        for &hi in &w.by_mu_cell {
            let cell = &w.by_mu[lo..hi as usize];
            lo = hi as usize;
            // Within the μ cell, by σ cell, into columns.
            w.count.clear();
            w.count.resize(n_sigma, 0);
            for p in cell {
                w.count[ks.of(p.sigma)] += 1;
            }
            starts(&mut w.count);
            let m = cell.len();
            for v in [&mut w.mu, &mut w.sigma, &mut w.d] {
                grow(v, m);
            }
            grow(&mut w.index, m);
            for p in cell {
                let slot = &mut w.count[ks.of(p.sigma)];
                let at = *slot as usize;
                (w.mu[at], w.sigma[at], w.d[at], w.index[at]) = (p.mu, p.sigma, p.d, p.index);
                *slot += 1;
            }
            // Four at a time where all four are valid (the same bits as
            // one at a time), else one by one with the checks.
            let quads = m / LANES * LANES;
            for q in (0..quads).step_by(LANES) {
                let pm: [f64; LANES] = w.mu[q..q + LANES].try_into().unwrap_or_default();
                let ps: [f64; LANES] = w.sigma[q..q + LANES].try_into().unwrap_or_default();
                let pd: [f64; LANES] = w.d[q..q + LANES].try_into().unwrap_or_default();
                if (0..LANES).all(|l| check_point(pm[l], ps[l], pd[l]).is_ok()) {
                    for (l, got) in interp.point_x4(pm, ps, pd).iter().enumerate() {
                        c.add(got);
                        out[w.index[q + l] as usize] = got.probability;
                    }
                } else {
                    for l in 0..LANES {
                        let v = checked(interp, (pm[l], ps[l], pd[l]), &mut c, &bad);
                        out[w.index[q + l] as usize] = v;
                    }
                }
            }
            for q in quads..m {
                let p = (w.mu[q], w.sigma[q], w.d[q]);
                out[w.index[q] as usize] = checked(interp, p, &mut c, &bad);
            }
        }
        c
    };
    let counts = if threads == 1 {
        let mut w = SortScratch::default();
        out.chunks_mut(chunk)
            .enumerate()
            .map(|x| run(&mut w, x))
            .fold(ClampCount::default(), ClampCount::merge)
    } else {
        pool(threads)?.install(|| {
            out.par_chunks_mut(chunk)
                .enumerate()
                .map_init(SortScratch::default, run)
                .reduce(ClampCount::default, ClampCount::merge)
        })
    };
    Ok((counts, bad.load(Ordering::Relaxed)))
}

/// Below this many points the batch is computed in its own order (the
/// sort costs more than the cache misses it saves).
const SORT_MIN_POINTS: usize = 1 << 13;

/// A lanecast table (`.lct`): the normalised two-lane probabilities
/// P(μ, σ, d) with their grid, sample count and provenance.
#[pyclass(frozen, module = "lanecast._lanecast", name = "_Table")]
struct Table {
    inner: Arc<CoreTable>,
    /// Where it was read from (`None` for the bundled or a generated table).
    path: Option<PathBuf>,
    /// The σ-major copy of a unorm16 table for large cubic lookups
    /// (`Interpolator::with_sigma_major`), made at the first one.
    by_sigma: OnceLock<Option<SigmaMajor>>,
}

impl Table {
    fn view(&self) -> TableView<'_> {
        self.inner.view()
    }
}

/// The one rule for shards (`lanecast::cli::require_complete`).
fn complete(table: CoreTable, path: Option<&Path>) -> PyResult<CoreTable> {
    lanecast::cli::require_complete(&table, path)
        .map_err(|e| TableError::new_err(format!("{e:#}")))?;
    Ok(table)
}

#[pymethods]
impl Table {
    /// Reads and validates a table file.
    #[staticmethod]
    fn open(path: PathBuf) -> PyResult<Table> {
        let t = CoreTable::load(&path).map_err(|e| load_error(&e))?;
        let t = complete(t, Some(&path))?;
        Ok(Table {
            inner: Arc::new(t),
            path: Some(path),
            by_sigma: OnceLock::new(),
        })
    }

    /// Reads a table from the bytes of a `.lct` file.
    #[staticmethod]
    fn from_bytes(bytes: Vec<u8>) -> PyResult<Table> {
        let t = CoreTable::from_bytes(bytes)
            .map_err(|e| TableError::new_err(format!("not a valid table: {}", chain(&e))))?;
        Ok(Table {
            inner: Arc::new(complete(t, None)?),
            path: None,
            by_sigma: OnceLock::new(),
        })
    }

    /// The table built into the package (tables/default.lct).
    #[staticmethod]
    fn default() -> PyResult<Table> {
        let t = lanecast::format::bundled_table().ok_or_else(|| {
            TableError::new_err(
                "this lanecast was built without its bundled table; use Table.open(path)",
            )
        })?;
        Ok(Table {
            inner: Arc::new(complete(t, None)?),
            path: None,
            by_sigma: OnceLock::new(),
        })
    }

    /// The file it was read from, or None.
    #[getter]
    fn path(&self) -> Option<PathBuf> {
        self.path.clone()
    }

    /// (start, step, count) of the μ, σ and d axes.
    #[getter]
    fn axes_spec(&self) -> [(f64, f64, u32); 3] {
        let g = self.inner.header().grid;
        [g.mu, g.sigma, g.d].map(|a| (a.start, a.step, a.count))
    }

    /// The axis values, as the table stores them.
    fn axis<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let g = self.inner.header().grid;
        let axis = match name {
            "mu" => g.mu,
            "sigma" => g.sigma,
            "d" => g.d,
            _ => {
                return Err(value_error(format!(
                    "no axis {name:?}: the axes are mu, sigma, d"
                )));
            }
        };
        Ok(PyArray1::from_vec(py, axis.values().collect()))
    }

    /// Every node's probability, float64, shape (n_mu, n_sigma, n_d).
    fn to_numpy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let view = self.view();
        let g = *view.grid();
        let (nm, ns, nd) = (
            g.mu.count as usize,
            g.sigma.count as usize,
            g.d.count as usize,
        );
        let mut data = Vec::with_capacity(nm * ns * nd);
        for i in 0..g.mu.count {
            for j in 0..g.sigma.count {
                for k in 0..g.d.count {
                    data.push(view.get(i, j, k));
                }
            }
        }
        let a = ndarray::Array3::from_shape_vec((nm, ns, nd), data)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(PyArray3::from_owned_array(py, a))
    }

    /// Monte Carlo paths per (μ, σ) cell.
    #[getter]
    fn samples(&self) -> u64 {
        self.inner.header().samples_per_cell
    }

    /// The seed of the table's random streams.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.header().seed
    }

    /// The payload encoding: unorm16, unorm8, f16, f32 or counts.
    #[getter]
    fn encoding(&self) -> &'static str {
        self.inner.header().encoding.name()
    }

    /// The provenance block (JSON text).
    #[getter]
    fn provenance_json(&self) -> String {
        self.view().provenance().to_string()
    }

    /// The file's bytes.
    fn to_bytes(&self) -> Vec<u8> {
        self.inner.bytes().to_vec()
    }

    /// Writes the table to `path` atomically, never over a device or
    /// through a symbolic link.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let inner = Arc::clone(&self.inner);
        py.detach(|| inner.write_atomic(&path))
            .map_err(|e| PyOSError::new_err(chain(&e)))
    }

    /// Lookups at broadcast (μ, σ, d): returns (p, clamp counts (points, mu,
    /// sigma, d)). The first bad point raises ValueError with its flat
    /// index.
    #[allow(clippy::type_complexity)]
    fn lookup_arrays<'py>(
        &self,
        py: Python<'py>,
        mu: PyReadonlyArrayDyn<'py, f64>,
        sigma: PyReadonlyArrayDyn<'py, f64>,
        d: PyReadonlyArrayDyn<'py, f64>,
        interp: &str,
        threads: usize,
    ) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, (usize, usize, usize, usize))> {
        let scheme = scheme(interp)?;
        let (mu, sigma, d) = (mu.as_array(), sigma.as_array(), d.as_array());
        let shape = broadcast_shape(
            &["mu", "sigma", "d"],
            &[mu.shape(), sigma.shape(), d.shape()],
        )?;
        let out = PyArrayDyn::<f64>::zeros(py, IxDyn(&shape), false);
        let mut out_rw = out.readwrite();
        let mut o = out_rw.as_array_mut();
        let (bm, bs, bd) = (
            broadcast(&mu, &shape)?,
            broadcast(&sigma, &shape)?,
            broadcast(&d, &shape)?,
        );
        let n = o.len();
        let threads = threads_for(threads, n)?;
        let view = self.view();
        let interp = Interpolator::new(&view).with_scheme(scheme);
        let bad = AtomicBool::new(false);
        let point = |o: &mut f64, m: f64, s: f64, dd: f64, c: &mut ClampCount| {
            *o = checked(&interp, (m, s, dd), c, &bad);
        };
        let grid = *view.grid();
        let flats = (flat(&bm, &shape), flat(&bs, &shape), flat(&bd, &shape));
        let sorted = n >= SORT_MIN_POINTS;
        let counts = py.detach(|| -> PyResult<ClampCount> {
            if let (true, (Some(m), Some(s), Some(dd)), Some(out)) =
                (sorted, &flats, o.as_slice_mut())
            {
                // The cubic scheme reads the σ-major copy (made for it
                // only) in μ-sorted order; trilinear, and cubic without the
                // copy, read the file's layout by σ cell (see `Within`).
                let copy = match scheme {
                    Scheme::Cubic => self
                        .by_sigma
                        .get_or_init(|| SigmaMajor::new(&view))
                        .as_ref(),
                    _ => None,
                };
                let with_copy;
                let (reader, within) = match copy {
                    Some(copy) => {
                        with_copy = interp.clone().with_sigma_major(copy, &view);
                        (&with_copy, Within::MuOrder)
                    }
                    None => (&interp, Within::BySigma),
                };
                let (c, b) = lookup_blocked(reader, &grid, (m, s, dd), out, threads, within)?;
                if b {
                    bad.store(true, Ordering::Relaxed);
                }
                return Ok(c);
            }
            let zip = Zip::from(&mut o).and(&bm).and(&bs).and(&bd);
            if threads == 1 {
                let mut c = ClampCount::default();
                zip.for_each(|o, &m, &s, &dd| point(o, m, s, dd, &mut c));
                Ok(c)
            } else {
                Ok(pool(threads)?.install(|| {
                    zip.into_par_iter()
                        .fold(ClampCount::default, |mut c, (o, &m, &s, &dd)| {
                            point(o, m, s, dd, &mut c);
                            c
                        })
                        .reduce(ClampCount::default, ClampCount::merge)
                }))
            }
        })?;
        if bad.load(Ordering::Relaxed) {
            // The first bad point in C order, with the CLI's message.
            for (k, ((&m, &s), &dd)) in bm.iter().zip(bs.iter()).zip(bd.iter()).enumerate() {
                if let Err(e) = interp.checked_point(m, s, dd) {
                    return Err(value_error(format!(
                        "point {k} (mu {m:?}, sigma {s:?}, d {dd:?}): {e}"
                    )));
                }
            }
        }
        drop(out_rw);
        Ok((out, (counts.points, counts.mu, counts.sigma, counts.d)))
    }
}

/// Lanes of `(speed, mu_t, sigma)` under one gap rule and lane-change time.
fn lanes(spec: &[(f64, f64, f64)], rule: GapRule, lane_change_time: f64) -> PyResult<Vec<Lane>> {
    if spec.is_empty() {
        return Err(value_error(
            "lanes is empty: give at least one (speed, mu_t, sigma), in the order the lanes are crossed",
        ));
    }
    Ok(spec
        .iter()
        .map(|&(v, mu, s)| Lane::new(v, mu, s, rule, lane_change_time))
        .collect())
}

/// The scheme and the lanes of a `prob` or `curve` call: the critical gap
/// `delta·v + s0 + gap_extra` and the lane-change time of every lane.
fn situation(
    interp: &str,
    spec: &[(f64, f64, f64)],
    (delta, s0, extra): (f64, f64, f64),
    lane_change_time: f64,
) -> PyResult<(Scheme, Vec<Lane>)> {
    let rule = GapRule { delta, s0, extra };
    Ok((scheme(interp)?, lanes(spec, rule, lane_change_time)?))
}

/// The model's error as the CLI words it, with `advice` (this call's
/// knobs) where the evaluation's grid was too long.
fn model_message(e: &ModelError, advice: &str) -> String {
    use lanecast::model::InputError;
    match e {
        ModelError::BadInput(InputError::TooManyPoints(_)) => format!("{}; {advice}", chain(e)),
        _ => chain(e),
    }
}

fn merge_clamped(a: Clamped, b: Clamped) -> Clamped {
    Clamped {
        mu: a.mu || b.mu,
        sigma: a.sigma || b.sigma,
        d: a.d || b.d,
    }
}

/// P of reaching the last of `lanes` within `distance` for broadcast
/// (distance, ego_speed): returns (p, (mu, sigma, d) clamped anywhere).
#[pyfunction]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn prob_arrays<'py>(
    py: Python<'py>,
    table: &Table,
    distance: PyReadonlyArrayDyn<'py, f64>,
    ego_speed: PyReadonlyArrayDyn<'py, f64>,
    lanes_spec: Vec<(f64, f64, f64)>,
    delta: f64,
    s0: f64,
    gap_extra: f64,
    lane_change_time: f64,
    interp: &str,
    threads: usize,
) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, (bool, bool, bool))> {
    let (scheme, lanes) = situation(
        interp,
        &lanes_spec,
        (delta, s0, gap_extra),
        lane_change_time,
    )?;
    let (x, v) = (distance.as_array(), ego_speed.as_array());
    let shape = broadcast_shape(&["distance", "ego_speed"], &[x.shape(), v.shape()])?;
    let out = PyArrayDyn::<f64>::zeros(py, IxDyn(&shape), false);
    let mut out_rw = out.readwrite();
    let mut o = out_rw.as_array_mut();
    let (bx, bv) = (broadcast(&x, &shape)?, broadcast(&v, &shape)?);
    let n = o.len();
    // Several lanes cost a convolution each: parallel from a few points.
    let threads = if lanes.len() > 1 && n >= 64 {
        cpu::check_threads(threads).map_err(|e| value_error(format!("threads: {e}")))?
    } else {
        threads_for(threads, n)?
    };
    let view = table.view();
    let bad = AtomicBool::new(false);
    let one = |ev: &mut Evaluator<'_>, o: &mut f64, x: f64, v: f64, c: &mut Clamped| match ev
        .probability(v, &lanes, x)
    {
        Ok(e) => {
            *c = merge_clamped(*c, e.clamped);
            *o = e.probability;
        }
        Err(_) => {
            bad.store(true, Ordering::Relaxed);
            *o = f64::NAN;
        }
    };
    let new_evaluator = || Evaluator::new(&view).with_scheme(scheme);
    let clamped = py.detach(|| -> PyResult<Clamped> {
        let zip = Zip::from(&mut o).and(&bx).and(&bv);
        if threads == 1 {
            let mut ev = new_evaluator();
            let mut c = Clamped::default();
            zip.for_each(|o, &x, &v| one(&mut ev, o, x, v, &mut c));
            Ok(c)
        } else {
            Ok(pool(threads)?.install(|| {
                zip.into_par_iter()
                    .fold(
                        || (new_evaluator(), Clamped::default()),
                        |(mut ev, mut c), (o, &x, &v)| {
                            one(&mut ev, o, x, v, &mut c);
                            (ev, c)
                        },
                    )
                    .map(|(_, c)| c)
                    .reduce(Clamped::default, merge_clamped)
            }))
        }
    })?;
    if bad.load(Ordering::Relaxed) {
        let mut ev = new_evaluator();
        for (k, (&x, &v)) in bx.iter().zip(bv.iter()).enumerate() {
            if let Err(e) = ev.probability(v, &lanes, x) {
                let e = model_message(&e, "use a shorter distance (several lanes use a 1 m grid)");
                return Err(value_error(format!(
                    "point {k} (distance {x:?}, ego_speed {v:?}): {e}"
                )));
            }
        }
    }
    drop(out_rw);
    Ok((out, (clamped.mu, clamped.sigma, clamped.d)))
}

/// The curves P(x), x = 0, step, …, max_distance, for 2 to len(lanes) + 1
/// lanes: returns (distances, probabilities (one row per lane count),
/// clamped (mu, sigma, d)).
#[pyfunction]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn curve_arrays<'py>(
    py: Python<'py>,
    table: &Table,
    ego_speed: f64,
    lanes_spec: Vec<(f64, f64, f64)>,
    max_distance: f64,
    step: f64,
    delta: f64,
    s0: f64,
    gap_extra: f64,
    lane_change_time: f64,
    interp: &str,
) -> PyResult<(
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    (bool, bool, bool),
)> {
    let (scheme, lanes) = situation(
        interp,
        &lanes_spec,
        (delta, s0, gap_extra),
        lane_change_time,
    )?;
    let view = table.view();
    let c = py
        .detach(|| {
            Evaluator::new(&view)
                .with_scheme(scheme)
                .curve(ego_speed, &lanes, max_distance, step)
        })
        .map_err(|e| {
            value_error(model_message(
                &e,
                "use a larger step or a shorter max_distance",
            ))
        })?;
    let distances: Vec<f64> = (0..c.len()).map(|k| c.distance(k)).collect();
    let rows = c.by_lanes.len();
    let flat: Vec<f64> = c.by_lanes.iter().flatten().copied().collect();
    let p = ndarray::Array2::from_shape_vec((rows, c.len()), flat)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok((
        PyArray1::from_vec(py, distances),
        PyArray2::from_owned_array(py, p),
        (c.clamped.mu, c.clamped.sigma, c.clamped.d),
    ))
}

/// Reads a text file for the Python layer (the CLI's size and UTF-8 rules,
/// FileNotFoundError/PermissionError by cause).
#[pyfunction]
fn read_text_file(path: PathBuf, what: &str) -> PyResult<String> {
    read_text(&path, what)
}

/// One fitted interval: (link, lane, start_s, end_s, speed, mu_t, sigma,
/// count), speed/mu_t/sigma None where flagged.
type FitRow = (
    String,
    u32,
    f64,
    f64,
    Option<f64>,
    Option<f64>,
    Option<f64>,
    usize,
);

/// `lanecast fit-traffic` on records CSV text: the parameter rows as the
/// CLI's parameter file holds them (its rounding included), and that file's
/// text.
#[pyfunction]
fn fit_traffic_csv(
    py: Python<'_>,
    records: String,
    interval: f64,
    min_count: usize,
) -> PyResult<(Vec<FitRow>, String)> {
    let csv = py
        .detach(|| TrafficParams::fit(&records, interval, min_count).map(|p| p.to_csv()))
        .map_err(|e| value_error(format!("records: {}", chain(&e))))?;
    // Read back, so the rows are exactly the values `advise` reads.
    let p = TrafficParams::from_csv(&csv)
        .map_err(|e| PyRuntimeError::new_err(format!("internal error: {}", chain(&e))))?;
    let rows = p
        .rows()
        .map(|r| {
            (
                r.link.clone(),
                r.lane,
                r.start,
                r.end,
                r.fit.map(|f| f.0),
                r.fit.map(|f| f.1),
                r.fit.map(|f| f.2),
                r.count,
            )
        })
        .collect();
    Ok((rows, csv))
}

/// What the advisor owns (its table) and what borrows it.
type AdvisorOf<'a> = advisor::Advisor<'a>;

self_cell::self_cell!(
    struct AdvisorCell {
        owner: Arc<CoreTable>,
        #[covariant]
        dependent: AdvisorOf,
    }
);

/// The lane-drop advisor over one road, traffic parameters and table.
#[pyclass(module = "lanecast._lanecast", name = "_Advisor")]
struct Advisor {
    cell: AdvisorCell,
}

/// One advice as a tuple: (decision, reason code, explanation, probability,
/// distance to the lane end, lane changes, speed guard applied).
type AdviceTuple = (
    &'static str,
    &'static str,
    String,
    Option<f64>,
    Option<f64>,
    u32,
    bool,
);

fn advice_tuple(a: &advisor::Advice) -> AdviceTuple {
    (
        match a.decision {
            Decision::ChangeLanes => "change_lanes",
            Decision::Stay => "stay",
        },
        a.reason.code(),
        a.reason.to_string(),
        a.probability,
        a.distance_to_lane_end,
        a.lane_changes,
        a.speed_guard_applied,
    )
}

/// A lead or lag vehicle's (gap, speed), which must be finite.
fn finite_pair(pair: Option<(f64, f64)>, what: &str) -> Result<Option<(f64, f64)>, String> {
    match pair {
        Some((g, v)) if !(g.is_finite() && v.is_finite()) => {
            Err(format!("{what} ({g}, {v}) must be a finite (gap, speed)"))
        }
        p => Ok(p),
    }
}

#[pymethods]
impl Advisor {
    #[new]
    #[allow(clippy::too_many_arguments)]
    fn new(
        table: &Table,
        road_json: &str,
        params_csv: &str,
        threshold: f64,
        speed_guard: f64,
        lane_change_time: f64,
        delta: f64,
        s0: f64,
        gap_extra: f64,
    ) -> PyResult<Advisor> {
        if !(speed_guard.is_finite() && speed_guard >= 0.0) {
            return Err(value_error(format!(
                "speed_guard {speed_guard} must be a finite speed of at least 0 m/s (0 turns the guard off)"
            )));
        }
        if !(0.0..=1.0).contains(&threshold) {
            return Err(value_error(format!(
                "threshold {threshold} must lie in [0, 1]"
            )));
        }
        let road =
            Road::from_json(road_json).map_err(|e| value_error(format!("road: {}", chain(&e))))?;
        let params = TrafficParams::from_csv(params_csv)
            .map_err(|e| value_error(format!("params: {}", chain(&e))))?;
        let config = AdvisorConfig {
            threshold,
            speed_guard,
            gap: GapRule {
                delta,
                s0,
                extra: gap_extra,
            },
            lane_change_time,
        };
        let cell = AdvisorCell::new(Arc::clone(&table.inner), |t| {
            advisor::Advisor::new(&t.view(), road, params, config)
        });
        Ok(Advisor { cell })
    }

    /// The road's links as (id, start, length, lanes) and its drops as
    /// (link index, position, sign position, lanes before, lanes after), in
    /// metres.
    #[allow(clippy::type_complexity)]
    fn road(
        &self,
    ) -> (
        String,
        Vec<(String, f64, f64, u32)>,
        Vec<(usize, f64, f64, u32, u32)>,
    ) {
        let r = self.cell.borrow_dependent().road();
        (
            r.name.clone(),
            r.links
                .iter()
                .map(|l| (l.id.clone(), l.start, l.length, l.lanes))
                .collect(),
            r.drops
                .iter()
                .map(|d| {
                    (
                        d.link,
                        d.position,
                        d.sign_position,
                        d.lanes_before,
                        d.lanes_after,
                    )
                })
                .collect(),
        )
    }

    /// One vehicle's advice, as `lanecast advise` gives it.
    #[allow(clippy::too_many_arguments)]
    fn advise(
        &mut self,
        lane: u32,
        position: f64,
        speed: f64,
        time: f64,
        lead: Option<(f64, f64)>,
        lag: Option<(f64, f64)>,
        seed: u64,
    ) -> PyResult<AdviceTuple> {
        let lead = finite_pair(lead, "lead").map_err(value_error)?;
        let lag = finite_pair(lag, "lag").map_err(value_error)?;
        let vehicle = Vehicle {
            lane,
            position,
            speed,
            time,
        };
        let neighbours = (lead.is_some() || lag.is_some()).then_some(Neighbours { lead, lag });
        let mut rng = SafetyRng::new(seed);
        let a = self
            .cell
            .with_dependent_mut(|_, adv| {
                adv.advise(&vehicle, neighbours.as_ref().map(|n| (n, &mut rng)))
            })
            .map_err(|e| value_error(chain(&e)))?;
        Ok(advice_tuple(&a))
    }

    /// Many vehicles at once (1-D arrays of one length; NaN gaps mean no
    /// lead or lag vehicle): each vehicle as `advise` with its own seed.
    /// Returns (decision codes 1 = change lanes, reason index, probability
    /// (NaN where not evaluated), distance to lane end (NaN), lane changes,
    /// speed guard applied), plus the reason codes by index; the first bad
    /// vehicle raises with its index.
    #[allow(clippy::too_many_arguments, clippy::type_complexity)]
    fn advise_arrays<'py>(
        &mut self,
        py: Python<'py>,
        lane: Vec<u32>,
        position: Vec<f64>,
        speed: Vec<f64>,
        time: Vec<f64>,
        lead_gap: Vec<f64>,
        lead_speed: Vec<f64>,
        lag_gap: Vec<f64>,
        lag_speed: Vec<f64>,
        seed: Vec<u64>,
    ) -> PyResult<(
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<u8>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<u32>>,
        Bound<'py, PyArray1<bool>>,
        Vec<&'static str>,
    )> {
        let n = lane.len();
        for (name, len) in [
            ("position", position.len()),
            ("speed", speed.len()),
            ("time", time.len()),
            ("lead_gap", lead_gap.len()),
            ("lead_speed", lead_speed.len()),
            ("lag_gap", lag_gap.len()),
            ("lag_speed", lag_speed.len()),
            ("seed", seed.len()),
        ] {
            if len != n {
                return Err(value_error(format!(
                    "advise_arrays: {name} has {len} values but lane has {n}"
                )));
            }
        }
        const CODES: [&str; 5] = [
            "threshold_crossed",
            "above_threshold",
            "unsafe_gap",
            "not_on_ending_lane",
            "parameters_missing",
        ];
        let result = py.detach(|| {
            self.cell.with_dependent_mut(|_, adv| {
                let mut out = (
                    Vec::with_capacity(n),
                    Vec::with_capacity(n),
                    Vec::with_capacity(n),
                    Vec::with_capacity(n),
                    Vec::with_capacity(n),
                    Vec::with_capacity(n),
                );
                for k in 0..n {
                    let pair = |g: f64, v: f64, what| {
                        finite_pair((!g.is_nan()).then_some((g, v)), what)
                            .map_err(|e| format!("vehicle {k}: {e}"))
                    };
                    let lead = pair(lead_gap[k], lead_speed[k], "lead")?;
                    let lag = pair(lag_gap[k], lag_speed[k], "lag")?;
                    let vehicle = Vehicle {
                        lane: lane[k],
                        position: position[k],
                        speed: speed[k],
                        time: time[k],
                    };
                    let neighbours =
                        (lead.is_some() || lag.is_some()).then_some(Neighbours { lead, lag });
                    let mut rng = SafetyRng::new(seed[k]);
                    let a = adv
                        .advise(&vehicle, neighbours.as_ref().map(|nb| (nb, &mut rng)))
                        .map_err(|e| format!("vehicle {k}: {}", chain(&e)))?;
                    out.0.push(a.decision == Decision::ChangeLanes);
                    let code = a.reason.code();
                    out.1
                        .push(CODES.iter().position(|c| *c == code).unwrap_or(CODES.len()) as u8);
                    out.2.push(a.probability.unwrap_or(f64::NAN));
                    out.3.push(a.distance_to_lane_end.unwrap_or(f64::NAN));
                    out.4.push(a.lane_changes);
                    out.5.push(a.speed_guard_applied);
                }
                Ok::<_, String>(out)
            })
        });
        let (change, reason, p, dist, changes, guard) = result.map_err(value_error)?;
        Ok((
            PyArray1::from_vec(py, change),
            PyArray1::from_vec(py, reason),
            PyArray1::from_vec(py, p),
            PyArray1::from_vec(py, dist),
            PyArray1::from_vec(py, changes),
            PyArray1::from_vec(py, guard),
            CODES.to_vec(),
        ))
    }
}

/// `lanecast generate` in memory: the table of `grid` with `samples` paths
/// per cell from `seed`, on `backend` (auto, gpu, cpu). Polls Ctrl-C
/// (KeyboardInterrupt) and calls `progress(done, total)` every 0.1 s.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn generate_table(
    py: Python<'_>,
    grid: &str,
    samples: u64,
    seed: u64,
    backend: &str,
    adapter: Option<String>,
    threads: usize,
    encoding: &str,
    progress: Option<Py<PyAny>>,
    quiet: bool,
    command: Vec<String>,
) -> PyResult<Table> {
    use lanecast::cli::backend::{Choice, Selected};
    let grid =
        lanecast::cli::resolve_grid(grid).map_err(|e| value_error(format!("grid: {e:#}")))?;
    let encoding = Encoding::from_name(encoding).ok_or_else(|| {
        value_error(format!(
            "unknown encoding {encoding:?}: use unorm16, unorm8, f16, f32 or counts"
        ))
    })?;
    let choice = match backend {
        "auto" => Choice::Auto,
        "gpu" => Choice::Gpu,
        "cpu" => Choice::Cpu,
        b => {
            return Err(value_error(format!(
                "backend {b:?} must be \"auto\", \"gpu\" or \"cpu\""
            )));
        }
    };
    let work = Workload {
        grid,
        seed,
        paths: 0..samples,
    };
    work.validate().map_err(|e| value_error(chain(&e)))?;
    let threads_used =
        cpu::check_threads(threads).map_err(|e| value_error(format!("threads: {e}")))?;
    lanecast::resources::check_memory(
        "generating this grid",
        lanecast::resources::generation_memory(&grid, threads_used),
    )
    .map_err(|e| {
        value_error(format!(
            "{e}; use coarser axis steps, fewer threads, or split the grid"
        ))
    })?;
    let selected = py
        .detach(|| Selected::open(choice, adapter.as_deref(), threads, quiet, &work))
        .map_err(|e| value_error(format!("{e:#}")))?;
    let control = Control::new();
    let block = lanecast::generator::default_block(&work);
    let started = Instant::now();
    let result = std::thread::scope(|scope| -> PyResult<Result<_, GenerateError>> {
        let job =
            scope.spawn(|| generate_in_blocks(&work, &selected, &control, block, None, |_| Ok(())));
        let mut outcome = Ok(());
        while !job.is_finished() {
            py.detach(|| std::thread::sleep(Duration::from_millis(100)));
            if outcome.is_ok() {
                if let Err(e) = py.check_signals() {
                    control.cancel();
                    outcome = Err(e);
                } else if let Some(cb) = &progress {
                    if let Err(e) = cb.call1(py, (control.paths_done(), work.path_count())) {
                        control.cancel();
                        outcome = Err(e);
                    }
                }
            }
        }
        let r = job
            .join()
            .map_err(|_| PyRuntimeError::new_err("the generator thread panicked"))?;
        outcome?;
        Ok(r)
    })?;
    let counts = match result {
        Ok(c) => c,
        Err(GenerateError::Cancelled) => {
            return Err(PyKeyboardInterrupt::new_err(
                "generation stopped; no table made",
            ));
        }
        Err(e @ (GenerateError::BadInput(_) | GenerateError::Grid(_))) => {
            return Err(value_error(chain(&e)));
        }
        Err(e) => return Err(PyRuntimeError::new_err(chain(&e))),
    };
    if let Some(cb) = &progress {
        cb.call1(py, (control.paths_done(), work.path_count()))?;
    }
    let wall = started.elapsed().as_secs_f64();
    let mut prov = lanecast::provenance::Provenance::new(
        "cpu",
        threads_used,
        wall,
        grid,
        samples,
        work.paths.clone(),
        seed,
        command,
    );
    selected.describe(&mut prov);
    let table = CoreTable::from_counts(&counts, samples, encoding, &prov.to_json())
        .map_err(|e| PyRuntimeError::new_err(chain(&e)))?;
    Ok(Table {
        inner: Arc::new(table),
        path: None,
        by_sigma: OnceLock::new(),
    })
}

/// The lane-drop advisor's defaults and the model's, for the Python layer.
#[pyfunction]
fn defaults() -> HashMap<&'static str, f64> {
    HashMap::from([
        ("threshold", advisor::DEFAULT_THRESHOLD),
        ("speed_guard", advisor::DEFAULT_SPEED_GUARD),
        (
            "lane_change_time",
            lanecast::model::DEFAULT_LANE_CHANGE_TIME,
        ),
        ("delta", lanecast::model::DEFAULT_DELTA),
        ("s0", lanecast::model::DEFAULT_S0),
        ("step", lanecast::model::DEFAULT_STEP),
        ("interval", lanecast::advisor::traffic::DEFAULT_INTERVAL),
        (
            "min_count",
            lanecast::advisor::traffic::DEFAULT_MIN_COUNT as f64,
        ),
    ])
}

#[pymodule]
fn _lanecast(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("TableError", m.py().get_type::<TableError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<Table>()?;
    m.add_class::<Advisor>()?;
    m.add_function(wrap_pyfunction!(prob_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(curve_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(read_text_file, m)?)?;
    m.add_function(wrap_pyfunction!(fit_traffic_csv, m)?)?;
    m.add_function(wrap_pyfunction!(generate_table, m)?)?;
    m.add_function(wrap_pyfunction!(defaults, m)?)?;
    Ok(())
}
