"""The linear model of one coupled step (benchmarks/stability/piston_model.py) against the
measured onsets of the kick family (docs/stability.md, "Linear model with a pinned interface").

Independent references: the measured brackets are data from real coupled runs, committed as CSV
(docs/img/stability_onset.csv, docs/img/stability_pin_onset.csv: the sweep's bisections;
docs/img/stability_onset_energy_bound.csv: the bisection with the energy bound). The model is an
eigenvalue problem (or a time-domain kick) of the code's discrete operators; it never sees those
numbers. "Within 20 %" is checked as: the model is stable at 0.8 times the measured onset and
unstable at 1.2 times it (two spectral radii or two kicks per case, no bisection: seconds).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "benchmarks" / "stability"))
from piston_model import Model, kick_peak  # noqa: E402

C = 0.165  # running Courant number of the kick family (beta_run rho_L / rho_E = 0.169)
VISC = {"q_euler": 0.2, "q_body": 0.06}  # the solvers' linear coefficients, linearised


def rows(name: str) -> list[dict]:
    with open(REPO / "docs" / "img" / name, newline="") as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def radius(beta: float, **kw) -> float:
    return Model(beta, courant_e=C, courant_l=C, **VISC, **kw).spectral_radius()


def assert_onset_within(onset: float, frac: float = 0.2, **kw) -> None:
    lo, hi = radius((1 - frac) * onset, **kw), radius((1 + frac) * onset, **kw)
    assert lo <= 1 + 1e-9, f"model unstable at {1 - frac:.1f} x the measured {onset:.3f}: {lo}"
    assert hi > 1 + 1e-9, f"model stable at {1 + frac:.1f} x the measured {onset:.3f}: {hi}"


def test_pinned_css_offset_onset_within_20_percent_of_the_sweeps_bisection():
    (m,) = [r for r in rows("stability_pin_onset.csv") if r["scheme"] == "css-offset"]
    onset = float(m["beta_onset"])  # 1.46
    assert_onset_within(onset, scheme="css-offset", interface_velocity="pin", offset_shift=1.0)


def energy_bound_onset(interface_velocity: str, scheme: str) -> float:
    (m,) = [r for r in rows("stability_onset_energy_bound.csv")
            if r["interface_velocity"] == interface_velocity and r["scheme"] == scheme
            and r["kick_m_s"] == "1" and not r["override"]]
    return float(m["beta_onset"])


CODED = {"css": {"scheme": "css"}, "css-offset": {"scheme": "css-offset", "offset_shift": 1.0}}


@pytest.mark.parametrize("iv", ["relax", "pin"])
@pytest.mark.parametrize("scheme", ["css", "css-offset"])
def test_kick_with_the_coded_viscosities_onset_within_20_percent(iv, scheme):
    """The sweep's kick in the model with the viscosities as coded (compression only, quadratic
    terms, floor, limiter), judged by the same energy bound as the measured bisection."""
    onset = energy_bound_onset(iv, scheme)  # relax 0.467 / 0.418, pin 3.80 / 1.41
    kw = {**CODED[scheme], "interface_velocity": iv, "viscosity": "coded",
          "courant_e": C, "courant_l": C, **VISC}
    assert kick_peak(0.8 * onset, **kw) <= 1.0
    assert kick_peak(1.2 * onset, **kw) > 1.0


def test_compression_only_viscosity_puts_css_offset_below_css_as_the_runs_do():
    """Measured: css-offset's onset below css's (0.418 < 0.467); the model with the linearised
    viscosity has it the other way (0.73 / 1.04 > 0.57), the switch restores the measured order."""
    assert energy_bound_onset("relax", "css-offset") < energy_bound_onset("relax", "css")
    kw = {"viscosity": "switch", "courant_e": C, "courant_l": C, **VISC}
    beta = 0.55  # between the model's onsets with the switch (css-offset 0.51, css 0.60)
    assert kick_peak(beta, **CODED["css"], **kw) <= 1.0
    assert kick_peak(beta, **CODED["css-offset"], **kw) > 1.0
    # the linearised viscosity (both signs): the other order, css unstable where css-offset is not
    assert radius(0.65, **CODED["css-offset"]) <= 1 + 1e-9 < radius(0.65, scheme="css")


def test_pinned_added_mass_has_no_onset_where_the_runs_have_none():
    (m,) = [r for r in rows("stability_onset_energy_bound.csv")
            if r["interface_velocity"] == "pin" and r["scheme"] == "css+added-mass"]
    beta = float(m["beta_stable"])  # 169: the lightest stable run, rho_L / rho_E = 0.001
    assert radius(beta, scheme="css", stabilization="added-mass",
                  interface_velocity="pin") <= 1 + 1e-9


def test_relaxed_css_onset_within_20_percent_and_pin_moves_it_the_measured_way():
    (m,) = [r for r in rows("stability_onset.csv") if r["scheme"] == "css"]
    onset = float(m["beta_onset"])  # 0.49 (the energy bound's 0.467 is 22 % below the model)
    assert_onset_within(onset, scheme="css")
    # the same beta, pinned: stable in the model as in the runs (pinned css runs to 3.8)
    assert radius(1.2 * onset, scheme="css", interface_velocity="pin") <= 1 + 1e-9


def test_default_is_the_relaxed_interface():
    """The pin option leaves the default (relax) map as it was: pin_face_weight is inert there."""
    import numpy as np
    relax = Model(0.5, courant_e=C, courant_l=C, **VISC).matrix()
    again = Model(0.5, courant_e=C, courant_l=C, **VISC, interface_velocity="relax",
                  pin_face_weight=0.0).matrix()
    pinned = Model(0.5, courant_e=C, courant_l=C, **VISC, interface_velocity="pin").matrix()
    assert np.array_equal(relax, again)
    assert not np.allclose(relax, pinned)
