"""Every test data file, named once (see data/README.md for how each was made).

The reader contract suite (tests/test_readers.py) runs over every entry of :data:`DUMPS`:
plain and gzip copies of the same four frames of a real LIGGGHTS run, in every layout LIGGGHTS
writes (text under three names, XML VTK, legacy VTK in ASCII and BINARY). :data:`DUMP_FORMATS` says
which registered reader each entry is for; every registered reader has a plain and a gzip entry.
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
#: Text frames under the name LIGGGHTS users give them (`dump custom 500 post/dump*.liggghts`).
TEXT_ANY_NAME = str(TINY / "post" / "dump*.liggghts")
TEXT_ANY_NAME_GZ = str(TINY / "post" / "dump*.liggghts.gz")
#: XML VTK (`dump custom/vtk 500 dump.*.vtu`), with the boundingBox .vtr files beside them.
VTU_PER_FRAME = str(TINY / "dump.*.vtu")
VTU_PER_FRAME_GZ = str(TINY / "dump.*.vtu.gz")
#: Legacy VTK, ASCII (`dump custom/vtk 500 legacy/dump.*.vtk`), boundingBox .vtk files beside them.
LEGACY_ASCII = str(TINY / "legacy" / "dump.*.vtk")
LEGACY_ASCII_GZ = str(TINY / "legacy" / "dump.*.vtk.gz")
#: Legacy VTK, BINARY (`dump_modify ... binary yes`); the gzip pattern matches gzip boxes too.
LEGACY_BINARY = str(TINY / "binary" / "dump.*.vtk")
LEGACY_BINARY_GZ = str(TINY / "binary" / "dump.*.vtk.gz")

DUMPS = {
    "text-per-frame": TEXT_PER_FRAME,
    "text-per-frame-gz": TEXT_PER_FRAME_GZ,
    "text-one-file": TEXT_ONE_FILE,
    "text-one-file-gz": TEXT_ONE_FILE_GZ,
    "text-any-name": TEXT_ANY_NAME,
    "text-any-name-gz": TEXT_ANY_NAME_GZ,
    "vtu-per-frame": VTU_PER_FRAME,
    "vtu-per-frame-gz": VTU_PER_FRAME_GZ,
    "legacy-ascii": LEGACY_ASCII,
    "legacy-ascii-gz": LEGACY_ASCII_GZ,
    "legacy-binary": LEGACY_BINARY,
    "legacy-binary-gz": LEGACY_BINARY_GZ,
}
#: The registered reader of each entry of DUMPS.
DUMP_FORMATS = {name: ("lammps_text" if name.startswith("text") else "xml_vtk" if name.startswith("vtu")
                       else "legacy_vtk") for name in DUMPS}
TEXT_DUMPS = {k: v for k, v in DUMPS.items() if k.startswith("text")}
#: Entries with one frame per file (the others hold all four frames in one file).
PER_FRAME_DUMPS = {k: v for k, v in DUMPS.items() if not k.startswith("text-one-file")}

#: A sample of the output of LIGGGHTS' own chute_wear tutorial, with its file names (see data/README.md).
CHUTE = DATA / "tutorial" / "chute_wear"
CHUTE_FRAMES = str(CHUTE / "post" / "chute_*.vtk")
CHUTE_STEPS = (200, 1800, 2000)
CHUTE_N_ATOMS = (13, 25, 25)
CHUTE_BOX_LO = (-0.5, -0.2, -0.4)
CHUTE_BOX_HI = (0.1, 0.2, 0.15)
#: The columns of every tutorial's `dump custom/vtk` line (`type` twice there: LIGGGHTS drops the copy).
TUTORIAL_COLUMNS = ("id", "type", "x", "y", "z", "ix", "iy", "iz", "vx", "vy", "vz", "fx", "fy", "fz",
                    "omegax", "omegay", "omegaz", "radius")

#: Debian's copy of LIGGGHTS' tutorials (package liggghts-doc).
TUTORIALS = Path("/usr/share/doc/liggghts/examples/LIGGGHTS/Tutorials_public")
#: The deck of the real-binary test that dumps the same frames as text, legacy VTK and .vtu.
THREE_WAYS_DECK = DATA / "decks" / "in.three_ways"

#: What `postprocess` wrote for the demo campaign (`make demo`: the demo preset, a = 0.3, 0.5 mm x S = 16, 32 mm^2, one
#: seed): results/runs.csv, points.csv and each run's spreading.csv (data/README.md). The contact friction it ran with.
DEMO_RESULTS = DATA / "demo" / "results"
DEMO_CONTACT_FRICTION = 0.6
