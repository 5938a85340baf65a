"""Run celeris-coupler with two solver dummies (C, C++ or Python), optionally injecting a fault,
and check how the run ends. Used by the ctest entries of tests/adapters and tests/coupler.

    couple.py --euler cpp --lagrange py                        # a pairing: must end ok
    couple.py --euler c --lagrange cpp --kill lagrange@1.5     # must end non-zero within 5 s,
                                                               # the coupler naming who and when
    couple.py --euler cpp --lagrange cpp --intrude 0.5         # strangers rejected, run goes on

Exit 0 when the run ended as expected; every process is killed on the way out.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("CELERIS_BUILD_DIR", REPO / "build")).resolve()
sys.path.insert(0, str(REPO / "python"))


def dummy_command(lang: str, role: str, geometry: list[str], sleep: float) -> list[str]:
    if lang == "cpp":
        cmd = [str(BUILD / "bin" / "dummy_cpp"), role]
    elif lang == "c":
        cmd = [str(BUILD / "bin" / "dummy_c"), role]
    elif lang == "py":
        cmd = [sys.executable, str(REPO / "adapters" / "examples" / "dummy.py"), role]
    else:
        raise SystemExit(f"unknown dummy language {lang!r} (cpp, c, py)")
    return cmd + geometry + ["--sleep", str(sleep)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=str(REPO / "tests" / "adapters" / "dummy_scene.yaml"))
    ap.add_argument("--euler", default="cpp")
    ap.add_argument("--lagrange", default="cpp")
    ap.add_argument("--set", action="append", default=[], help="scene override key=value")
    ap.add_argument("--u", default="5,2,1", help="the uniform velocity of both dummies, m/s")
    ap.add_argument("--sleep", type=float, default=0.0, help="s each dummy sleeps per step")
    ap.add_argument("--kill", help="NAME@SECONDS: kill -9 that process (coupler, euler, lagrange)")
    ap.add_argument("--hang", help="NAME@SECONDS: SIGSTOP that process (it hangs)")
    ap.add_argument("--intrude", type=float, help="SECONDS: a stranger sends bad frames then")
    ap.add_argument("--mismatch", help="key=value: start the lagrange dummy with this override "
                                       "(another scene); the coupler must refuse it")
    ap.add_argument("--ask-early", action="store_true",
                    help="CELERIS_EARLY=always: the coupler asks a body that offers them for its "
                         "kinematics early even when its method has no use for them "
                         "(docs/protocol.md §4.4), so that the adapters' early path runs")
    ap.add_argument("--rogue", choices=["unasked", "missing", "twice"],
                    help="the lagrange rank is tests/coupler/rogue_lagrange.cpp breaking the "
                         "early-kinematics rules that way; the coupler must refuse it")
    ap.add_argument("--within", type=float, default=5.0,
                    help="s the run may take to end after the fault")
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--out", help="run directory (default: a temporary one)")
    ap.add_argument("--wrap", action="append", default=[],
                    help="NAME=COMMAND: run that process (coupler, euler, lagrange) under a "
                         "profiler, e.g. coupler='valgrind --tool=callgrind'")
    args = ap.parse_args()

    from celeris.scene import Scene

    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="celeris-couple-"))
    (out / "log").mkdir(parents=True, exist_ok=True)
    scene = Scene.load(args.scene, args.set)
    scene.save(out / "scene.yaml")
    scene_file = str(out / "scene.yaml")
    g, m = scene.get("euler.grid"), scene.get("lagrange.mesh")
    geometry = ["--scene", scene_file,
                "--grid", ",".join(str(v) for v in g["lower"] + g["upper"] + g["cells"]),
                "--body", ",".join(str(v) for v in m["lower"] + m["upper"] + m["cells"]),
                "--p", str(scene.get("euler.regions[0].pressure")),
                "--rho-e", str(scene.get("euler.regions[0].density")),
                "--rho-l", str(next(iter(scene.get("lagrange.materials").values()))["density"]),
                "--u", args.u, "--dt", "1e-3"]
    endpoint = f"ipc://{out / 'coupler.sock'}"
    if scene.get("coupling.transport") == "tcp":  # as the launcher does (a free loopback port)
        import socket
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            endpoint = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    cmds = {
        "coupler": [str(BUILD / "bin" / "celeris-coupler"), "--scene", scene_file, "--out",
                    str(out), "--endpoint", endpoint],
        "euler": dummy_command(args.euler, "euler", geometry, args.sleep) + ["--endpoint", endpoint],
        "lagrange": dummy_command(args.lagrange, "lagrange", geometry, args.sleep)
        + ["--endpoint", endpoint],
    }
    for w in args.wrap:
        name, _, wrapper = w.partition("=")
        cmds[name] = wrapper.split() + cmds[name]
    if args.rogue:
        cmds["lagrange"] = ([str(BUILD / "bin" / "coupler_rogue_lagrange"), args.rogue] + geometry
                            + ["--endpoint", endpoint])
    if args.mismatch:
        other = out / "other_scene.yaml"
        Scene.load(args.scene, args.set + [args.mismatch]).save(other)
        cmds["lagrange"][cmds["lagrange"].index(scene_file)] = str(other)
    env = dict(os.environ, PYTHONPATH=str(REPO / "python"), CELERIS_BUILD_DIR=str(BUILD))
    if args.ask_early or args.rogue:
        env["CELERIS_EARLY"] = "always"
    procs: dict[str, subprocess.Popen] = {}
    logs = {}
    t0 = time.monotonic()
    fault_at = None
    fault = None
    if args.kill:
        name, at = args.kill.split("@")
        fault = ("kill", name, float(at))
    elif args.hang:
        name, at = args.hang.split("@")
        fault = ("hang", name, float(at))
    intruded = None
    try:
        for name, cmd in cmds.items():
            logs[name] = open(out / "log" / f"{name}.log", "w")
            procs[name] = subprocess.Popen(cmd, stdout=logs[name], stderr=subprocess.STDOUT,
                                           env=env, start_new_session=True)
        codes: dict[str, int] = {}
        hung = fault[1] if fault and fault[0] == "hang" else None
        while len(codes) < len(procs) - (1 if hung and fault_at is not None else 0):
            now = time.monotonic() - t0
            for name, p in procs.items():
                if name not in codes and p.poll() is not None:
                    codes[name] = p.returncode
            if fault and fault_at is None and now >= fault[2]:
                sig = signal.SIGKILL if fault[0] == "kill" else signal.SIGSTOP
                os.killpg(procs[fault[1]].pid, sig)
                fault_at = now
                print(f"couple.py: {fault[0]} {fault[1]} at {now:.2f} s")
            if args.intrude is not None and intruded is None and now >= args.intrude:
                intruded = subprocess.run([str(BUILD / "bin" / "coupler_intruder"), endpoint, "5"],
                                          capture_output=True, text=True)
                print(intruded.stdout.strip())
            if now > args.timeout:
                print(f"couple.py: the run did not end within {args.timeout} s")
                break
            time.sleep(0.02)
        end = time.monotonic() - t0
    finally:
        for name, p in procs.items():
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait()
        for f in logs.values():
            f.close()

    for name in procs:
        text = (out / "log" / f"{name}.log").read_text()
        lines = [ln for ln in text.splitlines() if not ln.startswith("@progress")]
        print(f"--- {name} (exit {procs[name].returncode}) ---")
        print("\n".join(lines[-8:]))
    summary_path = out / "log" / "coupler.summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    ok = True

    def check(cond: bool, what: str) -> None:
        nonlocal ok
        print(("PASS " if cond else "FAIL ") + what)
        ok = ok and cond

    if args.mismatch:
        reason = summary.get("reason", "")
        check(codes.get("coupler") == 1, f"the coupler exited 1 ({codes.get('coupler')})")
        check(codes.get("lagrange", 0) != 0, "the refused participant exited non-zero")
        check(codes.get("euler", 0) != 0, "the other participant was stopped")
        check("scene hash" in reason and "lagrange rank 0" in reason,
              f"the reason names the refused rank and the scene mismatch: {reason!r}")
        lag = (out / "log" / "lagrange.log").read_text()
        check("refused" in lag and "same scene" in lag, "the participant was told why")
    elif args.rogue:
        reason = summary.get("reason", "")
        said = {"unasked": "which was not asked for", "twice": "a second time",
                "missing": "without the early kinematics it was asked for"}[args.rogue]
        check(codes.get("coupler") == 1, f"the coupler exited 1 ({codes.get('coupler')})")
        check(codes.get("lagrange") == 0, "the rogue rank was answered with ERROR")
        check(codes.get("euler", 0) != 0, "the other participant was stopped")
        check(summary.get("status") == "failed" and "lagrange rank 0" in reason and said in reason
              and "step" in reason, f"the reason names the rank and the fault: {reason!r}")
    elif fault is None:
        check(all(c == 0 for c in codes.values()) and len(codes) == 3,
              f"every process exited 0: {codes}")
        check(summary.get("status") == "ok", f"coupler summary status ok ({summary.get('status')})")
        if intruded is not None:
            check(intruded.returncode == 0, "the stranger's garbage, wrong-version, DATA and "
                                            "unnegotiated-segment frames were each answered with "
                                            "ERROR")
            rej = summary.get("coupling", {}).get("rejected_messages", 0)
            check(rej >= 4, f"the coupler counted {rej} rejected messages, and the run went on")
    else:
        kind, victim, _ = fault
        took = end - (fault_at if fault_at is not None else end)
        print(f"couple.py: the run ended {took:.2f} s after the fault")
        check(fault_at is not None, "the fault was injected")
        if kind == "kill":
            check(len(codes) == 3, "every process ended by itself")
        else:
            check(len(codes) == 2, "every process but the hung one ended by itself")
        check(took <= args.within, f"ended within {args.within} s of the fault ({took:.2f} s)")
        survivors = [n for n in procs if n != victim]
        check(all(codes.get(n, 0) != 0 for n in survivors),
              f"the other processes exited non-zero: { {n: codes.get(n) for n in survivors} }")
        if victim != "coupler":
            reason = summary.get("reason", "")
            check(summary.get("status") == "failed" and victim in reason and "step" in reason
                  and "t = " in reason, f"coupler summary names who and when: {reason!r}")
        else:
            texts = [(out / "log" / f"{n}.log").read_text() for n in survivors]
            check(all("coupler" in t for t in texts),
                  "each participant said it lost the coupler")
    print(f"couple.py: run directory {out}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
