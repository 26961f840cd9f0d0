"""Benchmark the text dump reader against a full pandas.read_csv and a line-by-line Python reader.

    .venv/bin/python bench/dump_read.py [--atoms 50000] [--frames 12] [--gzip]

Writes synthetic LIGGGHTS `dump custom` frames (the deck's 10 columns, 6 significant digits, one
file per frame) to a temporary folder, then times, on the same frames:

- ``iter_frames`` reading the four columns postprocessing needs (``type x z radius``);
- the baseline: ``pandas.read_csv`` of every column of every frame (skipping the 9 header lines);
- a pure-Python reader with the loop of LPP / Pizza.py's ``dump.py`` (``split``, ``float``, rows into numpy).

Only ratios are printed as results, each the best of interleaved rounds (the machine is shared;
absolute times vary run to run).
Goals: iter_frames / read_csv <= 0.5, pure Python / iter_frames >= 10.
"""
from __future__ import annotations

import argparse
import gzip
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from postprocess.dumps import iter_frames

COLUMNS = "id type x y z vx vy vz radius mass"
NEEDED = ["type", "x", "z", "radius"]


def write_frames(folder: Path, n_atoms: int, n_frames: int, compress: bool) -> list[Path]:
    rng = np.random.default_rng(15485863)
    paths = []
    for k in range(n_frames):
        step = 10000 + 500 * k
        table = np.column_stack([
            np.arange(1, n_atoms + 1), np.ones(n_atoms),
            rng.uniform(-0.02, 0.02, n_atoms), rng.uniform(0, 0.0012, n_atoms), rng.uniform(0, 0.003, n_atoms),
            rng.normal(0, 0.01, (n_atoms, 3)), np.full(n_atoms, 0.00015), np.full(n_atoms, 3.74635e-08)])
        header = (f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{n_atoms}\nITEM: BOX BOUNDS ff pp ff\n"
                  f"-0.03 0.03\n0 0.0012\n0 0.01\nITEM: ATOMS {COLUMNS} \n")
        body = "\n".join(" ".join(f"{int(v)}" if j < 2 else f"{v:g}" for j, v in enumerate(row)) + " "
                         for row in table) + "\n"
        path = folder / (f"dump.{step}.txt" + (".gz" if compress else ""))
        payload = (header + body).encode()
        path.write_bytes(gzip.compress(payload, 6) if compress else payload)
        paths.append(path)
    return paths


def read_ours(paths: list[Path]) -> float:
    return sum(float(f.data["x"].sum()) for f in iter_frames([str(p) for p in paths], NEEDED))


def read_full_pandas(paths: list[Path]) -> float:
    total = 0.0
    for path in paths:
        table = pd.read_csv(path, sep=r"\s+", skiprows=9, header=None)
        total += float(table[2].sum())
    return total


def read_python(paths: list[Path]) -> float:
    """Line by line, every column to float, into a numpy array row by row: the loop of LPP's dump.py."""
    total = 0.0
    for path in paths:
        opener = gzip.open if path.name.endswith(".gz") else open
        with opener(path, "rt") as handle:
            while handle.readline():  # ITEM: TIMESTEP
                handle.readline()
                handle.readline()
                n_atoms = int(handle.readline())
                for _ in range(4):
                    handle.readline()  # box bounds
                handle.readline()  # ITEM: ATOMS ...
                words = handle.readline().split()
                n_columns = len(words)
                for _ in range(1, n_atoms):
                    words += handle.readline().split()
                floats = list(map(float, words))
                atoms = np.zeros((n_atoms, n_columns), float)
                start, stop = 0, n_columns
                for i in range(n_atoms):
                    atoms[i] = floats[start:stop]
                    start, stop = stop, stop + n_columns
                total += float(atoms[:, 2].sum())
    return total


def best_of(repeats: int, reader: Callable[[list[Path]], float], paths: list[Path]) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        reader(paths)
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--atoms", type=int, default=50000)
    parser.add_argument("--frames", type=int, default=12)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--gzip", action="store_true", help="compress the frames")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        paths = write_frames(Path(tmp), args.atoms, args.frames, args.gzip)
        size_mb = sum(p.stat().st_size for p in paths) / 1e6
        assert abs(read_ours(paths) - read_full_pandas(paths)) < 1e-9 * args.atoms * args.frames
        ours = full = python = float("inf")
        for round_ in range(args.repeats):  # interleaved, so load from other work hits all readers alike
            ours = min(ours, best_of(1, read_ours, paths))
            full = min(full, best_of(1, read_full_pandas, paths))
            if round_ < 2:
                python = min(python, best_of(1, read_python, paths))
    kind = "gzip" if args.gzip else "plain"
    print(f"{args.frames} frames x {args.atoms} atoms, {kind}, {size_mb:.0f} MB; reading {' '.join(NEEDED)}")
    print(f"iter_frames / full pandas.read_csv = {ours / full:.2f}   (goal <= 0.5)")
    print(f"pure-Python line reader / iter_frames = {python / ours:.1f}x   (goal >= 10)")


if __name__ == "__main__":
    main()
