"""The direct channel (docs/protocol.md §8): with the pipes between the coupler and each
co-located rank the seed scene's coupled run is the same, bit for bit, as with ZeroMQ alone
(every dataset and attribute of euler.h5, lagrange.h5 and coupler.h5 but the wall-clock series),
and every message after WELCOME but heartbeats does go through the pipes; a participant that
offers no channel (as an older build: CELERIS_CHANNEL=off) and a run over tcp use ZeroMQ only."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import celeris
from celeris.launch import executable

from h5_files import assert_runs_bitwise_equal

h5py = pytest.importorskip("h5py")

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(
    not all(executable(n).exists() for n in ("coupler", "euler", "lagrange")),
    reason="the coupled executables are not built")


def run(tmp_path: Path, name: str) -> tuple[Path, dict]:
    scene = celeris.Scene.load(REPO / "configs" / "shock_tube_impedance.yaml").with_overrides(
        {"scene.end_time": 1.0e-6, "output.every": 5e-7})
    out = tmp_path / name
    r = celeris.run(scene, out)
    assert r.exit_code == 0, r.summary.get("reason")
    return out, json.loads((out / "log" / "coupler.summary.json").read_text())


def test_the_channel_carries_every_message_and_changes_no_bit(tmp_path, monkeypatch):
    pipe_dir, pipe = run(tmp_path, "pipe")
    monkeypatch.setenv("CELERIS_CHANNEL", "off")
    zmq_dir, zmq = run(tmp_path, "zmq")
    tp, tz = pipe["traffic"], zmq["traffic"]
    print(f"{pipe['steps']} steps; through the channels: {tp['sent']['channel_messages']:.0f} "
          f"sent, {tp['received']['channel_messages']:.0f} received of "
          f"{tp['sent']['messages']:.0f} / {tp['received']['messages']:.0f}")
    assert pipe["steps"] == zmq["steps"] > 50
    ranks = {"euler:0", "euler:1", "lagrange:0"}
    assert tp["channel"] == {r: "pipe" for r in ranks}
    assert tz["channel"] == {r: "zmq" for r in ranks}
    # everything but the WELCOMEs (sent) and HELLOs (received), one per rank, by the pipes
    assert tp["sent"]["channel_messages"] == tp["sent"]["messages"] - len(ranks)
    assert tp["received"]["channel_messages"] == tp["received"]["messages"] - len(ranks)
    assert tz["sent"]["channel_messages"] == tz["received"]["channel_messages"] == 0
    assert tp["sent"]["messages"] == tz["sent"]["messages"]
    assert tp["received"]["messages"] == tz["received"]["messages"]
    assert assert_runs_bitwise_equal(pipe_dir, zmq_dir) > 50


def test_a_tcp_run_uses_zeromq_only(tmp_path):
    out = tmp_path / "tcp"
    p = subprocess.run([sys.executable, str(REPO / "tests" / "adapters" / "couple.py"),
                        "--euler", "cpp", "--lagrange", "py", "--out", str(out),
                        "--set", "coupling.transport=tcp"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    t = json.loads((out / "log" / "coupler.summary.json").read_text())["traffic"]
    assert t["channel"] and set(t["channel"].values()) == {"zmq"}
    assert t["sent"]["channel_messages"] == t["received"]["channel_messages"] == 0
    assert t["received"]["messages"] > 10
