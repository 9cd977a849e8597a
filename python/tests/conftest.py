"""Shared fixtures: the repository, the `lanecast` command line to compare
with, and deterministic detector records.

Tests that need the command line or SUMO skip where it is missing, and fail
instead when CI is set (.ci/run builds and installs both)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
IN_CI = bool(os.environ.get("CI"))


def need(ok: bool, why: str) -> None:
    """Skip (or, in CI, fail) unless ``ok``."""
    if not ok:
        if IN_CI:
            pytest.fail(f"{why} (CI runs this test: set it up, see .ci/run)")
        pytest.skip(why)


def _binary(name: str, env: str) -> Path | None:
    if os.environ.get(env):
        return Path(os.environ[env])
    found = [p for p in (ROOT / "target" / "release" / name, ROOT / "target" / "debug" / name) if p.is_file()]
    if found:
        return max(found, key=lambda p: p.stat().st_mtime)
    on_path = shutil.which(name)
    return Path(on_path) if on_path else None


@pytest.fixture(scope="session")
def cli():
    """Runs the `lanecast` command line (LANECAST_BIN, else the newest of
    target/{release,debug}/lanecast, else PATH) and returns its stdout."""
    exe = _binary("lanecast", "LANECAST_BIN")
    need(exe is not None, "no lanecast binary: build it with `cargo build --release` or set LANECAST_BIN")

    def run(*args: str, stdin: str | None = None) -> str:
        r = subprocess.run([str(exe), *args], input=stdin, capture_output=True, text=True, cwd=ROOT)
        assert r.returncode == 0, f"lanecast {' '.join(args)} failed: {r.stderr}"
        return r.stdout

    return run


@pytest.fixture(scope="session")
def case_study_bin():
    """The `lanecast-case-study` binary (LANECAST_CASE_STUDY_BIN, else target/)."""
    exe = _binary("lanecast-case-study", "LANECAST_CASE_STUDY_BIN")
    need(exe is not None, "no lanecast-case-study binary: build it with `cargo build -p lanecast-case-study`")
    return exe


def detector_records(seed: int = 7, minutes: int = 30) -> str:
    """Detector records (detector,lane,time_s,speed_mps) on the I-81 road's
    links 1-4, every lane, from a fixed LCG: deterministic everywhere."""
    k = seed
    lines = ["detector,lane,time_s,speed_mps"]
    lanes = {"1": 4, "2": 4, "3": 3, "4": 3}
    for link, n in lanes.items():
        for lane in range(n):
            t = 0.0
            while True:
                k = (k * 6364136223846793005 + 1442695040888963407) % 2**64
                t += 1.0 + 4.0 * ((k >> 40) / 2**24)
                if t >= minutes * 60:
                    break
                v = 24.0 + 2.0 * lane + ((k >> 20) & 0xFFF) / 4096.0
                lines.append(f"{link},{lane},{t:.3f},{v:.3f}")
    return "\n".join(lines) + "\n"


@pytest.fixture()
def records_file(tmp_path):
    p = tmp_path / "records.csv"
    p.write_text(detector_records())
    return p


@pytest.fixture()
def i81_road():
    return ROOT / "examples" / "i81.json"
