"""The body's kinematics early (docs/protocol.md §4.4): with celeris-lagrange sending each step's
positions, velocities and accelerations after its node pass, and the coupler sampling, depositing
and pinning on them while the body's element pass runs, the seed scene's coupled run is the same,
bit for bit, as when the body offers nothing early (CELERIS_EARLY=off: every dataset and
attribute of euler.h5, lagrange.h5 and coupler.h5 but the wall-clock series); every early step
brings one more message per lagrange rank, and every pin made early is the one used. Under
css-offset with one lagrange rank (the body copied whole) and under css with two (its ranks'
parts placed by their maps), and with a slab that erodes (a new surface every few steps: the
early pin, made for the body before the MESH, is made again)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from celeris.launch import executable

from h5_files import assert_runs_bitwise_equal
from seed_runs import ERODING, run_seed_with_and_without

h5py = pytest.importorskip("h5py")

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(
    not all(executable(n).exists() for n in ("coupler", "euler", "lagrange")),
    reason="the coupled executables are not built")


@pytest.mark.parametrize("overrides, ranks", [
    ({}, 1),
    ({"coupling.scheme": "css", "lagrange.ranks": 2}, 2),
    (ERODING, 1),
], ids=["css-offset-1-rank", "css-2-ranks", "eroding"])
def test_early_kinematics_change_no_bit(tmp_path, monkeypatch, overrides, ranks):
    (on_dir, on), (off_dir, off) = run_seed_with_and_without(tmp_path, monkeypatch, overrides,
                                                             "CELERIS_EARLY")
    e_on, e_off = (s["timing"]["coupler_phases_ms_per_step"]["early"] for s in (on, off))
    print(f"{on['steps']} steps: early {e_on}")
    assert on["steps"] == off["steps"] > 50
    # every step but those with totals (the first, the output times') and the last asks early
    assert 0.9 * on["steps"] <= e_on["steps"] < on["steps"]
    assert e_off["steps"] == e_off["method_runs"] == 0
    # the early pins (made while the body computed) are the ones the force used, but for the
    # steps whose body a new surface rebuilt
    surfaces = (on_dir / "log" / "coupler.log").read_text().count("sent a new surface")
    assert surfaces == (off_dir / "log" / "coupler.log").read_text().count("sent a new surface")
    assert e_on["pin_used"] + e_on["pin_redone"] == e_on["method_runs"] >= 1
    if overrides is ERODING:
        assert surfaces >= 3 and 1 <= e_on["pin_redone"] <= surfaces
    else:
        assert surfaces == 0 and e_on["pin_redone"] == 0
    # one early DATA per lagrange rank and early step, nothing else more
    assert (on["traffic"]["received"]["messages"] - off["traffic"]["received"]["messages"]
            == ranks * e_on["steps"])
    assert on["traffic"]["sent"]["messages"] == off["traffic"]["sent"]["messages"]
    assert assert_runs_bitwise_equal(on_dir, off_dir) > 50


def test_a_method_without_use_for_them_does_not_ask(tmp_path):
    # the solver dummies' scene (mIFEM without pin): the C body offers its kinematics early, the
    # coupler does not ask for them (a message per step for nothing) unless told to
    # (CELERIS_EARLY=always, couple.py --ask-early), and then they come
    steps = {}
    for ask in (False, True):
        out = tmp_path / ("ask" if ask else "plain")
        cmd = [sys.executable, str(REPO / "tests" / "adapters" / "couple.py"), "--euler", "cpp",
               "--lagrange", "c", "--out", str(out)] + (["--ask-early"] if ask else [])
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
        s = json.loads((out / "log" / "coupler.summary.json").read_text())
        steps[ask] = (s["steps"], s["timing"]["coupler_phases_ms_per_step"]["early"]["steps"])
        said = "has no use for them here" in (out / "log" / "coupler.log").read_text()
        assert said != ask
    assert steps[False][1] == 0
    assert 0.8 * steps[True][0] <= steps[True][1] < steps[True][0]
