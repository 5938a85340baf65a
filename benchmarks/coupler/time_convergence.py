"""Time convergence of the coupling schemes at a fixed grid: css (first order in the coupling) and
css-offset (second order), on the smooth acoustic pulse through an impedance-mismatched slab
(configs/acoustic_pulse_slab.yaml, benchmarks/coupler/pulse.py).

Every run uses the same grid and mesh; only coupling.dt_safety changes (halved from run to run).
Printed per scheme: the successive differences |r(s) - r(s/2)| (Richardson: for an error
C dt^p they shrink by 2^p, no reference needed), the error against a run of the same scheme with
a much smaller step on the same grid, and the error against the exact layered-acoustics solution
(temporal + spatial). Quantities at t_end: the background's velocity and pressure over the grid
(cells the body does not cover) and the body's displacement (whole-step quantities of both
solvers; the body's output velocity is a half-step one). Errors are RMS relative to the field's
largest value; ratios of successive errors and the observed order log2(ratio). Measured
(docs/coupling.md, "Time convergence"): with coupling.interface_velocity: relax (the default)
css 2.0, css-offset 2.07 then 1.2, and below dt_safety 0.1 an error per step that does not
shrink with dt dominates (the fine-step "reference" is worse than a moderate step); with
--set coupling.interface_velocity=pin css 1.96-2.00 and css-offset 3.6-3.9 (acoustic background,
and the body's displacement with celeris-euler; the fluid's 1.98 with celeris-euler, whose own
step is first order in time) down to dt_safety 0.025. --background acoustic swaps celeris-euler for a second-order linear
acoustics participant (acoustic_grid.py); benchmarks/coupler/piston_convergence.py is the same
study on the linear model of the coupled step.

    CELERIS_BUILD_DIR=build-x .venv/bin/python benchmarks/coupler/time_convergence.py \
        [--safety 0.8 0.4 0.2 0.1] [--reference 0.0125] [--schemes css css-offset] \
        [--background euler|acoustic] [--set coupling.interface_velocity=pin]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import pulse  # noqa: E402

import celeris  # noqa: E402

h5py = __import__("h5py")

AMPLITUDE_ARG: list[str] = []  # passed on to acoustic_grid.py (--amplitude)


def last(f):
    keys = sorted(f["snapshots"].keys())
    return f["snapshots"][keys[-1]]


def launch_acoustic(scene, out: Path) -> None:
    """celeris-coupler + celeris-lagrange + the linear-acoustics background (acoustic_grid.py),
    started by hand as the launcher would (the launcher starts celeris-euler)."""
    from celeris.launch import executable

    out.mkdir(parents=True, exist_ok=True)
    (out / "log").mkdir(exist_ok=True)
    path = scene.save(out / "scene.yaml")
    ep = f"ipc://{out / 'coupler.sock'}"
    common = ["--scene", str(path), "--out", str(out), "--endpoint", ep]
    cmds = {"coupler": [str(executable("coupler"))] + common,
            "lagrange": [str(executable("lagrange"))] + common,
            "acoustic": [sys.executable, str(HERE / "acoustic_grid.py"), "--scene", str(path),
                         "--endpoint", ep, "--out", str(out)] + AMPLITUDE_ARG}
    logs = {k: open(out / "log" / f"{k}.log", "w") for k in cmds}
    try:
        procs = {k: subprocess.Popen(c, stdout=logs[k], stderr=subprocess.STDOUT)
                 for k, c in cmds.items()}
        codes = {k: p.wait(timeout=3600) for k, p in procs.items()}
    finally:
        for f in logs.values():
            f.close()
    if any(codes.values()):
        raise RuntimeError(f"acoustic background run in {out} failed: {codes}")


def run(scheme: str, safety: float, root: Path, extra: dict | None = None,
        background: str = "euler") -> dict:
    """Run the pulse scene and return its final fields (1-D profiles along x)."""
    scene = celeris.Scene.load(pulse.CONFIG)
    over = {"coupling.scheme": scheme, "coupling.dt_safety": safety}
    over.update(extra or {})
    scene = scene.with_overrides(over)
    out = root / f"{background}-{scheme}-{safety:g}"
    t0 = time.perf_counter()
    if background == "acoustic":
        launch_acoustic(scene, out)
    else:
        r = celeris.run(scene, out)
        if r.exit_code != 0:
            raise RuntimeError(f"{scheme} dt_safety {safety}: {r.summary.get('reason')}")
    wall = time.perf_counter() - t0
    r = load(out, background)
    r["wall"] = wall
    return r


def load(out: Path, background: str = "euler") -> dict:
    """The final fields of the run in `out` (1-D profiles along x) and its coupler summary."""
    summary = json.loads((out / "log" / "coupler.summary.json").read_text())
    with h5py.File(out / "lagrange.h5", "r") as fl:
        sl = last(fl)
        t = float(sl.attrs["time"])
        x0 = fl["mesh"]["nodes"][:, 0]
        d = sl["displacement"][:, 0]
        xs = np.unique(np.round(x0, 12))
        ds = np.array([d[np.isclose(x0, x, rtol=0, atol=1e-12)].mean() for x in xs])
    if background == "acoustic":
        g = np.load(out / "acoustic_grid.npz")
        xn, xc, ue, pe = g["xn"], g["xc"], g["u"], g["p"]
    else:
        with h5py.File(out / "euler.h5", "r") as fe:
            se = last(fe)
            ue = se["velocity"][..., 0].mean(axis=(0, 1))  # nodes along x
            pe = se["pressure"][...].mean(axis=(0, 1))  # cells along x
            lo, up, n = fe["mesh"].attrs["lower"], fe["mesh"].attrs["upper"], \
                fe["mesh"].attrs["cells"]
        xn = np.linspace(lo[0], up[0], n[0] + 1)
        xc = 0.5 * (xn[1:] + xn[:-1])
    work = summary["coupling"]
    return {"t": t, "xn": xn, "xc": xc, "u": ue, "p": pe, "X": xs, "d": ds,
            "steps": summary["steps"],
            "interface_energy_error": work["interface_work_euler_J"]
            - work["interface_work_lagrange_J"]}


def fluid_mask_nodes(xn):
    """Background nodes away from the body (the artificial region is the body's image)."""
    h = xn[1] - xn[0]
    return (xn < pulse.SLAB[0] - 1.5 * h) | (xn > pulse.SLAB[1] + 1.5 * h)


def fluid_mask_cells(xc):
    h = xc[1] - xc[0]
    return (xc < pulse.SLAB[0] - 1.5 * h) | (xc > pulse.SLAB[1] + 1.5 * h)


def rel(a, b, scale):
    return float(np.sqrt(np.mean((a - b) ** 2)) / scale)


def errors(r: dict, ref: dict) -> dict:
    mn, mc = fluid_mask_nodes(r["xn"]), fluid_mask_cells(r["xc"])
    return {
        "u": rel(r["u"][mn], ref["u"][mn], np.abs(ref["u"][mn]).max()),
        "p": rel(r["p"][mc], ref["p"][mc], np.abs(ref["p"][mc]).max()),
        "d": rel(r["d"], ref["d"], np.abs(ref["d"]).max()),
    }


def exact_of(r: dict, young: float = pulse.YOUNG) -> dict:
    """The exact solution on the run's points. Fluid: spatial positions (material positions
    from the exact displacement, negligible at this amplitude: 1e-5 of a cell); body: material."""
    t = r["t"]
    e_n = pulse.exact(r["xn"], t, young=young)
    e_c = pulse.exact(r["xc"], t, young=young)
    d = pulse.exact_displacement(r["X"], t, young=young)
    return {"u": e_n["velocity"], "p": e_c["pressure"], "d": d, "xn": r["xn"], "xc": r["xc"],
            "X": r["X"]}


def table(name: str, rows: list[tuple[float, dict]], keys=("u", "p", "d")) -> list[dict]:
    print(f"  {name}")
    print("    dt_safety " + "".join(f"   err_{k}   ratio  order" for k in keys))
    out = []
    prev = None
    for s, e in rows:
        line = f"    {s:9.4g} "
        entry = {"dt_safety": s}
        for k in keys:
            line += f" {e[k]:9.3e}"
            entry[f"err_{k}"] = e[k]
            if prev is not None and e[k] > 0:
                ratio = prev[k] / e[k]
                line += f" {ratio:6.2f} {math.log2(ratio):6.2f}"
                entry[f"ratio_{k}"] = ratio
            else:
                line += " " * 14
        print(line)
        out.append(entry)
        prev = e
    return out


def successive(runs: list[tuple[float, dict]]) -> list[tuple[float, dict]]:
    """|r(s) - r(s/2)| for successive runs (Richardson): for an error C dt^p these shrink by
    2^p whatever the exact value, and no reference run is needed."""
    return [(a, errors(ra, rb)) for (a, ra), (_, rb) in zip(runs, runs[1:])]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--safety", type=float, nargs="+", default=[0.8, 0.4, 0.2, 0.1])
    ap.add_argument("--reference", type=float, default=0.0125,
                    help="dt_safety of the fine-step run of the same grid")
    ap.add_argument("--schemes", nargs="+", default=["css", "css-offset"])
    ap.add_argument("--background", choices=["euler", "acoustic"], default="euler",
                    help="celeris-euler, or the second-order linear-acoustics participant "
                         "(acoustic_grid.py) that isolates the coupling's temporal error")
    ap.add_argument("--amplitude", type=float, default=pulse.AMPLITUDE,
                    help="pulse amplitude, Pa (acoustic background only: celeris-euler reads "
                         "the painted scene); the body's displacement, hence its partial "
                         "covering of the fluid cells next to its faces, scales with it")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scene override for every run, e.g. "
                         "coupling.interface_velocity=pin (repeatable)")
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--keep", type=Path, help="keep the runs in this directory")
    args = ap.parse_args()
    if args.amplitude != pulse.AMPLITUDE:
        if args.background != "acoustic":
            ap.error("--amplitude needs --background acoustic")
        pulse.AMPLITUDE = args.amplitude
        global AMPLITUDE_ARG
        AMPLITUDE_ARG = ["--amplitude", repr(args.amplitude)]
    extra = {}
    for kv in args.set:
        key, _, value = kv.partition("=")
        extra[key] = value
    root = args.keep or Path(tempfile.mkdtemp(prefix="celeris-timeconv-"))
    print(f"acoustic pulse through a slab (Z_L/Z_E = {pulse.Z_L / pulse.Z_E:.2f}), background "
          f"{args.background}, amplitude {pulse.AMPLITUDE:g} Pa, grid "
          f"{pulse.CELLS} cells, slab {pulse.SLAB_CELLS} elements, t_end = {pulse.END_TIME:g} s; "
          f"dt_safety {args.safety}, reference {args.reference}"
          + (f", overrides {extra}" if extra else ""))
    results = {}
    for scheme in args.schemes:
        ref = run(scheme, args.reference, root, extra, background=args.background)
        runs = [(s, run(scheme, s, root, extra, background=args.background))
                for s in args.safety]
        ex = exact_of(ref)
        print(f"\n{scheme}: reference run {ref['steps']} steps ({ref['wall']:.1f} s); runs "
              + ", ".join(f"{r['steps']} steps" for _, r in runs))
        e_ref = errors(ref, ex)
        print(f"  the reference run against the exact solution (the grid's spatial floor): "
              f"u {e_ref['u']:.3e}, p {e_ref['p']:.3e}, d {e_ref['d']:.3e}")
        succ = table("successive differences |r(s) - r(s/2)| (row s)", successive(runs))
        temporal = table("temporal error (against the fine-step run of the same grid)",
                         [(s, errors(r, ref)) for s, r in runs])
        total = table("total error (against the exact solution)",
                      [(s, errors(r, ex)) for s, r in runs])
        ie = [(s, {"ie": abs(r["interface_energy_error"])}) for s, r in runs]
        energy = table("interface energy error |W_E - W_L| (J)", ie, keys=("ie",))
        results[scheme] = {"successive": succ, "temporal": temporal, "total": total,
                           "interface_energy": energy, "reference_vs_exact": e_ref}
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
