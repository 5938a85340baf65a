"""Stability measurements of a coupled run (issue 7; docs/stability.md).

A run is judged from what the daemon records (coupler.h5, log/coupler.summary.json) and the
merged summary.json:

* ``guard``      -- the run was stopped by a guard (a solver's or the daemon's): status failed.
* ``energy``     -- the energy the coupled system created, max_t of E(t) - E(0) - inflow(t) (the daemon's
                    totals of both domains, real material only, net of the specific energy of
                    the real-material split's mass error) against the mechanical energy
                    the run put in motion, W_ref = max_t (kinetic energy of the background +
                    kinetic and strain energy of the body).
* ``sawtooth``   -- the step-to-step (Nyquist) oscillation of the wetted nodes' speed:
                    a_n = |s_{n+1} - 2 s_n + s_{n-1}| / 4, relative to the largest speed of the
                    run; a growing a_n is the signature of the added-mass instability.

The stated criterion (STABLE unless one of):
    guard stop;  max_t E_err > ENERGY_BOUND * W_ref;  max_n a_n > SAWTOOTH_BOUND * max_n s_n.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

ENERGY_BOUND = 0.10     # energy error past 10 % of the mechanical energy of the run
SAWTOOTH_BOUND = 0.10   # Nyquist oscillation of the interface speed past 10 % of its largest value


@dataclass
class Outcome:
    case: str
    family: str
    scheme: str
    stabilization: str
    parameter: float
    beta_start: float          # the daemon's prediction at start-up (summary coupling.beta)
    beta_run: float            # median over the steps of the coupled step's beta
    status: str
    stable: bool
    criterion: str             # which test failed ("" when stable)
    steps: int
    t_end: float
    energy_error: float        # max_t |E_err| / W_ref
    interface_energy_error: float  # (W_lagrange - W_euler) / max(|W_lagrange|, |W_euler|)
    sawtooth: float            # max_n a_n / max_n s_n
    growth_per_step: float     # fitted growth factor of the sawtooth envelope per step
    w_ref: float
    wall_s: float
    reason: str = ""
    extra: dict = field(default_factory=dict)

    def row(self) -> dict:
        d = asdict(self)
        d.pop("extra")
        return d


def _h5py():
    import h5py
    return h5py


def sawtooth_series(speed: np.ndarray) -> np.ndarray:
    """a_n = |s_{n+1} - 2 s_n + s_{n-1}| / 4 (exactly the amplitude of a pure sawtooth)."""
    if len(speed) < 3:
        return np.zeros(0)
    return np.abs(speed[2:] - 2 * speed[1:-1] + speed[:-2]) / 4


def growth_factor(a: np.ndarray, window: int = 20) -> float:
    """Growth factor per step of the envelope of a (max over windows), fitted over the windows
    after the envelope first exceeds 1e-6 of its maximum (the part of the run where something
    happens); 1 = neither growing nor decaying."""
    if len(a) < 3 * window or not np.any(a > 0):
        return float("nan")
    n = len(a) // window
    env = a[: n * window].reshape(n, window).max(axis=1)
    start = int(np.argmax(env > 1e-6 * env.max()))
    env = env[start:]
    if len(env) < 3:
        return float("nan")
    x = np.arange(len(env)) * window
    y = np.log(np.maximum(env, 1e-300))
    slope = np.polyfit(x, y, 1)[0]
    return float(math.exp(slope))


def judge(out: Path, case: str, family: str, scheme: str, stabilization: str, parameter: float,
          wall_s: float) -> Outcome:
    out = Path(out)
    summary = json.loads((out / "summary.json").read_text())
    cs_path = out / "log" / "coupler.summary.json"
    cs = json.loads(cs_path.read_text()) if cs_path.exists() else {}
    coupling = cs.get("coupling", {})
    status = summary.get("status", "failed")
    reason = summary.get("reason", "") if status != "ok" else ""
    beta_start = float(coupling.get("beta", float("nan")))
    energy_err = sawtooth = growth = beta_run = energy_loss = float("nan")
    w_ref = float("nan")
    iface = float("nan")
    steps, t_end = int(cs.get("steps", 0)), float(cs.get("t_end", 0.0))
    h5 = out / "coupler.h5"
    if h5.exists():
        with _h5py().File(h5, "r") as f:
            s = f["steps"]
            if "beta" in s and len(s["beta"]):
                beta_run = float(np.median(s["beta"][()]))
            if "wetted_speed_max" in s and len(s["wetted_speed_max"]) > 3:
                sp = s["wetted_speed_max"][()]
                a = sawtooth_series(sp)
                top = float(np.max(sp))
                sawtooth = float(a.max() / top) if top > 0 else 0.0
                growth = growth_factor(a)
            we = float(np.sum(s["interface_work_euler"][()])) if "interface_work_euler" in s else 0
            wl = float(np.sum(s["interface_work_lagrange"][()])) if "interface_work_lagrange" in s else 0
            scale = max(abs(we), abs(wl))
            iface = (wl - we) / scale if scale > 0 else 0.0
            t = f["totals"]
            if "energy" in t and len(t["energy"]) >= 2:
                e = t["energy"][()] - t["energy"][0] - t["inflow_energy"][()]
                # net of the energy the real-material split's mass error carries, as the
                # daemon records it and its energy guard subtracts it (Daemon::splitEnergy)
                if "split_energy" in t:
                    e = e - t["split_energy"][()]
                mech = t["body_energy"][()] + (t["background_kinetic"][()]
                                               if "background_kinetic" in t else 0.0)
                w_ref = float(np.max(mech))
                # energy created (an instability creates energy; a loss is dissipation)
                energy_err = float(max(np.max(e), 0.0) / w_ref) if w_ref > 0 else float("inf")
                energy_loss = float(max(-np.min(e), 0.0) / w_ref) if w_ref > 0 else float("nan")
    crit = []
    if status != "ok":
        crit.append("guard")
    if not (energy_err <= ENERGY_BOUND):
        crit.append("energy")
    if not (sawtooth <= SAWTOOTH_BOUND):
        crit.append("sawtooth")
    return Outcome(case=case, family=family, scheme=scheme, stabilization=stabilization,
                   parameter=parameter, beta_start=beta_start, beta_run=beta_run, status=status,
                   stable=not crit, criterion="+".join(crit), steps=steps, t_end=t_end,
                   energy_error=energy_err, interface_energy_error=iface, sawtooth=sawtooth,
                   growth_per_step=growth, w_ref=w_ref, wall_s=wall_s, reason=reason,
                   extra={"energy_loss": energy_loss})
