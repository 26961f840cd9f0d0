"""Every test data file, named once (see data/README.md for how each was made).

The reader contract suite (tests/test_readers.py) runs over every entry of :data:`DUMPS`:
plain and gzip copies of the same four frames of a real LIGGGHTS run, in three layouts.
"""
from __future__ import annotations

from pathlib import Path

DATA = Path(__file__).parent / "data"
TINY = DATA / "tiny"

#: The deck that wrote every file in TINY (60 grains, d = 300 um, 4 frames).
TINY_DECK = TINY / "in.tiny_dumps"
#: Time steps of the four frames, the integration time step (s) and the step counted as t = 0.
TINY_STEPS = (9000, 9500, 10000, 10500)
TINY_TIMESTEP_S = 3.0e-6
TINY_SHAKE_START_STEP = 9000
TINY_N_ATOMS = 60
TINY_COLUMNS = ("id", "type", "x", "y", "z", "vx", "vy", "vz", "radius", "mass")
TINY_BOX_LO = (-0.003, 0.0, 0.0)
TINY_BOX_HI = (0.003, 0.0012, 0.004)

#: One text file per frame (`dump custom 500 dump.*.txt`).
TEXT_PER_FRAME = str(TINY / "dump.*.txt")
TEXT_PER_FRAME_GZ = str(TINY / "dump.*.txt.gz")
#: All four frames in one text file (`dump custom 500 all_frames.txt`).
TEXT_ONE_FILE = str(TINY / "all_frames.txt")
TEXT_ONE_FILE_GZ = str(TINY / "all_frames.txt.gz")
#: XML VTK (`dump custom/vtk 500 dump.*.vtu`), with the boundingBox .vtr files beside them.
VTU_PER_FRAME = str(TINY / "dump.*.vtu")
VTU_PER_FRAME_GZ = str(TINY / "dump.*.vtu.gz")

DUMPS = {
    "text-per-frame": TEXT_PER_FRAME,
    "text-per-frame-gz": TEXT_PER_FRAME_GZ,
    "text-one-file": TEXT_ONE_FILE,
    "text-one-file-gz": TEXT_ONE_FILE_GZ,
    "vtu-per-frame": VTU_PER_FRAME,
    "vtu-per-frame-gz": VTU_PER_FRAME_GZ,
}
TEXT_DUMPS = {k: v for k, v in DUMPS.items() if k.startswith("text")}
