"""Settings of a test run, shared by every process it starts.

Most of the suite's time is XLA compiling, and the same programs are compiled by both xdist
workers, by the CLI subprocesses the tests start and by the next run. JAX's persistent
compilation cache, kept between runs in the project's ignored ``.pytest_cache/jax``, lets
each program compile once: every program is kept (no minimum compile time), up to
:data:`CACHE_BYTES` (least recently used first out). A cache hit loads the very executable
that was compiled, so no result depends on it; its key is JAX's hash of the program, the
compile options, the JAX and jaxlib versions, the XLA flags and the device, so a new JAX or
new flags miss. A fresh clone starts cold, as CI does; ``make clean`` (or deleting the
folder) empties it. ``JAX_COMPILATION_CACHE_DIR`` set by the caller is used instead.

The layers' folders sit at the repository's top level but install as ``potnav.fields``,
``potnav.envs`` and so on; their doctests are imported under those names, so that a
doctest and the tests share one copy of each module.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path

import pytest
from _pytest.doctest import DoctestModule

_ROOT = Path(__file__).parent
_LAYERS = ("worlds", "fields", "navigation", "arms", "envs")

#: The most the suite's compilation cache keeps, bytes.
CACHE_BYTES = 2 << 30

if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    # Set before anything imports JAX; the workers and subprocesses inherit it.
    _cache = _ROOT / ".pytest_cache" / "jax"
    _cache.mkdir(parents=True, exist_ok=True)
    os.environ["JAX_COMPILATION_CACHE_DIR"] = str(_cache)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_COMPILATION_CACHE_MAX_SIZE", str(CACHE_BYTES))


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
