"""Output files of the studies' command lines (issue 16).

A default output lands in the working directory, a missing folder of a given path is created,
and a path that cannot be written is a one-line usage error (exit status 2) raised before the
study computes anything, not a traceback after it.
"""

from __future__ import annotations

import argparse
import os


def writable_output(parser: argparse.ArgumentParser, option: str, path: str | None) -> str | None:
    """`path` after creating its folder and checking that the file can be written.

    The check opens the file for appending (the only test that also holds for root, for
    read-only mounts and for a folder that is a file) and removes it again if it was new.
    Calls ``parser.error`` (exit status 2, one line on stderr) when that fails.
    """
    if path is None:
        return None
    if os.path.isdir(path):
        parser.error(f"{option} {path}: is a folder, give a file name")
    folder = os.path.dirname(os.path.abspath(path))
    ancestor = folder
    while not os.path.exists(ancestor):
        ancestor = os.path.dirname(ancestor)
    if not os.path.isdir(ancestor):
        parser.error(f"{option} {path}: {ancestor} is not a folder")
    existed = os.path.lexists(path)
    try:
        os.makedirs(folder, exist_ok=True)
        with open(path, "a"):
            pass
        if not existed:
            os.remove(path)
    except OSError as e:
        parser.error(f"{option} {path}: cannot write there ({e.strerror or e})")
    return path
