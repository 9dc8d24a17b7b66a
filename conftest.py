"""Settings of a test run, shared by every process it starts.

Most of the suite's time is XLA compiling descents, and the same programs are compiled by
both xdist workers and again by the CLI subprocesses the tests start. One persistent JAX
compilation cache per run, in a temporary directory that the run removes at its end, lets
each program compile once per run. A cache hit loads the same executable, so no result
depends on it; a fresh clone starts cold, as CI does. ``JAX_COMPILATION_CACHE_DIR`` set by
the caller is left alone (and kept).
"""

from __future__ import annotations

import os
import shutil
import tempfile

_OWNED = None
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    # Set before anything imports JAX; the workers and subprocesses inherit it.
    _OWNED = tempfile.mkdtemp(prefix="potnav-jax-cache-")
    os.environ["JAX_COMPILATION_CACHE_DIR"] = _OWNED


def pytest_unconfigure(config):
    if _OWNED is not None and os.environ.get("JAX_COMPILATION_CACHE_DIR") == _OWNED:
        shutil.rmtree(_OWNED, ignore_errors=True)
