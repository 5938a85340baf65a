"""Guards of the coupled run (issue 7; docs/stability.md): non-finite data from a participant
stops the run cleanly, naming the participant, the array, the node and its position, the step
and the time; summary files say status failed with that reason.

The Lagrangian participant here is a small Python body (celeris._core.Participant) that sends a
NaN velocity at a chosen step, beside the real celeris-coupler and celeris-euler.
(The solvers' own guards have their tests: tests/lagrange/test_stability_guard.cpp for the
body's energy jump and non-finite values, tests/euler/test_solver.cpp (EulerGuard.*) for the
background's energy jump, non-finite values and cell guards; the daemon's energy guard is tested
on an unstable case in test_stability.py; the table is in docs/stability.md, "Guards".)
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

import celeris
from celeris.launch import executable

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(
    not all(executable(n).exists() for n in ("coupler", "euler")),
    reason="the coupled executables are not built")


def box_mesh(lo, hi, n):
    i, j, k = np.meshgrid(*(np.arange(m + 1) for m in n), indexing="ij")
    ids = (i + (n[0] + 1) * (j + (n[1] + 1) * k)).transpose(2, 1, 0).ravel()
    x = np.empty((ids.size, 3))
    for d, idx in enumerate((i, j, k)):
        x[:, d] = (lo[d] + (hi[d] - lo[d]) * idx / n[d]).transpose(2, 1, 0).ravel()
    x = x[np.argsort(ids)]

    def nid(a, b, c):
        return a + (n[0] + 1) * (b + (n[1] + 1) * c)

    hexes, faces = [], []
    local = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
    for kk in range(n[2]):
        for jj in range(n[1]):
            for ii in range(n[0]):
                e = [nid(ii, jj, kk), nid(ii + 1, jj, kk), nid(ii + 1, jj + 1, kk),
                     nid(ii, jj + 1, kk), nid(ii, jj, kk + 1), nid(ii + 1, jj, kk + 1),
                     nid(ii + 1, jj + 1, kk + 1), nid(ii, jj + 1, kk + 1)]
                hexes.append(e)
                on = [kk == 0, kk == n[2] - 1, jj == 0, ii == n[0] - 1, jj == n[1] - 1, ii == 0]
                faces += [[e[c] for c in local[f]] for f in range(6) if on[f]]
    return x, np.array(hexes, dtype=np.int64), np.array(faces, dtype=np.int64)


def start(out: Path, scene_file: Path, solver: str):
    """celeris-coupler and one real solver on the scene, their logs in out/log; (procs, logs,
    the endpoint the Python participant connects to)."""
    endpoint = f"ipc://{out / 'coupler.sock'}"
    common = ["--scene", str(scene_file), "--out", str(out), "--endpoint", endpoint]
    (out / "log").mkdir(exist_ok=True)
    logs = [open(out / "log" / f"{n}.log", "w") for n in ("coupler", solver)]
    procs = [subprocess.Popen([str(executable(n))] + common, stdout=f, stderr=subprocess.STDOUT)
             for n, f in zip(("coupler", solver), logs)]
    return procs, logs, endpoint


def finish(procs, logs, out: Path):
    """Both processes' exit codes and the coupler's summary once they have stopped."""
    codes = [pr.wait(timeout=30) for pr in procs]
    for f in logs:
        f.close()
    return codes, json.loads((out / "log" / "coupler.summary.json").read_text())


def test_non_finite_body_data_stops_the_run_naming_node_position_step_time(tmp_path):
    from celeris import _core  # type: ignore[attr-defined]

    scene = celeris.Scene.load(REPO / "configs" / "stability_slab.yaml").with_overrides(
        {"scene.end_time": 1e-6, "lagrange.mesh.cells": [4, 1, 1],
         "lagrange.mesh.upper": [0.0084, 5e-5, 5e-5]})
    out = tmp_path / "nan"
    out.mkdir()
    scene_file = scene.save(out / "scene.yaml")
    procs, logs, endpoint = start(out, scene_file, "euler")
    x0, hexes, faces = box_mesh([0.008, -5e-5, -5e-5], [0.0084, 5e-5, 5e-5], [4, 1, 1])
    nn, ne = len(x0), len(hexes)
    x, v, a = x0.copy(), np.zeros((nn, 3)), np.zeros((nn, 3))
    stress, rho, mass = np.zeros((ne, 6)), np.full(ne, 1000.0), np.full(nn, 1000.0 * 1e-12)
    p = _core.Participant("lagrange", str(scene_file), 0, 1, endpoint)
    p.set_mesh(np.arange(nn, dtype=np.int64), np.ones(nn, dtype=np.uint8), hexes,
               np.arange(ne, dtype=np.int64))
    p.set_surface(faces, 1)
    p.set_stable_time_step(6e-8)
    for name, arr in (("node_position", x), ("node_velocity", v), ("node_acceleration", a),
                      ("element_stress", stress), ("element_density", rho), ("node_mass", mass)):
        p.write_data(name, arr)
    bad_node, bad_step, error = 3, 5, ""
    try:
        p.initialize()
        while p.ongoing:
            if p.step == bad_step:
                v[bad_node, 0] = np.nan  # in place: the adapter sends v at advance()
            p.advance(p.time_step)
        p.finalize()
    except _core.CommError as exc:
        error = str(exc)
    codes, summary = finish(procs, logs, out)
    reason = summary.get("reason", "")
    print(f"coupler exit {codes[0]}, euler exit {codes[1]}; reason: {reason}; participant: {error}")
    assert codes[0] == 1 and summary["status"] == "failed"
    assert "non-finite node_velocity" in reason
    assert f"node {bad_node}" in reason
    pos = x0[bad_node]
    assert f"({pos[0]:.6g}, {pos[1]:.6g}, {pos[2]:.6g}) m" in reason
    assert f"step {bad_step}" in reason and "t = " in reason
    assert codes[1] != 0  # euler was told to stop


@pytest.mark.parametrize("bad_cell", [95, 79], ids=["inside-the-body", "at-its-surface"])
def test_non_finite_background_data_stops_the_run_naming_cell_position_step_time(tmp_path,
                                                                                  bad_cell):
    # the daemon's finiteness test of a background DATA (while the body runs its next step,
    # then the first bad value looked for): a small Python background beside the real coupler
    # and celeris-lagrange sends a NaN stress component of one cell inside the body's window:
    # inside the body (no kernel reads it before the test) or at the body's face x = 8 mm (the
    # traction reads it first: its non-finite output has the data tested at once)
    from celeris import _core  # type: ignore[attr-defined]

    scene = celeris.Scene.load(REPO / "configs" / "stability_slab.yaml").with_overrides(
        {"scene.end_time": 1e-6, "coupling.threads": 2})
    out = tmp_path / "nan_e"
    out.mkdir()
    scene_file = scene.save(out / "scene.yaml")
    procs, logs, endpoint = start(out, scene_file, "lagrange")
    n = [200, 1, 1]
    cells, nodes = 200, 201 * 2 * 2
    stress = np.zeros((cells, 6))
    stress[:, :3] = -1e5
    density, energy = np.full(cells, 1000.0), np.full(cells, 1e5)
    velocity, mass = np.zeros((nodes, 3)), np.full(nodes, 1000.0 * 1e-12)
    force, dmass, fraction = np.zeros(3 * nodes), np.zeros(nodes), np.zeros(cells)
    p = _core.Participant("euler", str(scene_file), 0, 1, endpoint)
    p.set_grid([0, 0, 0], n)
    p.set_stable_time_step(5e-9)
    for name, arr in (("cell_stress", stress), ("cell_density", density),
                      ("node_velocity", velocity), ("cell_energy", energy), ("node_mass", mass)):
        p.write_data(name, arr)
    bad_step, error = 4, ""  # cell 95 spans x = 9.5-9.6 mm (inside the body), 79 7.9-8.0
    try:
        p.initialize()
        while p.ongoing:
            p.read_data("node_force", force)
            p.read_data("node_mass_increment", dmass)
            p.read_data("cell_artificial_fraction", fraction)
            if p.step == bad_step:
                stress[bad_cell, 1] = np.nan
                p.write_data("cell_stress", stress)
            p.advance(p.time_step)
        p.finalize()
    except _core.CommError as exc:
        error = str(exc)
    codes, summary = finish(procs, logs, out)
    reason = summary.get("reason", "")
    print(f"coupler exit {codes[0]}, lagrange exit {codes[1]}; reason: {reason}; participant: {error}")
    assert codes[0] == 1 and summary["status"] == "failed"
    assert "non-finite cell_stress[1]" in reason
    assert f"cell ({bad_cell}, 0, 0)" in reason
    assert f"({(bad_cell + 0.5) * 1e-4:.6g}, 0, 0) m" in reason
    assert "step " in reason and "t = " in reason
    assert codes[1] != 0  # lagrange was told to stop
