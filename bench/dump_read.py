"""Benchmark the text dump reader against a full pandas.read_csv and LPP's pure-Python reader.

    .venv/bin/python bench/dump_read.py [--atoms 50000] [--frames 12] [--rounds 7] [--gzip] [--vtk]

Writes synthetic LIGGGHTS `dump custom` frames (the deck's 10 columns, 6 significant digits, one
file per frame) to a temporary folder, then, in each round, times one after the other on the same
frames (the order turns from round to round):

- ``iter_frames`` reading the four columns postprocessing needs (``type x z radius``);
- ``pandas.read_csv`` of every column of every frame (skipping the 9 header lines);
- LPP's reader: what ``dump("dump.*")`` of Pizza.py, the tool LPP is built on, does to read
  (lammps/pizza ``src/dump.py``, ``read_all`` and ``read_snapshot``), in Python 3.

The machine is shared, so only ratios are printed, each taken within one round (the readers ran
back to back, under about the same load): their median and range over the rounds, and whether each
goal holds in the median and in how many rounds. The ratio of CPU seconds (every thread, and LPP's
gunzip child) is printed too: it moves less with the load than the wall ratio does.
Goals: iter_frames / read_csv <= 0.5, LPP reader / iter_frames >= 10.

With ``--vtk`` the frames are legacy VTK POLYDATA (as ``dump custom/vtk`` writes: float points, int id
and type, a 3-component v, radius and mass), written by VTK itself in ASCII and in BINARY, and
``iter_frames`` (our parser, postprocess.readers.legacy_parse) is timed against VTK's own reader
through pyvista. Goal: pyvista / iter_frames >= 1 (our parser is there because it is faster).
"""
from __future__ import annotations

import argparse
import gzip
import importlib.util
import os
import shlex
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO

import numpy as np
import pandas as pd
import polars as pl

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


def write_vtk_frames(folder: Path, n_atoms: int, n_frames: int, binary: bool) -> list[Path]:
    """The frames as legacy VTK 5.1 POLYDATA files written by VTK's own writer."""
    import pyvista as pv
    import vtk

    rng = np.random.default_rng(15485863)
    paths = []
    for k in range(n_frames):
        cloud = pv.PolyData(rng.uniform([-0.02, 0, 0], [0.02, 0.0012, 0.003], (n_atoms, 3)).astype(np.float32))
        cloud.point_data["id"] = np.arange(1, n_atoms + 1, dtype=np.int32)
        cloud.point_data["type"] = np.ones(n_atoms, dtype=np.int32)
        cloud.point_data["v"] = rng.normal(0, 0.01, (n_atoms, 3))
        cloud.point_data["radius"] = np.full(n_atoms, 0.00015)
        cloud.point_data["mass"] = np.full(n_atoms, 3.74635e-08)
        writer = vtk.vtkPolyDataWriter()
        writer.SetInputData(cloud)
        path = folder / f"dump_{10000 + 500 * k}.vtk"
        writer.SetFileName(str(path))
        writer.SetFileTypeToBinary() if binary else writer.SetFileTypeToASCII()
        writer.Write()
        paths.append(path)
    return paths


def read_pyvista(paths: list[Path]) -> float:
    import pyvista as pv

    return sum(float(np.asarray(pv.read(path).points[:, 0], dtype=float).sum()) for path in paths)


def vtk_main(args: argparse.Namespace) -> None:
    readers = {"ours": read_ours, "pyvista": read_pyvista}
    for binary in (False, True):
        with tempfile.TemporaryDirectory() as tmp:
            paths = write_vtk_frames(Path(tmp), args.atoms, args.frames, binary)
            size_mb = sum(p.stat().st_size for p in paths) / 1e6
            sums = {name: reader(paths) for name, reader in readers.items()}  # also warms the page cache
            assert abs(sums["ours"] - sums["pyvista"]) < 1e-6 * args.atoms * args.frames, sums
            ratios = []
            for round_ in range(args.rounds):
                order = list(readers)[::(-1) ** round_]
                seconds = {name: timed(readers[name], paths) for name in order}
                ratios.append(seconds["pyvista"] / seconds["ours"])
        kind = "BINARY" if binary else "ASCII"
        print(f"{args.frames} frames x {args.atoms} atoms, legacy VTK {kind}, {size_mb:.0f} MB; ratios within each of "
              f"{args.rounds} rounds: median [min - max]")
        print(summary(f"VTK (pyvista) / iter_frames, {kind:6s}", ratios, 1, at_most=False, unit="x"))


def read_ours(paths: list[Path]) -> float:
    return sum(float(f.data["x"].sum()) for f in iter_frames([str(p) for p in paths], NEEDED))


def read_full_pandas(paths: list[Path]) -> float:
    total = 0.0
    for path in paths:
        table = pd.read_csv(path, sep=r"\s+", skiprows=9, header=None)
        total += float(table[2].sum())
    return total


def _lpp_snapshot(handle: IO[str]) -> dict | None:
    """One snapshot as Pizza.py's ``read_snapshot`` reads it; None at the end of the file.

    Header lines one by one (box bounds to floats), a zeroed per-atom selection array, then every
    atom line read, split and appended to one list of words, every word converted with float(), and
    the (atoms x columns) array filled row by row. Only ``map`` became ``list(map(...))`` for Python 3.
    """
    if not handle.readline():  # ITEM: TIMESTEP
        return None
    step = int(handle.readline().split()[0])
    handle.readline()  # ITEM: NUMBER OF ATOMS
    n_atoms = int(handle.readline())
    aselect = np.zeros(n_atoms)
    handle.readline()  # ITEM: BOX BOUNDS ff pp ff
    box = [[float(word) for word in handle.readline().split()[:2]] for _ in range(3)]
    handle.readline()  # ITEM: ATOMS id type ...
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
    return {"time": step, "natoms": n_atoms, "box": box, "aselect": aselect, "atoms": atoms}


def read_lpp(paths: list[Path]) -> float:
    """Pizza.py's ``dump(files)`` reading: ``read_all``, then the selection of every atom.

    A ``.gz`` file is read through a ``gunzip -c`` pipe as Pizza does (so it inflates in another
    process, on another core when one is free), a plain one as text. After reading, the snapshots
    are sorted by time and ``tselect.all()`` marks every atom of every snapshot selected, one by one.
    """
    snaps = []
    for path in paths:
        gz = path.name.endswith(".gz")
        with (os.popen(f"gunzip -c {shlex.quote(str(path))}", "r") if gz else open(path)) as handle:
            while (snap := _lpp_snapshot(handle)) is not None:
                snaps.append(snap)
    snaps.sort(key=lambda snap: snap["time"])
    for snap in snaps:
        aselect = snap["aselect"]
        for i in range(snap["natoms"]):
            aselect[i] = 1
    return sum(float(snap["atoms"][:, 2].sum()) for snap in snaps)


def timed(reader: Callable[[list[Path]], float], paths: list[Path]) -> float:
    start = time.perf_counter()
    reader(paths)
    return time.perf_counter() - start


def timed_cpu(reader: Callable[[list[Path]], float], paths: list[Path]) -> tuple[float, float]:
    """Wall seconds and CPU seconds of every thread and of the child processes (LPP's gunzip)."""
    before, start = os.times(), time.perf_counter()
    reader(paths)
    wall, after = time.perf_counter() - start, os.times()
    return wall, sum(getattr(after, k) - getattr(before, k) for k in ("user", "system", "children_user",
                                                                        "children_system"))


def summary(label: str, ratios: list[float], goal: float, at_most: bool, unit: str = "") -> str:
    held = sum(r <= goal if at_most else r >= goal for r in ratios)
    median = statistics.median(ratios)
    met = median <= goal if at_most else median >= goal
    spread = f"{median:.2f}{unit} [{min(ratios):.2f}{unit} - {max(ratios):.2f}{unit}]"
    return (f"{label} = {spread:26s} goal {'<=' if at_most else '>='} {goal:g}{unit}: "
            f"{'met' if met else 'NOT met'} in the median, held in {held} of {len(ratios)} rounds")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--atoms", type=int, default=50000)
    parser.add_argument("--frames", type=int, default=12)
    parser.add_argument("--rounds", type=int, default=7, help="rounds of the three readers, back to back")
    parser.add_argument("--gzip", action="store_true", help="compress the frames")
    parser.add_argument("--vtk", action="store_true", help="legacy VTK frames: our parser against VTK's reader")
    args = parser.parse_args()
    if args.vtk:
        vtk_main(args)
        return
    readers = {"ours": read_ours, "full": read_full_pandas, "lpp": read_lpp}
    with tempfile.TemporaryDirectory() as tmp:
        paths = write_frames(Path(tmp), args.atoms, args.frames, args.gzip)
        size_mb = sum(p.stat().st_size for p in paths) / 1e6
        sums = {name: reader(paths) for name, reader in readers.items()}  # also warms the page cache
        assert abs(sums["ours"] - sums["full"]) < 1e-9 * args.atoms * args.frames, sums
        assert abs(sums["ours"] - sums["lpp"]) < 1e-9 * args.atoms * args.frames, sums
        to_full, from_lpp, cpu_from_lpp = [], [], []
        names = list(readers)
        for round_ in range(args.rounds):
            order = names[round_ % 3:] + names[:round_ % 3]
            measured = {name: timed_cpu(readers[name], paths) for name in order}
            to_full.append(measured["ours"][0] / measured["full"][0])
            from_lpp.append(measured["lpp"][0] / measured["ours"][0])
            cpu_from_lpp.append(measured["lpp"][1] / measured["ours"][1])
    kind = "gzip" if args.gzip else "plain"
    inflate = "isal" if importlib.util.find_spec("isal") else "zlib"
    print(f"{args.frames} frames x {args.atoms} atoms, {kind}, {size_mb:.0f} MB; iter_frames reads {' '.join(NEEDED)} "
          f"(polars on {pl.thread_pool_size()} threads" + (f", inflate by {inflate})" if args.gzip else ")"))
    print(f"ratios within each of {args.rounds} rounds: median [min - max]")
    print(summary("iter_frames / full pandas.read_csv", to_full, 0.5, at_most=True))
    print(summary("LPP reader / iter_frames          ", from_lpp, 10, at_most=False, unit="x"))
    cpu = statistics.median(cpu_from_lpp)
    print(f"CPU seconds, LPP (with gunzip) / iter_frames (all threads) = {cpu:.2f}x "
          f"[{min(cpu_from_lpp):.2f}x - {max(cpu_from_lpp):.2f}x]: the wall ratio above it comes from running on "
          f"both cores (polars' threads" + (", inflating the next file while one is parsed)" if args.gzip else ")"))


if __name__ == "__main__":
    main()
