"""The background's STEP composed ahead (docs/coupling.md, "The background's STEP composed
ahead"): when the data window lies inside one euler rank's block, the coupler composes that
rank's next STEP before the method runs and the method writes its force, mass change and pin
arrays straight into it, so the STEP goes out without a gather. The run is the same, bit for bit,
as with every STEP gathered (CELERIS_STEP_AHEAD=off: every dataset and attribute of euler.h5,
lagrange.h5 and coupler.h5 but the wall-clock series): under css-offset and css, with the
interface velocity pinned or relaxed, with a slab that erodes (new surfaces), and with a window
across two ranks' blocks, where nothing is composed ahead."""

from __future__ import annotations

import pytest

from celeris.launch import executable

from h5_files import assert_runs_bitwise_equal
from seed_runs import ERODING, run_seed_with_and_without

h5py = pytest.importorskip("h5py")

pytestmark = pytest.mark.skipif(
    not all(executable(n).exists() for n in ("coupler", "euler", "lagrange")),
    reason="the coupled executables are not built")


# the slab across x = 0, where the grid's two ranks meet: the window spans both blocks
ACROSS = {"lagrange.mesh": {"generator": "box", "lower": [-0.005, -0.0005, -0.0072],
                            "upper": [0.005, 0.0005, 0.0072], "cells": [100, 1, 10]}}


@pytest.mark.parametrize("overrides, ahead", [
    ({}, True),
    ({"coupling.scheme": "css"}, True),
    ({"coupling.interface_velocity": "relax"}, True),
    (ERODING, True),
    (ACROSS, False),
], ids=["css-offset", "css", "relax", "eroding", "across-blocks"])
def test_the_step_composed_ahead_changes_no_bit(tmp_path, monkeypatch, overrides, ahead):
    (on_dir, on), (off_dir, off) = run_seed_with_and_without(tmp_path, monkeypatch, overrides,
                                                             "CELERIS_STEP_AHEAD")
    a_on, a_off = (s["timing"]["coupler_phases_ms_per_step"]["euler_step_ahead"] for s in (on, off))
    print(f"{on['steps']} steps: composed ahead {a_on}")
    assert on["steps"] == off["steps"] > 40
    assert a_off == {"sent": 0, "dropped": 0}
    if ahead:
        # every coupled step's STEP but css-offset's last half step (composed after the send
        # of its step) went out as composed; a new surface or window drops none (it comes
        # before the composition)
        assert on["steps"] - 1 <= a_on["sent"] <= on["steps"]
        assert a_on["dropped"] <= 1
    else:
        assert a_on["sent"] == 0
    # the same messages either way, and the same bits in every output
    assert on["traffic"]["sent"]["messages"] == off["traffic"]["sent"]["messages"]
    assert assert_runs_bitwise_equal(on_dir, off_dir) > 50
