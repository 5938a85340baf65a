"""Coupled stability (issue 7; docs/stability.md): fast cases of benchmarks/stability/sweep.py.

Independent references: beta = Z_E dt / (rho_L h) in closed form from the scene (dt from the
CFL conditions), the impedance-matched slab's transmitted velocity dp / (2 rho0 c0) (linear
acoustics), conservation of energy in a closed box (the coupled system has no source), and the
radiation damping of a kicked slab (a stable exchange lets the waves carry its energy away).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import celeris
from celeris.launch import executable

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "benchmarks" / "stability"))
import stability  # noqa: E402
import sweep  # noqa: E402

h5py = pytest.importorskip("h5py")
pytestmark = pytest.mark.skipif(
    not all(executable(n).exists() for n in ("coupler", "euler", "lagrange")),
    reason="the coupled executables are not built")

C0 = 1414.2
RATIO = 0.2  # rho_L / rho_E of the kicked slab
END = 12e-6  # s (the sweep's kick family runs 8 us)


def run(tmp_path, base: str, overrides: dict, tag: str):
    scene = celeris.Scene.load(REPO / "configs" / f"{base}.yaml").with_overrides(overrides)
    out = tmp_path / tag
    r = celeris.run(scene, out)
    return r, out


def test_matched_slab_is_stable_within_its_energy_bound(tmp_path):
    r, out = run(tmp_path, "stability_slab", {"coupling.scheme": "css"}, "matched")
    o = stability.judge(out, "matched", "density", "css", "none", 1.0, 0.0)
    cs = json.loads((out / "log" / "coupler.summary.json").read_text())
    # beta in closed form: dt = dt_safety * min(cfl dx / c0, 0.9 dx / c_L) = 0.25 dx / c0
    dt0 = 0.5 * min(0.5 * 1e-4 / C0, 0.9 * 1e-4 / C0)
    beta_exact = 1000 * C0 * dt0 / (1000 * 1e-4)
    sl = h5py.File(out / "lagrange.h5", "r")
    snaps = sl["snapshots"]
    last = snaps[sorted(snaps.keys())[-1]]
    x0 = sl["mesh"]["nodes"][:, 0]
    body = (x0 > 0.0085) & (x0 < 0.0095)  # behind the transmitted front at t = 6 us
    u = float(last["velocity"][:, 0][body].mean())
    u_exact = 1.0e8 / (2 * 1000 * C0)
    print(f"beta {o.beta_start:.6f} (closed form {beta_exact:.6f}), per step {o.beta_run:.4f}; "
          f"energy error {o.energy_error:.3e} of the mechanical energy {o.w_ref:.3e} J; sawtooth "
          f"{o.sawtooth:.2e}; interface energy error {o.interface_energy_error:+.2e}; body "
          f"velocity {u:.3f} m/s (linear acoustics {u_exact:.3f})")
    assert r.exit_code == 0 and o.status == "ok"
    assert abs(cs["coupling"]["beta"] - beta_exact) <= 1e-9 * beta_exact
    assert o.stable, o.criterion
    assert o.energy_error <= 0.05
    assert abs(u / u_exact - 1) <= 0.02


@pytest.fixture(scope="module")
def kicked(tmp_path_factory):
    """The kicked slab at rho_L / rho_E = 0.2 (beta 0.81 per step) with the relaxed interface
    (coupling.interface_velocity: relax, DESIGN §3 as written; the default is pin, which is stable
    here: the last test), past plain css's onset (0.49,
    rho 0.355), below added-mass's (1.96, rho 0.086 at e18bd65: docs/stability.md), run for 12 us:
    at 452a241 plain css is stopped by the daemon's energy guard at 8.4 us (0.54 of the
    mechanical energy created, limit 0.5), added mass runs to the end with the kick's energy
    decaying to 0.27. (At rho 0.3 plain css grows the kick 20-fold but does not reach the guard
    in 8 us; at 0.15 added mass is within 6 % of its own onset.)"""
    out = {}
    for stab in ("none", "added-mass"):
        ov = sweep.kick_overrides(RATIO)
        ov.pop("coupling.guard_energy_growth")  # the default guard is on
        ov["scene.end_time"] = END
        ov.update({"coupling.scheme": "css", "coupling.stabilization": stab,
                   "coupling.interface_velocity": "relax"})
        out[stab] = run(tmp_path_factory.mktemp("kick"), "stability_slab", ov, stab)
    return out


def test_plain_css_past_the_onset_is_stopped_by_a_guard(kicked):
    r, out = kicked["none"]
    reason = r.summary.get("reason", "")
    print(f"css, kicked slab at rho ratio {RATIO}: status {r.summary['status']}: {reason}")
    assert r.summary["status"] == "failed"
    assert "nan" not in reason.lower()
    assert "energy guard" in reason or "negative" in reason or "inverted" in reason
    assert "step" in reason and "t = " in reason and ") m" in reason  # where and when


def test_added_mass_runs_the_same_case_to_the_end_within_its_bound(kicked):
    r, out = kicked["added-mass"]
    growth = sweep.kick_growth(out)
    o = stability.judge(out, "kick", "kick", "css", "added-mass", RATIO, 0.0)
    print(f"css+added-mass, kicked slab at rho ratio {RATIO}: status {o.status}, "
          f"beta {o.beta_run:.3f}"
          f" per step, body kinetic energy end / 10 % = {growth:.3e} (< 1: radiated away), energy "
          f"error {o.energy_error:.3e}")
    assert r.exit_code == 0 and o.status == "ok"
    assert growth < 1.0
    # the energy created, net of the real-material split's mass error (3e-9 J of accounting
    # against the kick's 4e-9 J): 0.147 of the kick over 12 us, a smooth drift (the unstable
    # plain css reaches 0.5 in 1.2 us); with pin 0.114 at a 1 m/s kick and 0.044 at 4 m/s
    # (docs/stability.md, "Guards")
    assert o.energy_error <= 0.2


LIGHT = 0.075  # rho_L / rho_E: beta 2.25 per step, past added-mass's onset (1.96, rho 0.086)


@pytest.fixture(scope="module")
def light(tmp_path_factory):
    """The kicked slab at rho_L / rho_E = 0.075 with added mass and the relaxed interface, 8 us
    (the sweep's kick case;
    added mass's onset at e18bd65: 0.084-0.089, docs/stability.md)."""
    ov = sweep.kick_overrides(LIGHT)
    ov.update({"coupling.scheme": "css", "coupling.stabilization": "added-mass",
               "coupling.interface_velocity": "relax"})
    return run(tmp_path_factory.mktemp("light"), "stability_slab", ov, "cancel")


def test_light_body_past_the_added_mass_onset_fails_inside_the_artificial_domain(light):
    r, out = light
    reason = r.summary.get("reason", "")
    print(f"css+added-mass, kicked slab at rho ratio {LIGHT}: status {r.summary['status']}: "
          f"{reason}")
    # the second mechanism: a covered cell of the body (x in [8, 12] mm: cells 80-119) loses
    # its internal energy, and the guard says which, where and when
    assert r.summary["status"] == "failed"
    assert "negative internal energy" in reason
    cell = int(reason.split("cell (")[1].split(",")[0])
    assert 81 <= cell <= 118
    assert "step" in reason and "t = " in reason and ") m" in reason


def test_pinned_interface_runs_plain_css_stable_past_its_relaxed_onset(tmp_path):
    """coupling.interface_velocity: pin (strong velocity continuity at the body's surface, the
    default) on the kicked slab at rho_L / rho_E = 0.2 (beta 0.85 per step), 12 us with the
    default energy guard on: plain css, unstable there with the relaxed interface (kick energy
    x350, stopped by the energy guard: the tests above), radiates the kick away and is not
    stopped (docs/stability.md, "Strong interface velocity"). The energy the exchange creates,
    counted net of the real-material split's mass error (3e-9 J of accounting against the kick's
    4e-9 J), stays within 0.15 of the kick (measured 0.114)."""
    ov = sweep.kick_overrides(RATIO)
    ov.pop("coupling.guard_energy_growth")  # the default guard is on
    ov["scene.end_time"] = END
    ov.update({"coupling.scheme": "css"})
    r, out = run(tmp_path, "stability_slab", ov, "pin")
    resolved = (out / "scene.yaml").read_text()
    growth = sweep.kick_growth(out)
    o = stability.judge(out, "kick", "kick", "css", "none", RATIO, 0.0)
    print(f"css, pin, kicked slab at rho ratio {RATIO}: status {o.status} {o.reason}, beta "
          f"{o.beta_run:.3f} per step, body kinetic energy end / 10 % = {growth:.3e}, energy "
          f"created {o.energy_error:.3f} of the kick")
    assert "interface_velocity: pin" in resolved
    assert r.exit_code == 0 and o.status == "ok"
    assert o.beta_run > 0.8
    assert growth < 0.5
    assert o.energy_error <= 0.15


@pytest.mark.parametrize("ratio, scheme, warned", [(0.2, "css", True), (0.2, "css-offset", False),
                                                   (1.0, "css", False)])
def test_daemon_warns_past_the_measured_onset_of_its_interface_and_scheme(tmp_path, ratio, scheme,
                                                                          warned):
    """The start-up beta (0.25 rho_E / rho_L here, in closed form) against the measured per-step
    onsets of the default pinned interface (docs/stability.md: css 0.69, the shocked slab's last
    stable 0.56 / first unstable 0.84; css-offset 1.19): the shocked slab at rho_L / rho_E = 0.2
    (beta 1.25, 0.84 per step) is past css's and not past css-offset's; at 1 neither."""
    ov = {"lagrange.materials.slab.density": 1000.0 * ratio,
          "lagrange.materials.slab.youngs_modulus": sweep.WATER_E_PER_RHO * 1000.0 * ratio,
          "coupling.scheme": scheme, "scene.end_time": 2e-7}
    r, out = run(tmp_path, "stability_slab", ov, f"{scheme}_{ratio:g}")
    line = next(l for l in (out / "log" / "coupler.log").read_text().splitlines()
                if "stability number beta" in l)
    print(line)
    assert r.exit_code == 0
    assert f"beta = Z_E dt / m = {0.25 / ratio:.3g}" in line
    assert ("WARN" in line and "past the measured onset" in line) == warned
