"""Entry point for reading dumps: ``iter_frames(path_or_glob, columns=None)``.

A thin re-export of :mod:`postprocess.readers`, where the format modules are registered.
"""
from postprocess.readers import (Box, Frame, FrameRef, TruncatedFrameWarning, expand_paths, format_names,
                                 index_frames, iter_frames, register_format)

__all__ = ["Box", "Frame", "FrameRef", "TruncatedFrameWarning", "expand_paths", "format_names", "index_frames",
           "iter_frames", "register_format"]
