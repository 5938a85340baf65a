"""Exchange time per coupled step at 20k interface vertices between two dummies, through the
daemon (the figure preCICE 3.4.1 gives as 2.2 ms per serial-explicit step at 20k vertices on this
machine). The dummies (adapters/examples/dummy_cpp) do no work, so everything outside them is the
coupling: the daemon's compute (mIFEM on the plate: sampling, indicator, traction, force; plus its
message work: building STEPs, checking and scattering DATA) and the waiting (transport, the
participants' adapters, scheduling). Prints the split, the bytes moved per step, and as the
baseline measured on this machine in the same script: plain ZeroMQ ipc moving the same bytes
(bench_transport: its bulk bandwidth and round trip), i.e. what the waiting cannot go below
without shared memory.

With `--bulk zmq,shm` (the default) each round runs once with the bulk arrays in ZeroMQ frames
and once through the shared-memory segments (coupling.bulk, docs/protocol.md §7), alternately,
and prints the load average with every run and the bytes the daemon's socket and segments
carried per step. The best round's time is also split into what moves the data (messages +
waiting) and mIFEM's own work, which a preCICE step does not do.

    CELERIS_BUILD_DIR=build-x python benchmarks/coupler/exchange.py [--repeat N] [--bulk zmq,shm]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("CELERIS_BUILD_DIR", REPO / "build")).resolve()


def transport_baseline(mb: float, messages: int) -> tuple[float, float, float] | None:
    """(ms to move `mb` MB in `messages` messages by plain ZeroMQ ipc, GB/s, round trip us)."""
    exe = BUILD / "bin" / "bench_transport"
    if not exe.exists():
        return None
    out = subprocess.run([str(exe), "--quick"], capture_output=True, text=True, timeout=300).stdout
    rtt = re.search(r"round trip of a 64-byte message:\s*([\d.]+) us", out)
    bw = re.search(r"1440 KiB:.*?([\d.]+) GB/s", out)
    if not rtt or not bw:
        return None
    rtt_us, gbs = float(rtt.group(1)), float(bw.group(1))
    return messages * 0.5 * rtt_us * 1e-3 + mb / gbs, gbs, rtt_us


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--bulk", default="zmq,shm", help="coupling.bulk modes, run alternately")
    args = ap.parse_args()
    modes = [m for m in args.bulk.split(",") if m]
    scene = REPO / "benchmarks" / "coupler" / "exchange_scene.yaml"
    n_nodes = 101 * 101 * 2
    n_elem = 100 * 100
    # per coupled step (css): body DATA (x, v, a: 9/node; stress 6 + density 1 per element),
    # STEP to the body (traction 3/node), background DATA on the body's window, and the STEP to
    # the background on the cells and nodes the body's deposit reaches (the rest is zero)
    window_cells = 40 * 40 * 4  # the plate's window spans the whole small grid
    window_nodes = 41 * 41 * 5
    deposit_cells = 32 * 32 * 2  # the plate [0.1, 0.9]^2 x [0.04, 0.06] on cells of 0.025
    deposit_nodes = 33 * 33 * 3
    doubles = (9 * n_nodes + 7 * n_elem) + 3 * n_nodes + (7 * window_cells + 3 * window_nodes) \
        + (4 * deposit_nodes + deposit_cells)
    print(f"plate: {n_nodes} interface vertices, {n_elem} elements; grid window {window_cells} "
          f"cells; {doubles * 8 / 1e6:.2f} MB moved per coupled step "
          f"(body {(12 * n_nodes + 7 * n_elem) * 8 / 1e6:.2f} MB)")
    best: dict[str, tuple[float, float, float]] = {}
    for rep in range(args.repeat):
        for mode in modes:
            out = Path(tempfile.mkdtemp(prefix="celeris-exchange-"))
            cmd = [sys.executable, str(REPO / "tests" / "adapters" / "couple.py"), "--scene",
                   str(scene), "--euler", "cpp", "--lagrange", "cpp", "--u", "0,0,0", "--out",
                   str(out), "--set", f"coupling.bulk={mode}"]
            load = os.getloadavg()[0]
            r = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ))
            summary = json.loads((out / "log" / "coupler.summary.json").read_text())
            if summary.get("status") != "ok":
                print(r.stdout[-2000:])
                return 1
            t, steps = summary["timing"], summary["steps"]
            per = {k: 1e3 * t.get(k, 0.0) / steps
                   for k in ("coupler_s", "coupler_messages_s", "wait_s", "euler_s", "lagrange_s")}
            total = per["coupler_s"] + per["wait_s"]
            method = per["coupler_s"] - per["coupler_messages_s"]
            traffic = summary.get("traffic", {})
            moved = ""
            if traffic:
                sent, recv = traffic["sent"], traffic["received"]
                seg = (sent["segment_bytes"] + recv["segment_bytes"]) / steps / 1e6
                frm = (sent["frame_bytes"] + recv["frame_bytes"]) / steps / 1e6
                hdr = (sent.get("header_bytes", 0) + recv.get("header_bytes", 0)) / steps / 1e3
                moved = (f"; per step {seg + frm:.2f} MB of arrays ({seg:.2f} MB by segment, "
                         f"{frm:.3f} MB by frame), {hdr:.1f} kB of header frames")
            print(f"round {rep + 1} {mode} (load {load:.1f}): {steps} steps; per step: coupler "
                  f"compute {per['coupler_s']:.3f} ms (mIFEM {method:.3f} ms + messages "
                  f"{per['coupler_messages_s']:.3f} ms), waiting/communication "
                  f"{per['wait_s']:.3f} ms, exchange total {total:.3f} ms (dummies' own work "
                  f"{per['euler_s'] + per['lagrange_s']:.3f} ms){moved}", flush=True)
            if mode not in best or total < best[mode][0]:
                best[mode] = (total, per["coupler_s"], per["wait_s"], per["coupler_messages_s"])
    for mode, (total, comp, wait, msg) in best.items():
        print(f"best exchange time per step with {mode}: {total:.3f} ms = compute {comp:.3f} + "
              f"waiting {wait:.3f}; preCICE 3.4.1 serial-explicit at 20k vertices: 2.2 ms; ratio "
              f"{total / 2.2:.2f} (aim <= 0.5)")
        # the part of it that moves data (no mIFEM: a preCICE step computes no coupling
        # method of this kind), for a like-for-like look; the ratio above is the one aimed at
        print(f"  of it moving the data (messages {msg:.3f} + waiting {wait:.3f}): "
              f"{msg + wait:.3f} ms, ratio {(msg + wait) / 2.2:.2f}; mIFEM's own work "
              f"{comp - msg:.3f} ms")
    total, comp, wait, _ = min(best.values())
    base = transport_baseline(doubles * 8 / 1e6, 4)
    if base:
        ms, gbs, rtt = base
        print(f"baseline on this machine now: plain ZeroMQ ipc moves the step's "
              f"{doubles * 8 / 1e6:.2f} MB in 4 messages in {ms:.3f} ms ({gbs:.2f} GB/s, round "
              f"trip {rtt:.0f} us); waiting / baseline {wait / ms:.2f}, exchange / baseline "
              f"{total / ms:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
