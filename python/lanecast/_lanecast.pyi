"""Type stubs of the extension module lanecast._lanecast (python/src/lib.rs).

The public API is the package ``lanecast`` (python/lanecast/__init__.py); this
module is its engine and takes arrays already converted to float64.
"""

from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

class TableError(ValueError):
    """A table file that is damaged, truncated, foreign or partial (a shard)."""

class _Table:
    @staticmethod
    def open(path: str) -> "_Table": ...
    @staticmethod
    def from_bytes(bytes: bytes) -> "_Table": ...
    @staticmethod
    def default() -> "_Table": ...
    @property
    def path(self) -> Optional[str]: ...
    @property
    def axes_spec(self) -> List[Tuple[float, float, int]]: ...
    def axis(self, name: str) -> npt.NDArray[np.float64]: ...
    def to_numpy(self) -> npt.NDArray[np.float64]: ...
    @property
    def samples(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def encoding(self) -> str: ...
    @property
    def provenance_json(self) -> str: ...
    def to_bytes(self) -> bytes: ...
    def save(self, path: str) -> None: ...
    def lookup_arrays(
        self,
        mu: npt.NDArray[np.float64],
        sigma: npt.NDArray[np.float64],
        d: npt.NDArray[np.float64],
        interp: str,
        threads: int,
    ) -> Tuple[npt.NDArray[np.float64], Tuple[int, int, int, int]]: ...

class _Advisor:
    def __init__(
        self,
        table: _Table,
        road_json: str,
        params_csv: str,
        threshold: float,
        speed_guard: float,
        lane_change_time: float,
        delta: float,
        s0: float,
        gap_extra: float,
    ) -> None: ...
    def road(
        self,
    ) -> Tuple[str, List[Tuple[str, float, float, int]], List[Tuple[int, float, float, int, int]]]: ...
    def advise(
        self,
        lane: int,
        position: float,
        speed: float,
        time: float,
        lead: Optional[Tuple[float, float]],
        lag: Optional[Tuple[float, float]],
        seed: int,
    ) -> Tuple[str, str, str, Optional[float], Optional[float], int, bool]: ...
    def advise_arrays(
        self,
        lane: List[int],
        position: List[float],
        speed: List[float],
        time: List[float],
        lead_gap: List[float],
        lead_speed: List[float],
        lag_gap: List[float],
        lag_speed: List[float],
        seed: List[int],
    ) -> Tuple[
        npt.NDArray[np.bool_],
        npt.NDArray[np.uint8],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.uint32],
        npt.NDArray[np.bool_],
        List[str],
    ]: ...

def prob_arrays(
    table: _Table,
    distance: npt.NDArray[np.float64],
    ego_speed: npt.NDArray[np.float64],
    lanes_spec: List[Tuple[float, float, float]],
    delta: float,
    s0: float,
    gap_extra: float,
    lane_change_time: float,
    interp: str,
    threads: int,
) -> Tuple[npt.NDArray[np.float64], Tuple[bool, bool, bool]]: ...
def curve_arrays(
    table: _Table,
    ego_speed: float,
    lanes_spec: List[Tuple[float, float, float]],
    max_distance: float,
    step: float,
    delta: float,
    s0: float,
    gap_extra: float,
    lane_change_time: float,
    interp: str,
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], Tuple[bool, bool, bool]]: ...
def read_text_file(path: str, what: str) -> str: ...
def fit_traffic_csv(
    records: str, interval: float, min_count: int
) -> Tuple[
    List[Tuple[str, int, float, float, Optional[float], Optional[float], Optional[float], int]], str
]: ...
def generate_table(
    grid: str,
    samples: int,
    seed: int,
    backend: str,
    adapter: Optional[str],
    threads: int,
    encoding: str,
    progress: Optional[Callable[[int, int], Any]],
    quiet: bool,
    command: List[str],
) -> _Table: ...
def defaults() -> Dict[str, float]: ...
