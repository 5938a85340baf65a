"""coupling.bulk A/B: the 20k-vertex exchange (exchange_scene.yaml, two C++ dummies, 200 steps)
and the seed scene (configs/shock_tube_impedance.yaml) with the bulk arrays in ZeroMQ frames
(zmq) and through the shared-memory segments (shm), alternately in each round, with the load
average before every run. Per run: the daemon's timing per step (coupler compute, waiting,
overhead fraction), the array and header bytes its socket and segments carried per step, and
the CPU time of all processes of the run (user and system, from getrusage of the children: the
kernel's socket copies are system time), their minor page faults and context switches.

    python benchmarks/coupler/bulk_ab.py [--rounds 3] [--seed-end 1.2e-5] [--skip-seed]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def measured(cmd: list[str], summary_path: Path) -> tuple[dict, dict]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if not summary_path.exists():
        sys.exit(f"no summary: {r.stdout[-1500:]} {r.stderr[-1500:]}")
    summary = json.loads(summary_path.read_text())
    if summary.get("status") != "ok":
        sys.exit(f"run failed: {summary.get('reason')}")
    use = {"user": after.ru_utime - before.ru_utime, "sys": after.ru_stime - before.ru_stime,
           "minflt": after.ru_minflt - before.ru_minflt,
           "csw": (after.ru_nvcsw - before.ru_nvcsw) + (after.ru_nivcsw - before.ru_nivcsw)}
    return summary, use


def line(kind: str, mode: str, load: float, s: dict, use: dict) -> str:
    n, t = s["steps"], s["timing"]
    ms = {k: 1e3 * t.get(k, 0.0) / n for k in ("coupler_s", "coupler_messages_s", "wait_s",
                                               "euler_s", "lagrange_s")}
    tr = s.get("traffic", {})
    sent, recv = tr.get("sent", {}), tr.get("received", {})
    seg = (sent.get("segment_bytes", 0) + recv.get("segment_bytes", 0)) / n / 1e6
    frm = (sent.get("frame_bytes", 0) + recv.get("frame_bytes", 0)) / n / 1e6
    hdr = (sent.get("header_bytes", 0) + recv.get("header_bytes", 0)) / n / 1e3
    return (f"{kind:8s} {mode} load {load:4.1f}: {n} steps; per step coupler {ms['coupler_s']:.3f} "
            f"ms (messages {ms['coupler_messages_s']:.3f}) + waiting {ms['wait_s']:.3f} ms = "
            f"{ms['coupler_s'] + ms['wait_s']:.3f} ms; euler {ms['euler_s']:.3f} ms; overhead "
            f"{100 * t['overhead_fraction']:.1f} %; arrays {seg + frm:.2f} MB ({seg:.2f} by "
            f"segment, {frm:.3f} by frame), headers {hdr:.1f} kB; CPU of all processes per "
            f"step: user {1e3 * use['user'] / n:.2f} ms, sys {1e3 * use['sys'] / n:.2f} ms; "
            f"minor faults {use['minflt'] / n:.0f}, context switches {use['csw'] / n:.0f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--modes", default="zmq,shm")
    ap.add_argument("--seed-end", type=float, default=None, help="scene.end_time of the seed")
    ap.add_argument("--skip-seed", action="store_true")
    ap.add_argument("--skip-exchange", action="store_true")
    args = ap.parse_args()
    py = sys.executable
    best: dict[tuple[str, str], float] = {}
    for rnd in range(args.rounds):
        print(f"--- round {rnd + 1}", flush=True)
        for mode in args.modes.split(","):
            if not args.skip_exchange:
                out = Path(tempfile.mkdtemp(prefix="celeris-bulk-x-"))
                load = os.getloadavg()[0]
                s, use = measured([py, str(REPO / "tests/adapters/couple.py"), "--scene",
                                   str(REPO / "benchmarks/coupler/exchange_scene.yaml"), "--euler",
                                   "cpp", "--lagrange", "cpp", "--u", "0,0,0", "--out", str(out),
                                   "--set", f"coupling.bulk={mode}"],
                                  out / "log" / "coupler.summary.json")
                print(line("exchange", mode, load, s, use), flush=True)
                v = 1e3 * (s["timing"]["coupler_s"] + s["timing"]["wait_s"]) / s["steps"]
                best[("exchange", mode)] = min(best.get(("exchange", mode), 1e9), v)
            if not args.skip_seed:
                out = Path(tempfile.mkdtemp(prefix="celeris-bulk-s-"))
                cmd = [py, "-m", "celeris", "run", str(REPO / "configs/shock_tube_impedance.yaml"),
                       "--quiet", "--out", str(out), "--set", f"coupling.bulk={mode}"]
                if args.seed_end:
                    cmd += ["--set", f"scene.end_time={args.seed_end}"]
                load = os.getloadavg()[0]
                s, use = measured(cmd, out / "log" / "coupler.summary.json")
                print(line("seed", mode, load, s, use), flush=True)
                best[("seed", mode)] = min(best.get(("seed", mode), 1e9),
                                           100 * s["timing"]["overhead_fraction"])
    for (kind, mode), v in sorted(best.items()):
        unit = "ms per step (coupler + waiting)" if kind == "exchange" else "% overhead"
        print(f"best {kind} {mode}: {v:.3f} {unit}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
