"""Writers of output files in the layout of DESIGN §6, for testing the readers and the error
norms on fields whose errors are known by construction (not a stand-in for a solver run)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np


def write_euler(path: Path, lower, upper, cells, snapshots) -> Path:
    """snapshots: list of (time, {field: array}) with cell fields (nz, ny, nx) and the nodal
    velocity (nz+1, ny+1, nx+1, 3)."""
    with h5py.File(path, "w") as f:
        m = f.create_group("mesh")
        m.attrs["lower"] = np.asarray(lower, dtype=float)
        m.attrs["upper"] = np.asarray(upper, dtype=float)
        m.attrs["cells"] = np.asarray(cells, dtype=np.int64)
        for i, (t, fields) in enumerate(snapshots):
            g = f.create_group(f"snapshots/{i:06d}")
            g.attrs["time"] = float(t)
            for name, values in fields.items():
                g.create_dataset(name, data=values)
    return path


def write_lagrange(path: Path, nodes, hex8, snapshots, block=None) -> Path:
    with h5py.File(path, "w") as f:
        f.create_dataset("mesh/nodes", data=np.asarray(nodes, dtype=float))
        f.create_dataset("mesh/hex8", data=np.asarray(hex8, dtype=np.int64))
        f.create_dataset("mesh/block", data=np.zeros(len(hex8), dtype=np.int32) if block is None
                         else block)
        for i, (t, fields) in enumerate(snapshots):
            g = f.create_group(f"snapshots/{i:06d}")
            g.attrs["time"] = float(t)
            for name, values in fields.items():
                g.create_dataset(name, data=values)
    return path


def box_mesh(lower, upper, cells):
    """Nodes and hex8 connectivity of a structured box (VTK node order)."""
    nx, ny, nz = cells
    xs = [np.linspace(lower[d], upper[d], cells[d] + 1) for d in range(3)]
    z, y, x = np.meshgrid(xs[2], xs[1], xs[0], indexing="ij")
    nodes = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)

    def nid(i, j, k):
        return (k * (ny + 1) + j) * (nx + 1) + i

    hexes = []
    for k in range(nz):
        for j in range(ny):
            for i in range(nx):
                hexes.append([nid(i, j, k), nid(i + 1, j, k), nid(i + 1, j + 1, k), nid(i, j + 1, k),
                              nid(i, j, k + 1), nid(i + 1, j, k + 1), nid(i + 1, j + 1, k + 1),
                              nid(i, j + 1, k + 1)])
    return nodes, np.array(hexes)


def contents(path: Path) -> dict:
    """Every dataset and attribute of an HDF5 file by path (`group/name@attr` for attributes),
    leaving out the wall-time series (`wall_*`), which differ from run to run."""
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            for k, v in obj.attrs.items():
                out[f"{name}@{k}"] = np.asarray(v)
            if isinstance(obj, h5py.Dataset) and not name.rsplit("/", 1)[-1].startswith("wall_"):
                out[name] = np.asarray(obj[()])
        visit("/", f)
        f.visititems(visit)
    return out


def assert_runs_bitwise_equal(a_dir: Path, b_dir: Path,
                              names=("euler.h5", "lagrange.h5", "coupler.h5")) -> int:
    """Assert that two run directories' output files hold the same datasets and attributes, bit
    for bit (wall times aside); returns how many were compared."""
    compared = 0
    for name in names:
        a, b = contents(Path(a_dir) / name), contents(Path(b_dir) / name)
        assert set(a) == set(b), name
        for key in a:
            assert a[key].dtype == b[key].dtype and a[key].shape == b[key].shape, (name, key)
            assert a[key].tobytes() == b[key].tobytes(), f"{name}:{key} differs"
            compared += 1
    return compared
