"""Stability sweep of the coupled schemes (issue 7; docs/stability.md).

Every case is a small 1D-like coupled scene (N x 1 x 1 cells, a few hundred steps) run through
celeris.run; every case runs with each scheme: css, css-offset, and css with the added-mass
stabilisation (coupling.stabilization: added-mass). Families:

  density    a slab (c_L = c0) in shocked water, rho_L / rho_E from 1e-3 to 1e3
  plate      a plate one element thick in shocked water, thickness 4 dx .. dx/8 (subcycled)
  stiff      a tungsten-like body (c_L = 5 km/s) in shocked air, with and without subcycling
  pressure   an aluminium slab in air, pressure ratios 10 .. 1e5 across the initial jump
  vacuum     an aluminium slab at 200 m/s into a near-vacuum gas (1e-2 .. 1e-6 kg/m^3)
  kick       the onset family: a slab of density rho_L given 1 m/s in water at rest; the
             measured onset (bisection in rho_L / rho_E) is where the body's kinetic energy
             after 10 % of the run first exceeds the kick's (in a stable run the radiated waves
             carry it away; the whole closed system was given only the kick), with beta the
             median per-step beta of the first 5 % of the steps

    python benchmarks/stability/sweep.py [--family F ...] [--out DIR] [--bisect]
                                         [--set KEY=VALUE ...] [--schemes css,css+added-mass]

Writes DIR/stability.csv, DIR/stability_map.png and, with --bisect, DIR/onset.csv (DIR
defaults to out/stability/ of the repository, which git ignores; each run's directory is kept
under DIR, the bisection's under DIR/bisect). The measurement docs/stability.md reports is
committed as docs/img/stability.csv, docs/img/stability_map.png and docs/img/stability_onset.csv
(copy them there after a rerun). Run with CELERIS_BUILD_DIR set to your build directory. The
criteria are stated in benchmarks/stability/stability.py (judge) and docs/stability.md.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import stability  # noqa: E402

import celeris  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SCHEMES = [("css", "none"), ("css-offset", "none"), ("css", "added-mass")]
REUSE = False  # --reuse: judge the runs already in the output directory again
EXTRA: dict = {}  # --set KEY=VALUE: scene overrides applied to every run (e.g. a coupling option)
WATER_E_PER_RHO = 1.6666667e9 / 1000.0  # E / rho giving c_L = c0 = 1414.2 m/s at nu = 0.25


def scheme_label(scheme: str, stab: str) -> str:
    return scheme if stab == "none" else f"{scheme}+{stab}"


# --- the cases ---------------------------------------------------------------------------------
def density_cases():
    for r in (1e-3, 1e-2, 0.1, 0.2, 0.3, 0.5, 1.0, 10.0, 100.0, 1e3):
        yield f"density_{r:g}", "density", r, "stability_slab", {
            "lagrange.materials.slab.density": 1000.0 * r,
            "lagrange.materials.slab.youngs_modulus": WATER_E_PER_RHO * 1000.0 * r}


def plate_cases():
    dx = 1e-4
    for frac in (4.0, 2.0, 1.0, 0.5, 0.25, 0.125):
        t = frac * dx
        yield f"plate_{frac:g}dx", "plate", frac, "stability_slab", {
            "lagrange.mesh.lower": [0.008, -5e-5, -5e-5],
            "lagrange.mesh.upper": [0.008 + t, -5e-5 + 1e-4, 5e-5],
            "lagrange.mesh.cells": [1, 1, 1],
            "coupling.subcycles": 0}


def stiff_cases():
    # tungsten-like: rho 19300, c_L = sqrt(E (1-nu)/((1+nu)(1-2nu)) / rho) = 5.0 km/s at nu 0.28
    for k in (1, 0):
        yield f"stiff_subcycles{k}", "stiff", float(k), "stability_gas", {
            "lagrange.materials.slab.density": 19300.0,
            "lagrange.materials.slab.youngs_modulus": 3.76e11,
            "lagrange.materials.slab.poisson_ratio": 0.28,
            "coupling.subcycles": k}


def pressure_cases():
    for ratio in (10.0, 1e3, 1e5):
        p_hi = 1e5 * ratio
        rho_hi = 1.2 * ratio ** (1 / 1.4)  # isentropic compression of the ambient air
        c_hi = math.sqrt(1.4 * p_hi / rho_hi)
        yield f"pressure_{ratio:g}", "pressure", ratio, "stability_gas", {
            "euler.regions[0].pressure": p_hi, "euler.regions[0].density": rho_hi,
            "scene.end_time": 0.012 / c_hi * 4, "output.every": 0.012 / c_hi / 10}


def vacuum_cases():
    for rho in (1e-2, 1e-4, 1e-6):
        p = rho / 1.2 * 1e5  # same temperature as the ambient air
        yield f"vacuum_{rho:g}", "vacuum", rho, "stability_gas", {
            "euler.regions[0].density": rho, "euler.regions[0].pressure": p,
            "euler.regions[1].density": rho, "euler.regions[1].pressure": p,
            "lagrange.initial_velocity": [200.0, 0.0, 0.0],
            "scene.end_time": 8e-6, "output.every": 4e-7}


def kick_overrides(r: float) -> dict:
    return {"lagrange.materials.slab.density": 1000.0 * r,
            "lagrange.materials.slab.youngs_modulus": WATER_E_PER_RHO * 1000.0 * r,
            "euler.regions[0].density": 1000.0, "lagrange.initial_velocity": [1.0, 0.0, 0.0],
            "scene.end_time": 8e-6, "coupling.guard_energy_growth": 0.0}


def kick_cases():
    for r in (0.1, 0.2, 0.3, 0.5, 1.0):
        yield f"kick_{r:g}", "kick", r, "stability_slab", kick_overrides(r)


FAMILIES = {"density": density_cases, "plate": plate_cases, "stiff": stiff_cases,
            "pressure": pressure_cases, "vacuum": vacuum_cases, "kick": kick_cases}


# --- running and judging -----------------------------------------------------------------------
def kick_peak(out: Path) -> tuple[float, float]:
    """The kick family's energy bound (docs/stability.md, "Linear model with a pinned interface"):
    the body's largest kinetic energy after 10 % of the run over its initial one (> 1: the body
    holds more than the closed system was given, energy created: unstable), and the median
    per-step beta of the first 5 % of the steps (before a growing mode shrinks the step)."""
    import h5py
    with h5py.File(out / "coupler.h5", "r") as f:
        ke = f["steps"]["body_kinetic"][()]
        beta = f["steps"]["beta"][()] if "beta" in f["steps"] else np.array([])
    if len(ke) < 10 or not ke[0] > 0:
        return float("inf"), float("nan")
    peak = float(np.max(ke[len(ke) // 10:]) / ke[0])
    early = float(np.median(beta[:max(1, len(beta) // 20)])) if len(beta) else float("nan")
    return peak, early


def kick_growth(out: Path) -> float:
    """Body kinetic energy at the end over its value at 10 % of the run (< 1: the kick decays)."""
    import h5py
    with h5py.File(out / "coupler.h5", "r") as f:
        ke = f["steps"]["body_kinetic"][()]
    if len(ke) < 10:
        return float("inf")
    return float(ke[-1] / max(ke[len(ke) // 10], 1e-300))


def run_case(out_root: Path, case: str, family: str, param: float, base: str, ov: dict,
             scheme: str, stab: str) -> stability.Outcome:
    scene = celeris.Scene.load(REPO / "configs" / f"{base}.yaml").with_overrides(
        {**ov, **EXTRA, "coupling.scheme": scheme, "coupling.stabilization": stab})
    out = out_root / f"{case}_{scheme_label(scheme, stab)}"
    t0 = time.monotonic()
    if not (REUSE and (out / "summary.json").exists()):
        celeris.run(scene, out)
    wall = time.monotonic() - t0
    o = stability.judge(out, case, family, scheme, stab, param, wall)
    if family == "kick":
        has = (out / "coupler.h5").exists()
        o.extra["kick_growth"] = kick_growth(out) if has else float("inf")
        peak, early = kick_peak(out) if has else (float("inf"), float("nan"))
        o.extra["kick_peak"], o.extra["beta_early"] = peak, early
        if o.status == "ok":  # the kick's criterion: the body never holds more than the kick
            o.stable = peak <= 1.0
            o.criterion = "" if o.stable else "kick-energy"
    return o


def bisect_onset(out_root: Path, scheme: str, stab: str, lo: float = 0.05, hi: float = 2.0,
                 iters: int = 6) -> dict:
    """Bisection in rho_L / rho_E on the kick family: lo unstable, hi stable (geometric)."""
    rows = []

    def stable(r):
        o = run_case(out_root / "bisect", f"kick_{r:.4g}", "kick", r, "stability_slab",
                     kick_overrides(r), scheme, stab)
        rows.append(o)
        print(f"  bisect {scheme_label(scheme, stab)}: rho ratio {r:.4g} beta_run "
              f"{o.beta_run:.3f} -> {'stable' if o.stable else 'UNSTABLE'} "
              f"(peak {o.extra.get('kick_peak', float('nan')):.3g}, beta of the first 5 % "
              f"{o.extra.get('beta_early', float('nan')):.3f})", flush=True)
        return o.stable, o.extra.get("beta_early", o.beta_run)

    s_lo, b_lo = stable(lo)
    s_hi, b_hi = stable(hi)
    if s_lo or not s_hi:
        return {"scheme": scheme_label(scheme, stab), "bracket": "not bracketed",
                "beta_stable": b_hi if s_hi else float("nan"),
                "beta_unstable": b_lo if not s_lo else float("nan")}
    for _ in range(iters):
        mid = math.sqrt(lo * hi)
        s, b = stable(mid)
        if s:
            hi, b_hi = mid, b
        else:
            lo, b_lo = mid, b
    return {"scheme": scheme_label(scheme, stab), "rho_ratio_unstable": lo, "rho_ratio_stable": hi,
            "beta_unstable": b_lo, "beta_stable": b_hi, "beta_onset": math.sqrt(b_lo * b_hi)}


# --- the map ----------------------------------------------------------------------------------
def draw_map(rows: list[stability.Outcome], path: Path, onsets: list[dict] | None = None) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [scheme_label(s, t) for s, t in SCHEMES]
    families = [f for f in FAMILIES if any(r.family == f for r in rows)]
    fig, ax = plt.subplots(figsize=(13, 1.2 + 0.9 * len(families) * len(labels) / 3))
    markers = {"density": "o", "plate": "s", "stiff": "D", "pressure": "^", "vacuum": "v",
               "kick": "P"}
    ytick, ylab = [], []
    y = 0
    for fam in families:
        for lab in labels:
            sel = [r for r in rows if r.family == fam and scheme_label(r.scheme, r.stabilization) == lab]
            for r in sel:
                b = r.beta_run if np.isfinite(r.beta_run) and r.beta_run > 0 else r.beta_start
                if not (np.isfinite(b) and b > 0):
                    continue
                ax.scatter(b, y, marker=markers[fam], s=70,
                           c="tab:green" if r.stable else ("tab:red" if r.status != "ok" else "tab:orange"),
                           edgecolors="k", linewidths=0.5, zorder=3)
            for o in onsets or []:  # the bisected onset of this scheme, on the kick rows
                if fam == "kick" and o.get("scheme") == lab and np.isfinite(o.get("beta_onset", np.nan)):
                    ax.plot([o["beta_onset"]] * 2, [y - 0.4, y + 0.4], color="k", lw=2, zorder=4)
                    ax.annotate(f"bisected onset {o['beta_onset']:.2f} (black bar)", (0.12, y),
                                fontsize=7, ha="right", va="center")
            ytick.append(y)
            ylab.append(f"{fam}: {lab}")
            y += 1
        y += 0.5
    ax.set_xscale("log")
    ax.set_yticks(ytick, ylab, fontsize=8)
    ax.invert_yaxis()
    ax.axvline(2.0, color="0.4", ls="--", lw=1, label="DESIGN $\\beta$ = 2")
    ax.axvline(1.0, color="0.6", ls=":", lw=1, label="lumped piston, wetted-node mass: $\\beta$ = 1")
    from matplotlib.lines import Line2D
    handles = [Line2D([], [], ls="", marker="o", mfc=c, mec="k", label=l)
               for c, l in (("tab:green", "stable"), ("tab:orange", "unstable (energy / sawtooth / kick growth)"),
                            ("tab:red", "stopped by a guard"))]
    handles += ax.get_legend_handles_labels()[0]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_xlabel("added-mass number $\\beta = Z_E\\,\\Delta t / (\\rho_L h)$ (median over the coupled steps)")
    ax.set_title("Coupled stability map: outcome per case and scheme (celeris, 1D-like scenes)")
    ax.grid(True, axis="x", which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    global REUSE, SCHEMES
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", action="append", choices=list(FAMILIES))
    ap.add_argument("--out", default=str(REPO / "out" / "stability"))
    ap.add_argument("--bisect", action="store_true", help="measure the onset on the kick family")
    ap.add_argument("--bisect-lo", type=float, default=0.05,
                    help="lower (unstable) end of the bisection's density-ratio bracket")
    ap.add_argument("--reuse", action="store_true",
                    help="do not rerun cases whose output exists; judge them again")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override applied to every run's scene (a JSON value or a plain string), e.g. "
                         "coupling.artificial_stress=exclude")
    ap.add_argument("--schemes", help="comma-separated subset of " +
                    ",".join(scheme_label(s, t) for s, t in SCHEMES))
    a = ap.parse_args(argv)
    REUSE = a.reuse
    for kv in a.set:
        key, _, value = kv.partition("=")
        try:
            EXTRA[key] = json.loads(value)  # numbers, lists, true/false
        except json.JSONDecodeError:
            EXTRA[key] = value  # a plain string

    if a.schemes:
        wanted = a.schemes.split(",")
        SCHEMES = [st for st in SCHEMES if scheme_label(*st) in wanted]
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[stability.Outcome] = []
    t0 = time.monotonic()
    for fam in a.family or list(FAMILIES):
        for case, family, param, base, ov in FAMILIES[fam]():
            for scheme, stab in SCHEMES:
                o = run_case(out, case, family, param, base, ov, scheme, stab)
                rows.append(o)
                print(f"{case:22s} {scheme_label(scheme, stab):22s} beta {o.beta_start:9.3g} "
                      f"(run {o.beta_run:9.3g}) {'stable  ' if o.stable else 'UNSTABLE'} "
                      f"{o.criterion:18s} E_err {o.energy_error:9.3g} iface {o.interface_energy_error:9.3g} "
                      f"saw {o.sawtooth:8.3g} {o.reason[:90]}", flush=True)
    if rows:
        with open(out / "stability.csv", "w", newline="") as f:
            extra = ["energy_loss", "kick_growth", "kick_peak", "beta_early"]
            w = csv.DictWriter(f, fieldnames=list(rows[0].row().keys()) + extra)
            w.writeheader()
            for r in rows:
                w.writerow({**r.row(), **{k: r.extra.get(k, "") for k in extra}})
        draw_map(rows, out / "stability_map.png")
    if a.bisect:
        onsets = [bisect_onset(out, s, t, lo=a.bisect_lo) for s, t in SCHEMES]
        with open(out / "onset.csv", "w", newline="") as f:
            keys = sorted({k for o in onsets for k in o})
            w = csv.DictWriter(f, fieldnames=keys)
            w.writeheader()
            for o in onsets:
                w.writerow(o)
        print(json.dumps(onsets, indent=1))
        if rows:
            draw_map(rows, out / "stability_map.png", onsets)  # with the onsets marked
    print(f"{len(rows)} runs in {time.monotonic() - t0:.0f} s; output in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
