"""Entry point for reading dumps: ``iter_frames(path_or_glob, columns=None)``.

A thin re-export of :mod:`postprocess.readers`, where the format modules are registered: text
``dump custom`` under any name, legacy VTK and XML VTK of ``dump custom/vtk``, each plain or gzip,
known by their content.
"""
from postprocess.readers import (Box, DumpReader, Frame, FrameRef, NotParticlesError, TruncatedFrameWarning,
                                 expand_paths, format_for, format_names, index_frames, iter_frames, register_format)

__all__ = ["Box", "DumpReader", "Frame", "FrameRef", "NotParticlesError", "TruncatedFrameWarning", "expand_paths",
           "format_for", "format_names", "index_frames", "iter_frames", "register_format"]
