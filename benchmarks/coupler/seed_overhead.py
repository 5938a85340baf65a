"""The coupling's share of the seed scene's wall time (issue 5: coupler compute + waiting <= 10 %
of the loop), for one or more variants of the scene run alternately in the same script, so that
every variant sees the same machine. Prints per variant and round the daemon's split per coupled
step (euler, lagrange, coupler compute of which messages, waiting) and `timing.overhead_fraction`,
then the best round of each and its ratio to the first variant (the baseline of this script).

    python benchmarks/coupler/seed_overhead.py                       # pin (default) and relax
    python benchmarks/coupler/seed_overhead.py --variant pin= --variant relax=coupling.interface_velocity=relax
    python benchmarks/coupler/seed_overhead.py --rounds 3 --end 4e-6  # shorter runs

A variant is NAME=KEY=VALUE[,KEY=VALUE...] (scene overrides; empty for the scene as it is);
`--env NAME=VAR=VALUE` sets an environment variable for that variant's processes, e.g. another
build (`--env main=CELERIS_BUILD_DIR=/tmp/main-build --env main=LD_LIBRARY_PATH=/tmp/main-build/lib`)
or `CELERIS_CHANNEL=off` (no direct channel, docs/protocol.md §8) or `CELERIS_EARLY=off` (the body
sends no early kinematics, §4.4: `--variant off= --env off=CELERIS_EARLY=off`). Wall numbers depend on the
load: `uptime` is printed with every round.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCENE = REPO / "configs" / "shock_tube_impedance.yaml"


def load() -> str:
    try:
        return Path("/proc/loadavg").read_text().split()[0]
    except OSError:
        return "?"


def run(overrides: list[str], out: Path, env: dict[str, str] | None = None) -> dict:
    cmd = [sys.executable, "-m", "celeris", "run", str(SCENE), "--quiet", "--out", str(out)]
    for o in overrides:
        cmd += ["--set", o]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=1800,
                       env={**os.environ, **(env or {})})
    summary = json.loads((out / "summary.json").read_text())
    if p.returncode != 0 or summary.get("status") != "ok":
        raise SystemExit(f"run failed ({' '.join(overrides)}): {summary.get('reason', p.stderr[-400:])}")
    return summary


def parse_variant(text: str) -> tuple[str, list[str]]:
    name, _, rest = text.partition("=")
    return name, [kv for kv in rest.split(",") if kv]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", action="append", default=None,
                    help="NAME=KEY=VALUE[,KEY=VALUE...] (repeatable; the first is the baseline)")
    ap.add_argument("--env", action="append", default=[],
                    help="NAME=VAR=VALUE: an environment variable for variant NAME (repeatable)")
    ap.add_argument("--legs", action="store_true",
                    help="also print each rank's legs (timing.legs_median_us), us")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--end", type=float, default=None, help="scene.end_time override, s")
    a = ap.parse_args()
    variants = [parse_variant(v) for v in (a.variant or
                                           ["pin=", "relax=coupling.interface_velocity=relax"])]
    extra = [f"scene.end_time={a.end}"] if a.end else []
    envs: dict[str, dict[str, str]] = {}
    for e in a.env:
        name, _, kv = e.partition("=")
        var, _, value = kv.partition("=")
        envs.setdefault(name, {})[var] = value
    best: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="celeris-overhead-") as tmp:
        for rnd in range(a.rounds):
            for name, ov in variants:
                s = run(ov + extra, Path(tmp) / f"{name}_{rnd}", envs.get(name))
                t = s["timing"]["coupler"]
                n = max(int(s["steps"]), 1)
                row = {"steps": n, "overhead": t["overhead_fraction"],
                       "euler_ms": 1e3 * t["euler_s"] / n, "lagrange_ms": 1e3 * t["lagrange_s"] / n,
                       "coupler_ms": 1e3 * t["coupler_s"] / n,
                       "messages_ms": 1e3 * t["coupler_messages_s"] / n,
                       "wait_ms": 1e3 * t["wait_s"] / n}
                print(f"round {rnd + 1} {name:>12}: load {load()}, {n} steps, per step euler "
                      f"{row['euler_ms']:.2f} ms, lagrange {row['lagrange_ms']:.2f}, coupler "
                      f"{row['coupler_ms']:.2f} (messages {row['messages_ms']:.2f}), waiting "
                      f"{row['wait_ms']:.2f}: overhead {100 * row['overhead']:.1f} %", flush=True)
                early = t.get("coupler_phases_ms_per_step", {}).get("early", {})
                if early.get("steps"):
                    print(f"    early kinematics (docs/protocol.md §4.4): {early['steps']:.0f} steps, "
                          f"the coupler's work beside the body {early['overlapped_ms_per_step']:.2f} ms "
                          f"and after its DATA {early['after_ms_per_step']:.2f} ms per step; pins "
                          f"used {early['pin_used']:.0f}, redone {early['pin_redone']:.0f}", flush=True)
                if a.legs:
                    legs = json.loads((Path(tmp) / f"{name}_{rnd}" / "log" / "coupler.summary.json")
                                      .read_text())["timing"].get("legs_median_us", {})
                    print("    legs (deliver/accept/pack/return us): " + ", ".join(
                        f"{k} {v['deliver']:.0f}/{v['accept']:.0f}/{v['pack']:.0f}/{v['return']:.0f}"
                        for k, v in sorted(legs.items())), flush=True)
                cost = row["coupler_ms"] + row["wait_ms"]
                if name not in best or cost < best[name]["coupler_ms"] + best[name]["wait_ms"]:
                    best[name] = row
    base = variants[0][0]
    b0 = best[base]["coupler_ms"] + best[base]["wait_ms"]
    print("best round of each (least coupler + waiting per step):")
    for name, _ in variants:
        r = best[name]
        c = r["coupler_ms"] + r["wait_ms"]
        print(f"  {name:>12}: coupler + waiting {c:.2f} ms per step ({c / b0:.2f} x {base}), "
              f"euler {r['euler_ms']:.2f} ms, overhead {100 * r['overhead']:.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
