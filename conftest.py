"""Settings of a test run, shared by every process it starts.

Most of the suite's time is XLA compiling descents, and the same programs are compiled by
both xdist workers and again by the CLI subprocesses the tests start. One persistent JAX
compilation cache per run, in a temporary directory that the run removes at its end, lets
each program compile once per run. A cache hit loads the same executable, so no result
depends on it; a fresh clone starts cold, as CI does. ``JAX_COMPILATION_CACHE_DIR`` set by
the caller is left alone (and kept).

The layers' folders sit at the repository's top level but install as ``potnav.fields``,
``potnav.envs`` and so on; their doctests are imported under those names, so that a
doctest and the tests share one copy of each module.
"""

from __future__ import annotations

import importlib
import os
import shutil
import tempfile
from pathlib import Path

import pytest
from _pytest.doctest import DoctestModule

_ROOT = Path(__file__).parent
_LAYERS = ("worlds", "fields", "navigation", "arms", "envs")

_OWNED = None
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    # Set before anything imports JAX; the workers and subprocesses inherit it.
    _OWNED = tempfile.mkdtemp(prefix="potnav-jax-cache-")
    os.environ["JAX_COMPILATION_CACHE_DIR"] = _OWNED


def pytest_unconfigure(config):
    if _OWNED is not None and os.environ.get("JAX_COMPILATION_CACHE_DIR") == _OWNED:
        shutil.rmtree(_OWNED, ignore_errors=True)


class _InstalledDoctestModule(DoctestModule):
    """A layer's module, imported by its installed name (``fields/grid.py`` is
    ``potnav.fields.grid``), not by its folder (pytest would import ``fields.grid``)."""

    def _getobj(self):
        parts = self.path.relative_to(_ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        return importlib.import_module(".".join(("potnav", *parts)))


@pytest.hookimpl(wrapper=True)
def pytest_collect_file(file_path, parent):
    found = yield
    if file_path.suffix != ".py" or not file_path.is_relative_to(_ROOT):
        return found
    if file_path.relative_to(_ROOT).parts[0] not in _LAYERS:
        return found
    return [
        _InstalledDoctestModule.from_parent(parent, path=file_path)
        if type(c) is DoctestModule
        else c
        for c in found
    ]
