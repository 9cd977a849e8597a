"""lanecast: lane-change success probabilities and the lane-drop advisory.

The probability model of Mehr & Eskandarian (IEEE T-ITS 2021) and the onboard
lane-drop advisory of the IJTST 2020 paper, from Python at native speed. The
path from physics to advice is the same as in the ``lanecast`` command line:

* :class:`Table` -- the normalised two-lane table P(mu, sigma, d): for
  lognormal(mu, sigma) headways and a unit window, the probability that some
  gap in the window is at least d long;
* :meth:`Table.lookup` -- table -> probability, with numpy broadcasting;
* :func:`prob` and :func:`curve` -- a physical situation (distance, speeds,
  time-headway parameters, critical gap, lane-change time) -> probability,
  over one or several lane changes;
* :func:`fit_traffic` -- detector records -> traffic parameters;
* :class:`Advisor` -- probability -> advice for vehicles on an ending lane;
* :func:`generate` -- the Monte Carlo that fills a table.

Every value is bit for bit what the ``lanecast`` command line prints for the
same input, because both call the same Rust code.
"""

from __future__ import annotations

import csv
import io
import json
import os
import sys
import warnings
from typing import Any, Iterable, Mapping, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

from . import _lanecast
from ._lanecast import TableError

__all__ = [
    "Advice",
    "AdviceBatch",
    "Advisor",
    "Table",
    "TableError",
    "curve",
    "fit_traffic",
    "generate",
    "prob",
    "__version__",
]

__version__: str = _lanecast.__version__

_DEFAULTS = _lanecast.defaults()

PathLike = Union[str, "os.PathLike[str]"]


def _as_f64(name: str, x: Any) -> np.ndarray:
    """``x`` as a float64 array, copied only when it is not float64 already
    (float32, integers, lists); views with any strides are kept as they are."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be numbers (a scalar, a sequence or an array): {e}") from None
    return a


def _whole(name: str, x: Any, minimum: int = 0) -> int:
    """``x`` as an int of at least ``minimum`` and below 2**64, or ValueError."""
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)):
        if isinstance(x, (float, np.floating)) and float(x).is_integer():
            x = int(x)
        else:
            raise ValueError(f"{name} {x!r} must be a whole number")
    x = int(x)
    if not minimum <= x < 2**64:
        raise ValueError(f"{name} {x} must be at least {minimum} (and below 2**64)")
    return x


def _result(a: np.ndarray, scalar: bool):
    return float(a.reshape(())) if scalar else a


def _clamp_warning(what: str, counts: Tuple[int, int, int, int], total: int, stacklevel: int = 3) -> None:
    points, mu, sigma, d = counts
    if points == 0:
        return
    axes = " ".join(n for n, c in (("mu", mu), ("sigma", sigma), ("d", d)) if c)
    if total == 1:
        msg = f"{what} lies outside the table; clamped {axes} to its edge"
    else:
        msg = f"{points} of {total} points lie outside the table and were clamped to its edge ({axes})"
    warnings.warn(msg, RuntimeWarning, stacklevel=stacklevel)


def _situation_warning(clamped: Tuple[bool, bool, bool], stacklevel: int = 3) -> None:
    if any(clamped):
        axes = " ".join(n for n, c in zip(("mu", "sigma", "d"), clamped) if c)
        warnings.warn(
            f"the situation leaves the table's range ({axes}); values at its edge were used",
            RuntimeWarning,
            stacklevel=stacklevel,
        )


class Table:
    """A lanecast table (``.lct``): P(mu, sigma, d) on a regular grid.

    Open one with :meth:`Table.open`, take the one built into the package with
    :meth:`Table.default`, or make one with :func:`generate`. A table is
    immutable and may be shared between threads.
    """

    __slots__ = ("_t",)

    def __init__(self, inner: Any) -> None:
        if not isinstance(inner, _lanecast._Table):
            raise TypeError("use Table.open(path), Table.default() or lanecast.generate(...)")
        self._t = inner

    @staticmethod
    def open(path: PathLike) -> "Table":
        """Reads and validates the table file ``path``.

        Raises FileNotFoundError or PermissionError when it cannot be read,
        and :class:`TableError` when it is damaged, foreign or partial (a
        shard: merge shards with ``lanecast merge`` first)."""
        return Table(_lanecast._Table.open(os.fspath(path)))

    @staticmethod
    def default() -> "Table":
        """The shipped default table (tables/default.lct: mu -6..2, sigma
        0..2, d 0..1), built into the package: it works from any folder."""
        return Table(_lanecast._Table.default())

    @staticmethod
    def from_bytes(data: bytes) -> "Table":
        """A table from the bytes of a ``.lct`` file (validated as
        :meth:`open` does)."""
        return Table(_lanecast._Table.from_bytes(bytes(data)))

    @property
    def path(self) -> Optional[str]:
        """The file the table was read from, or None."""
        p = self._t.path
        return None if p is None else os.fspath(p)

    @property
    def axes(self) -> dict:
        """The grid: a dict of float64 arrays ``mu``, ``sigma`` and ``d``."""
        return {name: self._t.axis(name) for name in ("mu", "sigma", "d")}

    @property
    def shape(self) -> Tuple[int, int, int]:
        """(n_mu, n_sigma, n_d)."""
        return tuple(count for (_, _, count) in self._t.axes_spec)  # type: ignore[return-value]

    def to_numpy(self) -> np.ndarray:
        """Every node's probability: float64, shape (n_mu, n_sigma, n_d)."""
        return self._t.to_numpy()

    @property
    def samples(self) -> int:
        """Monte Carlo paths per (mu, sigma) cell."""
        return self._t.samples

    @property
    def seed(self) -> int:
        """The seed of the table's random streams."""
        return self._t.seed

    @property
    def encoding(self) -> str:
        """The payload encoding: unorm16, unorm8, f16, f32 or counts."""
        return self._t.encoding

    @property
    def provenance(self) -> dict:
        """How the table was made (backend, grid, samples, seed, version, ...)."""
        text = self._t.provenance_json
        return json.loads(text) if text else {}

    def to_bytes(self) -> bytes:
        """The table file's bytes."""
        return bytes(self._t.to_bytes())

    def save(self, path: PathLike) -> None:
        """Writes the table to ``path`` atomically (a temporary file renamed
        into place; never over a device or through a symbolic link)."""
        self._t.save(os.fspath(path))

    def lookup(self, mu: Any, sigma: Any, d: Any, interp: str = "cubic", *, threads: int = 0):
        """P(mu, sigma, d) read from the table.

        ``mu``, ``sigma`` and ``d`` broadcast against each other as numpy
        arrays do (scalars, lists, arrays of any shape and dtype, strided
        views). Returns a float for scalar inputs, else a float64 ndarray of
        the broadcast shape. ``interp`` is ``"cubic"`` (the default: along
        u = mu - ln d, limited cubic in mu and sigma) or ``"trilinear"``.

        Values are bit for bit those of ``lanecast lookup``. Points outside
        the table's mu or sigma range (or its d axis) are read at its edge,
        with a RuntimeWarning that says so; a NaN, a negative sigma or a d
        outside [0, 1] raises ValueError. The GIL is released; arrays of more
        than 32768 points are split across ``threads`` threads (0 = one per
        core), with the same result as one thread.
        """
        m, s, dd = _as_f64("mu", mu), _as_f64("sigma", sigma), _as_f64("d", d)
        scalar = m.ndim == 0 and s.ndim == 0 and dd.ndim == 0
        out, counts = self._t.lookup_arrays(m, s, dd, interp, _whole("threads", threads))
        if counts[0]:
            what = f"(mu {float(m)!r}, sigma {float(s)!r}, d {float(dd)!r})" if scalar else "a point"
            _clamp_warning(what, counts, out.size)
        return _result(out, scalar)

    def __repr__(self) -> str:
        n_mu, n_sigma, n_d = self.shape
        where = f" from {self.path!r}" if self.path else ""
        return f"<lanecast.Table {n_mu}x{n_sigma}x{n_d} {self.encoding}, {self.samples} paths per cell{where}>"


def _table(table: Optional[Table]) -> Any:
    if table is None:
        return _default_table()._t
    if isinstance(table, Table):
        return table._t
    if isinstance(table, (str, os.PathLike)):
        return Table.open(table)._t
    raise TypeError(f"table must be a lanecast.Table, a path or None, not {type(table).__name__}")


_DEFAULT_TABLE: Optional[Table] = None


def _default_table() -> Table:
    global _DEFAULT_TABLE
    if _DEFAULT_TABLE is None:
        _DEFAULT_TABLE = Table.default()
    return _DEFAULT_TABLE


LaneSpec = Tuple[float, float, float]


def _lanes(lanes: Iterable[Sequence[float]]) -> list:
    out = []
    for k, lane in enumerate(lanes):
        try:
            v, mu_t, sigma = (float(x) for x in lane)
        except (TypeError, ValueError):
            raise ValueError(
                f"lanes[{k}] = {lane!r} must be (speed, mu_t, sigma): the lane's speed (m/s) and the "
                "lognormal parameters of its time headway (s), e.g. (33.0, 1.1, 0.6)"
            ) from None
        out.append((v, mu_t, sigma))
    return out


def prob(
    distance: Any,
    ego_speed: Any,
    lanes: Iterable[Sequence[float]],
    *,
    delta: float = _DEFAULTS["delta"],
    s0: float = _DEFAULTS["s0"],
    gap_extra: float = 0.0,
    lane_change_time: float = _DEFAULTS["lane_change_time"],
    table: Optional[Table] = None,
    interp: str = "cubic",
    threads: int = 0,
):
    """P that a vehicle at ``ego_speed`` (m/s) reaches the last of ``lanes``
    within ``distance`` (m), as ``lanecast prob`` computes it.

    ``lanes`` lists ``(speed, mu_t, sigma)`` for each target lane in the order
    they are crossed: its speed (m/s) and the lognormal parameters of its time
    headway (s). The critical gap is ``delta * speed + s0 + gap_extra``.
    ``distance`` and ``ego_speed`` broadcast; the result is a float for
    scalars, else an ndarray. ``table`` defaults to the bundled table.
    """
    x, v = _as_f64("distance", distance), _as_f64("ego_speed", ego_speed)
    scalar = x.ndim == 0 and v.ndim == 0
    out, clamped = _lanecast.prob_arrays(
        _table(table), x, v, _lanes(lanes), float(delta), float(s0), float(gap_extra),
        float(lane_change_time), interp, _whole("threads", threads),
    )
    _situation_warning(clamped)
    return _result(out, scalar)


def curve(
    ego_speed: float,
    lanes: Iterable[Sequence[float]],
    max_distance: float,
    step: float = _DEFAULTS["step"],
    *,
    delta: float = _DEFAULTS["delta"],
    s0: float = _DEFAULTS["s0"],
    gap_extra: float = 0.0,
    lane_change_time: float = _DEFAULTS["lane_change_time"],
    table: Optional[Table] = None,
    interp: str = "cubic",
) -> Tuple[np.ndarray, np.ndarray]:
    """P(x) for x = 0, step, ..., max_distance, as ``lanecast curve`` gives it.

    Returns ``(distances, probabilities)``: ``probabilities`` has one row per
    number of lanes crossed (row j: reaching ``lanes[j]``, i.e. the column
    ``p_{j+2}_lanes`` of the CLI's CSV)."""
    d, p, clamped = _lanecast.curve_arrays(
        _table(table), float(ego_speed), _lanes(lanes), float(max_distance), float(step),
        float(delta), float(s0), float(gap_extra), float(lane_change_time), interp,
    )
    _situation_warning(clamped)
    return d, p


_RECORD_COLUMNS = ("detector", "lane", "time_s", "speed_mps")
_PARAM_COLUMNS = ("link", "lane", "start_s", "end_s", "speed_mps", "mu_t", "sigma", "count", "flag")


def _columns(obj: Any, names: Sequence[str], what: str) -> list:
    """The columns ``names`` of a table-like object (a pandas DataFrame, a dict
    of sequences, a numpy structured array) as lists."""
    cols = []
    for name in names:
        try:
            col = obj[name]
        except (KeyError, IndexError, ValueError, TypeError):
            raise ValueError(
                f"{what} has no column {name!r}: it needs the columns {', '.join(names)}"
            ) from None
        cols.append(list(col.tolist() if hasattr(col, "tolist") else col))
    n = len(cols[0])
    for name, col in zip(names, cols):
        if len(col) != n:
            raise ValueError(f"{what}: column {name!r} has {len(col)} values but {names[0]!r} has {n}")
    return cols


def _csv_text(names: Sequence[str], cols: list) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(names)
    for row in zip(*cols):
        w.writerow(["" if x is None or (isinstance(x, float) and x != x) else
                    (repr(float(x)) if isinstance(x, (float, np.floating)) else x) for x in row])
    return buf.getvalue()


def _is_path(x: Any) -> bool:
    return isinstance(x, (str, os.PathLike))


def fit_traffic(
    records: Any,
    *,
    interval: float = _DEFAULTS["interval"],
    min_count: int = int(_DEFAULTS["min_count"]),
    as_frame: Optional[bool] = None,
):
    """Traffic parameters from detector records, as ``lanecast fit-traffic``.

    ``records`` is a path to the records CSV (columns detector, lane, time_s,
    speed_mps) or any object with those columns (a pandas DataFrame, a dict
    of sequences). Per detector (link), lane and interval of ``interval``
    seconds it fits the mean speed and the lognormal time headway (mu_t,
    sigma); intervals with fewer than ``min_count`` headways are flagged
    ``too_few_vehicles`` and their parameters are None.

    Returns a pandas DataFrame when pandas is installed (or ``as_frame`` is
    True), else a list of dicts; either can be given to :class:`Advisor`. The
    values are those of the CLI's parameter file, rounding included.
    """
    if _is_path(records):
        text = _lanecast.read_text_file(os.fspath(records), "records")
    else:
        text = _csv_text(_RECORD_COLUMNS, _columns(records, _RECORD_COLUMNS, "records"))
    rows, _ = _lanecast.fit_traffic_csv(text, float(interval), _whole("min_count", min_count))
    dicts = [
        {
            "link": link, "lane": lane, "start_s": start, "end_s": end,
            "speed_mps": v, "mu_t": mu, "sigma": s, "count": count,
            "flag": "" if v is not None else "too_few_vehicles",
        }
        for (link, lane, start, end, v, mu, s, count) in rows
    ]
    if as_frame is False:
        return dicts
    try:
        import pandas as pd
    except ImportError:
        if as_frame:
            raise
        return dicts
    return pd.DataFrame(dicts, columns=list(_PARAM_COLUMNS))


def _params_csv(params: Any) -> str:
    if _is_path(params):
        return _lanecast.read_text_file(os.fspath(params), "traffic parameters")
    if isinstance(params, list):
        if params and not isinstance(params[0], Mapping):
            raise ValueError("params as a list must hold dicts, as fit_traffic(..., as_frame=False) returns")
        cols = [[row.get(c) for row in params] for c in _PARAM_COLUMNS]
        return _csv_text(_PARAM_COLUMNS, cols)
    return _csv_text(_PARAM_COLUMNS, _columns(params, _PARAM_COLUMNS, "params"))


def _road_json(road: Any) -> str:
    if _is_path(road):
        return _lanecast.read_text_file(os.fspath(road), "road")
    if isinstance(road, Mapping):
        return json.dumps(road)
    raise TypeError("road must be a path to a road JSON file or a dict of its contents (see examples/i81.json)")


class Advice(NamedTuple):
    """The advice for one vehicle at one moment (``lanecast advise --json``)."""

    decision: str
    """``"change_lanes"`` or ``"stay"``."""
    reason: str
    """threshold_crossed, above_threshold, unsafe_gap, not_on_ending_lane or parameters_missing."""
    explanation: str
    """The reason in words."""
    probability: Optional[float]
    """P of reaching a continuing lane before the lane end (None when not evaluated)."""
    distance_to_lane_end: Optional[float]
    """Metres to the lane end (None when the lane does not end ahead)."""
    lane_changes: int
    """Lane changes needed to reach a continuing lane."""
    speed_guard_applied: bool
    """Whether the speed guard replaced an adjacent lane's speed."""


class AdviceBatch(NamedTuple):
    """The advice for many vehicles: one array entry per vehicle."""

    change: np.ndarray
    """bool: True where the decision is change_lanes."""
    reason: np.ndarray
    """The reason codes (numpy str array)."""
    probability: np.ndarray
    """float64, NaN where P was not evaluated."""
    distance_to_lane_end: np.ndarray
    """float64, NaN where the lane does not end ahead."""
    lane_changes: np.ndarray
    """uint32."""
    speed_guard_applied: np.ndarray
    """bool."""

    @property
    def decision(self) -> np.ndarray:
        """``"change_lanes"`` or ``"stay"`` per vehicle."""
        return np.where(self.change, "change_lanes", "stay")


class Advisor:
    """The lane-drop advisor (IJTST 2020, Section 2.2.3) for one road.

    ``road`` is a road JSON file (see examples/i81.json) or a dict of its
    contents; ``params`` the traffic parameters: a parameter CSV written by
    ``lanecast fit-traffic``, or what :func:`fit_traffic` returns. A vehicle
    on an ending lane is advised to change lanes when P, the probability of
    reaching a continuing lane before the lane end, falls below
    ``threshold``; with a lead or lag vehicle given, Toledo's safety check
    must pass too.
    """

    def __init__(
        self,
        road: Any,
        params: Any,
        table: Optional[Table] = None,
        threshold: float = _DEFAULTS["threshold"],
        speed_guard: float = _DEFAULTS["speed_guard"],
        lane_change_time: float = _DEFAULTS["lane_change_time"],
        *,
        delta: float = _DEFAULTS["delta"],
        s0: float = _DEFAULTS["s0"],
        gap_extra: float = 0.0,
    ) -> None:
        self.threshold = float(threshold)
        self._a = _lanecast._Advisor(
            _table(table), _road_json(road), _params_csv(params), self.threshold,
            float(speed_guard), float(lane_change_time), float(delta), float(s0), float(gap_extra),
        )

    @property
    def road(self) -> dict:
        """The road as read: name, links (id, start, length, lanes in metres)
        and drops (link index, position, sign position, lanes before/after)."""
        name, links, drops = self._a.road()
        return {
            "name": name,
            "links": [dict(id=i, start=s, length=l, lanes=n) for (i, s, l, n) in links],
            "drops": [
                dict(link=k, position=p, sign_position=sp, lanes_before=b, lanes_after=a)
                for (k, p, sp, b, a) in drops
            ],
        }

    def advise(
        self,
        lane: int,
        position: float,
        speed: float,
        time: float,
        lead: Optional[Tuple[float, float]] = None,
        lag: Optional[Tuple[float, float]] = None,
        seed: int = 1,
    ) -> Advice:
        """The advice for a vehicle in ``lane`` (0 = rightmost) at
        ``position`` (m from the road's start) with ``speed`` (m/s) at
        ``time`` (s). ``lead``/``lag`` are ``(gap, speed)`` of the vehicles
        in the target lane for the safety check, whose random terms come
        from ``seed``."""
        lane = _whole("lane", lane)
        if lane >= 2**32:
            raise ValueError(f"lane {lane} is not a lane number")
        seed = _whole("seed", seed)
        lead = None if lead is None else (float(lead[0]), float(lead[1]))
        lag = None if lag is None else (float(lag[0]), float(lag[1]))
        return Advice(*self._a.advise(lane, float(position), float(speed), float(time), lead, lag, seed))

    def advise_many(
        self,
        lane: Any,
        position: Any,
        speed: Any,
        time: Any,
        lead_gap: Any = np.nan,
        lead_speed: Any = np.nan,
        lag_gap: Any = np.nan,
        lag_speed: Any = np.nan,
        seed: Any = 1,
    ) -> AdviceBatch:
        """:meth:`advise` for a whole fleet: every argument broadcasts to one
        length (NaN gaps: no lead or lag vehicle). Vehicle k gets exactly the
        advice ``advise`` gives it with its own values and seed."""
        arrays = np.broadcast_arrays(
            np.asarray(lane), _as_f64("position", position), _as_f64("speed", speed),
            _as_f64("time", time), _as_f64("lead_gap", lead_gap), _as_f64("lead_speed", lead_speed),
            _as_f64("lag_gap", lag_gap), _as_f64("lag_speed", lag_speed), np.asarray(seed),
        )
        if arrays[0].ndim > 1:
            raise ValueError("advise_many takes 1-D arrays (one entry per vehicle)")
        lane_a = np.ravel(arrays[0])
        if lane_a.size and (lane_a.dtype.kind not in "iu" or lane_a.min() < 0 or lane_a.max() >= 2**32):
            raise ValueError("lane must hold non-negative integers (0 = the rightmost lane)")
        seed_a = np.ravel(arrays[8])
        if seed_a.size and (seed_a.dtype.kind not in "iu" or seed_a.min() < 0):
            raise ValueError("seed must hold non-negative integers")
        lists = [np.ravel(a).tolist() for a in arrays]
        change, reason, p, dist, changes, guard, codes = self._a.advise_arrays(*lists)
        return AdviceBatch(change, np.asarray(codes)[reason], p, dist, changes, guard)


def generate(
    grid: str = "reference",
    samples: int = 1_000_000,
    seed: int = 2021,
    backend: str = "auto",
    threads: int = 0,
    progress: bool = True,
    *,
    adapter: Optional[str] = None,
    encoding: str = "unorm16",
) -> Table:
    """Fills a table by Monte Carlo, as ``lanecast generate`` does, in memory.

    ``grid`` is ``reference``, ``default``, ``high``, a spec such as
    ``"mu=-6:2:0.025;sigma=0:2:0.025;d=0:1:0.005"`` or a file holding one.
    ``backend`` is ``auto`` (a hardware GPU when one opens, else the CPU),
    ``gpu`` or ``cpu``; the table does not depend on it, nor on ``threads``
    (0 = one per core). A progress bar shows when tqdm is installed and
    ``progress`` is true. Ctrl-C raises KeyboardInterrupt within about 0.1 s
    and leaves nothing behind. Save the result with :meth:`Table.save`.
    """
    samples = _whole("samples", samples, 1)
    seed = _whole("seed", seed)
    threads = _whole("threads", threads)
    bar = None
    callback = None
    if progress:
        try:
            from tqdm.auto import tqdm
        except ImportError:
            tqdm = None
        if tqdm is not None:
            bar = tqdm(total=int(samples), unit="path", desc="lanecast.generate")

            def callback(done: int, total: int) -> None:
                bar.update(done - bar.n)

    command = [
        "python: lanecast.generate",
        f"grid={grid}", f"samples={samples}", f"seed={seed}", f"backend={backend}",
        f"threads={threads}", f"encoding={encoding}",
    ]
    if adapter is not None:
        command.append(f"adapter={adapter}")
    try:
        t = _lanecast.generate_table(
            os.fspath(grid), samples, seed, str(backend), adapter, threads, str(encoding),
            callback, not progress, command,
        )
    finally:
        if bar is not None:
            bar.close()
    return Table(t)
