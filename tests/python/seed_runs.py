"""Short coupled runs of the seed scene (configs/shock_tube_impedance.yaml) with overrides, for
the tests that compare two ways of running it bit for bit (test_coupling_early,
test_coupling_step_ahead)."""

from __future__ import annotations

import json
from pathlib import Path

import celeris

REPO = Path(__file__).resolve().parents[2]

# the slab of the seed as a weak J2 solid that fails at 1 % plastic strain behind the shock
ERODING = {"scene.end_time": 4.0e-6, "output.every": 1.0e-6, "lagrange.materials": {"slab": {
    "model": "mie-gruneisen-j2", "density": 1000, "c0": 1414.2, "s": 0.0, "gamma0": 0.0, "b": 0.0,
    "shear_modulus": 0.6e9, "yield_stress": 1.0e6, "failure_strain": 0.01}}}


def run_seed(tmp_path: Path, name: str, overrides: dict) -> tuple[Path, dict]:
    """The seed to 1 us (two outputs) with `overrides`, in tmp_path / name: the run directory
    and the coupler's summary. Asserts that it succeeded."""
    scene = celeris.Scene.load(REPO / "configs" / "shock_tube_impedance.yaml").with_overrides(
        {"scene.end_time": 1.0e-6, "output.every": 5e-7, **overrides})
    out = tmp_path / name
    r = celeris.run(scene, out)
    assert r.exit_code == 0, r.summary.get("reason")
    return out, json.loads((out / "log" / "coupler.summary.json").read_text())


def run_seed_with_and_without(tmp_path: Path, monkeypatch, overrides: dict, var: str,
                              value: str = "off") -> tuple[tuple[Path, dict], tuple[Path, dict]]:
    """run_seed() as it is ("on") and with the environment variable `var` set to `value` in
    every process ("off"): both (run directory, coupler summary) pairs."""
    on = run_seed(tmp_path, "on", overrides)
    monkeypatch.setenv(var, value)
    return on, run_seed(tmp_path, "off", overrides)
