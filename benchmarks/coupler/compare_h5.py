"""Compare two run directories bitwise: every dataset and attribute of euler.h5, lagrange.h5 and
coupler.h5 (values and shapes, NaN equal to NaN). Prints the first differences; exit 0 when all
are identical.

    python benchmarks/coupler/compare_h5.py RUN_A RUN_B [--files euler.h5 lagrange.h5 coupler.h5]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import h5py
import numpy as np

# wall-clock series differ from run to run by nature; they are not results
WALL = ("wall_",)


def collect(path: Path) -> dict[str, object]:
    out: dict[str, object] = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            for k, v in obj.attrs.items():
                out[f"{name}@{k}"] = np.asarray(v)
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[()]
        visit("/", f)
        f.visititems(visit)
    return out


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind in "fc":
        return a.tobytes() == b.tobytes()
    return bool(np.array_equal(a, b))


def compare(a: Path, b: Path, files: list[str]) -> tuple[int, int, list[str]]:
    checked, skipped, diffs = 0, 0, []
    for name in files:
        da, db = collect(a / name), collect(b / name)
        if set(da) != set(db):
            diffs.append(f"{name}: different sets of datasets/attributes: "
                         f"{sorted(set(da) ^ set(db))[:5]}")
        for key in sorted(set(da) & set(db)):
            if any(w in key.rsplit("/", 1)[-1] for w in WALL):
                skipped += 1
                continue
            checked += 1
            if not same(da[key], db[key]):
                diffs.append(f"{name}:{key} differs")
    return checked, skipped, diffs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    ap.add_argument("--files", nargs="+", default=["euler.h5", "lagrange.h5", "coupler.h5"])
    args = ap.parse_args()
    checked, skipped, diffs = compare(args.a, args.b, args.files)
    for d in diffs[:20]:
        print(d)
    print(f"{checked} datasets/attributes compared bitwise ({skipped} wall-clock series skipped): "
          f"{'identical' if not diffs else f'{len(diffs)} differ'}")
    return 0 if not diffs else 1


if __name__ == "__main__":
    sys.exit(main())
