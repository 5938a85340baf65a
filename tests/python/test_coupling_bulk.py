"""coupling.bulk (docs/protocol.md §7): the bulk arrays of every STEP and DATA through shared
memory give the same coupled run, bit for bit, as through ZeroMQ frames — every dataset and
attribute of euler.h5, lagrange.h5 and coupler.h5 (the wall-clock series aside) — and they do
travel through the segments (the daemon's traffic counts), nothing through frames but MESH."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import celeris
from celeris.launch import executable

pytest.importorskip("h5py")
from h5_files import assert_runs_bitwise_equal  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(
    not all(executable(n).exists() for n in ("coupler", "euler", "lagrange")),
    reason="the coupled executables are not built")


def run(tmp_path: Path, bulk: str) -> tuple[Path, dict]:
    scene = celeris.Scene.load(REPO / "configs" / "shock_tube_impedance.yaml").with_overrides(
        {"scene.end_time": 1.0e-6, "output.every": 5e-7, "coupling.bulk": bulk})
    out = tmp_path / bulk
    r = celeris.run(scene, out)
    assert r.exit_code == 0, r.summary.get("reason")
    return out, json.loads((out / "log" / "coupler.summary.json").read_text())


def test_shared_memory_gives_the_frame_path_results_bitwise(tmp_path):
    shm_dir, shm = run(tmp_path, "shm")
    zmq_dir, zmq = run(tmp_path, "zmq")
    ts, tz = shm["traffic"], zmq["traffic"]
    moved = {k: t["sent"]["frame_bytes"] + t["sent"]["segment_bytes"]
             + t["received"]["frame_bytes"] + t["received"]["segment_bytes"]
             for k, t in (("shm", ts), ("zmq", tz))}
    seg = ts["sent"]["segment_bytes"] + ts["received"]["segment_bytes"]
    print(f"{shm['steps']} steps; array bytes moved: {moved['shm'] / 1e6:.2f} MB with shm "
          f"({seg / 1e6:.2f} MB through the segments), {moved['zmq'] / 1e6:.2f} MB with zmq")
    assert shm["steps"] == zmq["steps"] > 50
    assert moved["shm"] == moved["zmq"]  # the same arrays either way
    assert tz["sent"]["segment_bytes"] == tz["received"]["segment_bytes"] == 0
    assert ts["sent"]["frame_bytes"] == 0  # every STEP array in the segments
    assert seg > 0.99 * moved["shm"]  # the rest: the body's MESH
    compared = assert_runs_bitwise_equal(shm_dir, zmq_dir)
    print(f"{compared} datasets and attributes bitwise equal")
    assert compared > 50
