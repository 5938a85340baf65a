"""Coupled runs through celeris-coupler on the smooth acoustic pulse through an elastic slab
(configs/acoustic_pulse_slab.yaml, benchmarks/coupler/pulse.py; issue 5): time convergence of
css and css-offset at a fixed grid, subcycling of a stiff body, and a body on two
celeris-lagrange ranks.

Independent references: the exact layered-acoustics solution (celeris.reference.acoustics: the
pulse transmitted 1.5x into the Z_L = 3 Z_E slab, ringing inside it), the two CFL limits (the
number of body substeps), and the one-rank run (two ranks). docs/coupling.md, "Time
convergence", "Subcycling", "Ranks" has the measurements behind the bounds. Every test prints
what it measured.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import celeris
from celeris.launch import executable

h5py = pytest.importorskip("h5py")

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "benchmarks" / "coupler"))
import pulse  # noqa: E402
import time_convergence as tc  # noqa: E402

pytestmark = pytest.mark.skipif(
    not all(executable(n).exists() for n in ("coupler", "euler", "lagrange")),
    reason="the coupled executables are not built")

SHORT = {"scene.end_time": 12e-6, "output.every": 12e-6}  # the pulse half through the slab
PIN = {**SHORT, "coupling.interface_velocity": "pin"}  # strong velocity continuity
SAFETY = (0.8, 0.4, 0.2)


@pytest.fixture(scope="module")
def pulse_runs(tmp_path_factory):
    """Both schemes at dt_safety 0.8, 0.4, 0.2 (170, 340, 680 coupled steps), with
    coupling.interface_velocity: pin."""
    root = tmp_path_factory.mktemp("pulse")
    return {s: {dt: tc.run(s, dt, root, PIN) for dt in SAFETY} for s in ("css", "css-offset")}


def test_pulse_through_a_slab_matches_layered_acoustics(pulse_runs):
    for scheme in ("css", "css-offset"):
        r = pulse_runs[scheme][0.2]
        e = tc.errors(r, tc.exact_of(r))
        print(f"{scheme}, dt_safety 0.2, against the exact layered-acoustics solution "
              f"(transmission 1.5, reflection 0.5): velocity {e['u']:.2e}, pressure {e['p']:.2e}, "
              f"body displacement {e['d']:.2e} (RMS relative to the largest exact value)")
        assert e["u"] < 1.5e-2 and e["p"] < 5e-3 and e["d"] < 5e-3


def test_time_convergence_of_the_schemes(pulse_runs):
    """Halving dt at a fixed grid (coupling.interface_velocity: pin): the
    successive differences |r(dt) - r(dt/2)| (Richardson; no reference run needed) shrink 2x
    with css (first order), and css-offset's are several times smaller. With celeris-euler as
    the background css-offset's fluid differences also shrink about 2x: celeris-euler's own
    Lagrange + remap step is first order in time (without a body too) and is now the larger
    error; the coupling's own order shows with a second-order background (next test) and in the
    body's displacement. docs/coupling.md, "Time convergence"."""
    diff = {s: [tc.errors(pulse_runs[s][a], pulse_runs[s][b]) for a, b in zip(SAFETY, SAFETY[1:])]
            for s in pulse_runs}
    ratio = {s: {k: diff[s][0][k] / diff[s][1][k] for k in ("u", "p", "d")} for s in diff}
    for s in diff:
        print(f"{s}: |r(0.8) - r(0.4)| velocity {diff[s][0]['u']:.2e} pressure "
              f"{diff[s][0]['p']:.2e} displacement {diff[s][0]['d']:.2e}; |r(0.4) - r(0.2)| "
              f"velocity {diff[s][1]['u']:.2e} pressure {diff[s][1]['p']:.2e} displacement "
              f"{diff[s][1]['d']:.2e}; ratios velocity {ratio[s]['u']:.2f}, pressure "
              f"{ratio[s]['p']:.2f}, displacement {ratio[s]['d']:.2f}")
    for k in ("u", "p"):
        assert 1.7 < ratio["css"][k] < 2.3, ratio
        assert ratio["css-offset"][k] > 1.5, ratio
        for level in (0, 1):
            assert diff["css-offset"][level][k] < 0.5 * diff["css"][level][k], (level, k)
    # the body's displacement: css-offset second order (4.04), css first (2.06)
    assert ratio["css-offset"]["d"] >= 3.5 and 1.8 < ratio["css"]["d"] < 2.3, ratio


@pytest.fixture(scope="module")
def acoustic_runs(tmp_path_factory):
    """Both schemes at dt_safety 0.8, 0.4, 0.2 with the second-order linear-acoustics
    background (benchmarks/coupler/acoustic_grid.py) in celeris-euler's place, with pin."""
    root = tmp_path_factory.mktemp("pulse-acoustic")
    return {s: {dt: tc.run(s, dt, root, PIN, background="acoustic") for dt in SAFETY}
            for s in ("css", "css-offset")}


def test_coupling_is_first_order_with_css_and_second_with_css_offset(acoustic_runs):
    """With a second-order background the coupling's own order shows: halving dt reduces the
    successive differences 4x with css-offset and 2x with css (measured 3.9-4.0 and 2.0 down
    to dt_safety 0.05 at 20 us, docs/coupling.md). With coupling.interface_velocity: relax
    css-offset gave 2.0 here, then less than 1 below dt_safety 0.1."""
    diff = {s: [tc.errors(acoustic_runs[s][a], acoustic_runs[s][b])
                for a, b in zip(SAFETY, SAFETY[1:])] for s in acoustic_runs}
    ratio = {s: {k: diff[s][0][k] / diff[s][1][k] for k in ("u", "p")} for s in diff}
    for s in diff:
        e = tc.errors(acoustic_runs[s][0.2], tc.exact_of(acoustic_runs[s][0.2]))
        print(f"{s}, acoustic background: |r(0.8) - r(0.4)| velocity {diff[s][0]['u']:.2e}, "
              f"|r(0.4) - r(0.2)| {diff[s][1]['u']:.2e}; ratios velocity {ratio[s]['u']:.2f}, "
              f"pressure {ratio[s]['p']:.2f}; at dt_safety 0.2 against the exact solution "
              f"velocity {e['u']:.2e}, pressure {e['p']:.2e}, displacement {e['d']:.2e}")
    for k in ("u", "p"):
        assert ratio["css-offset"][k] >= 3.5, ratio
        assert 1.8 < ratio["css"][k] < 2.2, ratio


def test_linear_model_separates_the_scheme_from_the_interface_treatment():
    """The linear model of the coupled step (benchmarks/coupler/piston_convergence.py: the
    code's operators, a second-order background, faces on grid nodes): css-offset is second
    order once the background's face nodes take the body's velocity ("pinned"), first order
    (ratio < 2) as the code relaxes them; css is first order either way."""
    import piston_convergence as pc

    safety = (0.4, 0.2, 0.1)
    ratios = {}
    for pin in (False, True):
        for scheme in ("css", "css-offset"):
            d = pc.successive(scheme, safety, pin)
            ratios[scheme, pin] = d[0] / d[1]
            print(f"model, {scheme}, {'pinned faces' if pin else 'as the code'}: "
                  f"|r(0.4) - r(0.2)| {d[0]:.2e}, |r(0.2) - r(0.1)| {d[1]:.2e}, ratio "
                  f"{d[0] / d[1]:.2f}")
    assert 3.8 < ratios["css-offset", True] < 4.2
    assert 1.9 < ratios["css", True] < 2.1 and 1.9 < ratios["css", False] < 2.2
    assert ratios["css-offset", False] < 1.8


# --- subcycling: a stiff slab (c_L = 8.5 km/s, 6x the water's 1414 m/s) ---------------------
STIFF_YOUNG = 1.5e11  # Pa: c_L = sqrt(1.2 E / rho_L) = 8485 m/s, Z_L = 15 Z_E


@pytest.fixture(scope="module")
def stiff_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("stiff")
    scene = celeris.Scene.load(pulse.CONFIG).with_overrides(
        {**SHORT, "lagrange.materials.slab.youngs_modulus": STIFF_YOUNG, "coupling.dt_safety": 0.8})
    runs = {}
    for k in (0, 1):
        out = root / f"subcycles{k}"
        r = celeris.run(scene.with_overrides({"coupling.subcycles": k}), out)
        assert r.exit_code == 0, r.summary.get("reason")
        with h5py.File(out / "coupler.h5", "r") as f:
            series = {n: f["steps"][n][:] for n in ("dt", "substeps", "limiter")}
        lag = json.loads((out / "log" / "lagrange.summary.json").read_text())
        runs[k] = (tc.load(out), series, lag, scene)
    return runs


def test_subcycling_takes_the_predicted_body_substeps(stiff_runs):
    """coupling.subcycles: 0 gives k = ceil(dt_E / dt_L) body substeps per coupled step, from
    the two CFL limits: dt_E = cfl_E dx / c0 (euler.cfl 0.5), dt_L = time_step_scale h / c_L
    (0.9, h the element's edge); coupled step dt_safety min(dt_E, k dt_L)."""
    r, series, lag, scene = stiff_runs[0]
    dx = pulse.LENGTH / pulse.CELLS
    c_l = math.sqrt(1.2 * STIFF_YOUNG / pulse.RHO_L)
    dt_e = scene.get("euler.cfl", 0.5) * dx / pulse.C0
    dt_l = scene.get("lagrange.time_step_scale", 0.9) * dx / c_l
    k = math.ceil(dt_e / dt_l)
    dt = scene.get("coupling.dt_safety") * min(dt_e, k * dt_l)
    body = series["limiter"] != 2  # steps not shortened to land on the output time
    print(f"dt_E {dt_e:.4g} s, dt_L {dt_l:.4g} s: predicted {k} substeps and a coupled step of "
          f"{dt:.4g} s; measured substeps {np.unique(series['substeps'])}, coupled step "
          f"{np.median(series['dt'][body]):.4g} s, {len(series['dt'])} coupled steps, "
          f"{lag['steps']} body steps")
    assert k == 4
    assert np.all(series["substeps"] == k)
    assert lag["steps"] == k * len(series["dt"])
    assert np.median(series["dt"][body]) == pytest.approx(dt, rel=2e-3)  # c rises 0.05 % with p


def test_subcycled_stiff_slab_matches_layered_acoustics(stiff_runs):
    """The subcycled run (4 body substeps a coupled step, 170 coupled steps) against the exact
    solution and against the run that takes the body's step as the coupled step (566 steps)."""
    sub, one = stiff_runs[0][0], stiff_runs[1][0]
    ex = tc.exact_of(sub, young=STIFF_YOUNG)
    e_sub, e_one, e_diff = tc.errors(sub, ex), tc.errors(one, ex), tc.errors(sub, one)
    for name, e in (("subcycles 0 (4 substeps)", e_sub), ("subcycles 1", e_one),
                    ("subcycles 0 against 1", e_diff)):
        print(f"{name}: velocity {e['u']:.2e}, pressure {e['p']:.2e}, body displacement "
              f"{e['d']:.2e}")
    for k in ("u", "p"):
        assert e_sub[k] < 1e-2 and e_one[k] < 1e-2
        assert e_diff[k] < 0.3 * e_sub[k]
    assert e_sub["d"] < 2e-2 and e_diff["d"] < 5e-3


# --- the body on two celeris-lagrange ranks --------------------------------------------------
def test_two_lagrange_ranks_agree_with_one(pulse_runs, tmp_path):
    """lagrange.ranks: 2 (element partition, replicated nodes; rank 0 registers the nodes and
    the surface, the ranks sum the traction): the same run as on one rank, to round-off (the
    element force sums are reduced in rank order; measured bitwise identical)."""
    one = pulse_runs["css-offset"][0.8]
    two = tc.run("css-offset", 0.8, tmp_path, {**PIN, "lagrange.ranks": 2})
    summary = tmp_path / "euler-css-offset-0.8" / "log" / "lagrange.summary.json"
    lag = json.loads(summary.read_text())
    assert lag["ranks"] == 2
    d = {k: float(np.abs(two[k] - one[k]).max() / np.abs(one[k]).max()) for k in ("u", "p", "d")}
    print(f"2 lagrange ranks against 1: largest difference relative to the largest value: "
          f"velocity {d['u']:.1e}, pressure {d['p']:.1e}, body displacement {d['d']:.1e}; "
          f"{two['steps']} steps both" if two["steps"] == one["steps"] else "steps differ")
    assert two["steps"] == one["steps"]
    assert max(d.values()) < 1e-12
