"""The Euler side's DATA (docs/protocol.md §4.1): the solver writes the coupler's reply window
straight into the DATA's arrays, and a background whose stress is diagonal by construction
(directional viscosity, no strength) sends its 3 diagonal components per cell instead of 6,
the coupler expanding them with zero shear. Both give the coupled run of the earlier way --
the whole block copied each step, the adapter gathering the window, 6 components
(CELERIS_EULER_REPLY=gather) -- bit for bit in every dataset and attribute of euler.h5,
lagrange.h5 and coupler.h5 (the wall-clock series aside), with fewer bytes received by exactly
the three shear components of every cell of every Euler DATA."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import celeris
from celeris.launch import executable

from h5_files import assert_runs_bitwise_equal

h5py = pytest.importorskip("h5py")

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(
    not all(executable(n).exists() for n in ("coupler", "euler", "lagrange")),
    reason="the coupled executables are not built")


def run(tmp_path: Path, monkeypatch, how: str) -> tuple[Path, dict]:
    scene = celeris.Scene.load(REPO / "configs" / "shock_tube_impedance.yaml").with_overrides(
        {"scene.end_time": 1.0e-6, "output.every": 5e-7, "euler.viscosity.type": "directional"})
    out = tmp_path / how
    with monkeypatch.context() as m:
        if how == "gather":
            m.setenv("CELERIS_EULER_REPLY", "gather")
        else:
            m.delenv("CELERIS_EULER_REPLY", raising=False)
        r = celeris.run(scene, out)
    assert r.exit_code == 0, r.summary.get("reason")
    return out, json.loads((out / "log" / "coupler.summary.json").read_text())


def test_the_in_place_diagonal_reply_gives_the_gathered_full_reply_bitwise(tmp_path, monkeypatch):
    new_dir, new = run(tmp_path, monkeypatch, "inplace")
    old_dir, old = run(tmp_path, monkeypatch, "gather")
    assert new["steps"] == old["steps"] > 50
    log = (new_dir / "log" / "euler.log").read_text()
    assert "filled (in place)" in log
    assert "filled (gather" in (old_dir / "log" / "euler.log").read_text()
    got = {k: s["traffic"]["received"]["frame_bytes"] + s["traffic"]["received"]["segment_bytes"]
           for k, s in (("new", new), ("old", old))}
    saved = got["old"] - got["new"]
    # 3 float64 per cell of every Euler DATA: the window (whole y-z sections of the grid,
    # 10 x 10 cells, across at least the body's 100 columns) each step, the whole grid of
    # 400 x 10 x 10 cells on the totals steps
    per_step = saved / new["steps"]
    print(f"{new['steps']} steps; received {got['old'] / 1e6:.2f} MB (6 components) -> "
          f"{got['new'] / 1e6:.2f} MB (diagonal): {per_step / 1e3:.1f} kB a step less")
    assert saved > 0 and saved % 24 == 0
    assert 100 * 100 <= per_step / 24 <= 400 * 100, per_step / 24
    assert saved < 0.5 * got["old"]
    compared = assert_runs_bitwise_equal(new_dir, old_dir)
    print(f"{compared} datasets and attributes bitwise equal")
    assert compared > 50
