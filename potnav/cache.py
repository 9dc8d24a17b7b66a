"""JAX's persistent compilation cache, for the CLI and the pipeline's jobs.

A compiled program is kept on disk, keyed by JAX (a hash of the program, the compile
options, the JAX and jaxlib versions, the XLA flags and the device), so that the next
process that needs it loads it in milliseconds instead of compiling it for seconds. A
cache hit loads the very executable that was compiled, so no result depends on it; an
entry that cannot be read (truncated, corrupt) is reported by JAX as a warning and the
program is compiled again.

Where it lives: ``$XDG_CACHE_HOME/potnav/jax`` (``~/.cache/potnav/jax`` when
``XDG_CACHE_HOME`` is unset). ``POTNAV_CACHE`` names another folder, or turns the cache off
(``POTNAV_CACHE=off``); ``JAX_COMPILATION_CACHE_DIR``, JAX's own setting, wins over both.
Clear it with ``potnav cache --clear`` (or delete the folder).

The library's layers never write a cache. The CLI and every job of :mod:`potnav.pipeline`
call :func:`enable_cache`; a notebook opts in with one line, before its first compile::

    import potnav.cache; potnav.cache.enable_cache()
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import sys
import tempfile
from pathlib import Path

__all__ = [
    "cache_dir",
    "enable_cache",
    "cache_size",
    "clear_cache",
    "compiles",
    "ENV",
    "OFF",
    "MIN_COMPILE_SECONDS",
    "MAX_BYTES",
    "MIN_FREE_BYTES",
]

#: The environment variable that names the cache's folder, or turns it off.
ENV = "POTNAV_CACHE"
#: Values of :data:`ENV` that turn the cache off.
OFF = ("off", "0", "no", "false", "none")
#: Programs that took at least this long to compile are kept: all of them (JAX's default,
#: 1 s, would drop most of the field's programs and every small one, which add up).
MIN_COMPILE_SECONDS = 0.0
#: The most the cache keeps, bytes: the least recently used entries go first (JAX's LRU
#: eviction, with a file lock shared by concurrent processes).
MAX_BYTES = 1 << 30
#: Below this much free space on the cache's disk, the cache is off.
MIN_FREE_BYTES = 64 << 20

_enabled: Path | None = None
_tried = False


def cache_dir() -> Path | None:
    """The folder the cache uses: ``JAX_COMPILATION_CACHE_DIR``, else ``POTNAV_CACHE``,
    else ``$XDG_CACHE_HOME/potnav/jax`` (default ``~/.cache/potnav/jax``); ``None`` when
    ``POTNAV_CACHE`` turns it off."""
    own = os.environ.get("JAX_COMPILATION_CACHE_DIR")
    if own:
        return Path(own).expanduser()
    chosen = os.environ.get(ENV, "").strip()  # (empty: unset)
    if chosen.lower() in OFF:
        return None
    if chosen:
        return Path(chosen).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "potnav" / "jax"


def _unusable(path: Path) -> str | None:
    """Why ``path`` cannot hold the cache (``None``: it can)."""
    if path.exists() and not path.is_dir():
        return f"{path} is not a folder"
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-"):
            pass
    except OSError as e:
        return f"{path} is not writable ({e.strerror or e})"
    free = shutil.disk_usage(path).free
    if free < MIN_FREE_BYTES:
        return f"the disk of {path} is full ({free >> 20} MiB free)"
    return None


def enable_cache(path: str | os.PathLike | None = None, *, quiet: bool = False) -> Path | None:
    """Turns JAX's persistent compilation cache on, in ``path`` (default
    :func:`cache_dir`), for programs that take at least :data:`MIN_COMPILE_SECONDS` to
    compile. Call it before the first compile; once on, a second call changes nothing.

    A folder that is a file, is not writable or is on a full disk leaves the cache off,
    with a one-line message on stderr (unless ``quiet``): the caller runs on, uncached.

    Returns:
      The folder in use, or ``None`` when the cache is off.
    """
    global _enabled, _tried
    if _enabled is not None or (_tried and path is None):
        return _enabled
    _tried = True
    folder = Path(path).expanduser() if path is not None else cache_dir()
    if folder is None:
        return None
    why = _unusable(folder)
    if why is not None:
        if not quiet:
            print(f"potnav: the compilation cache is off: {why}", file=sys.stderr)
        return None
    import jax

    jax.config.update("jax_compilation_cache_dir", str(folder))
    if "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS" not in os.environ:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    if "JAX_COMPILATION_CACHE_MAX_SIZE" not in os.environ:
        jax.config.update("jax_compilation_cache_max_size", MAX_BYTES)
    _enabled = folder
    return folder


def _entries(folder: Path | None) -> list[Path]:
    """JAX's files in ``folder``: ``<key>-cache`` (an executable) and ``<key>-atime`` (its
    last use, for eviction); nothing else there is the cache's."""
    if folder is None or not folder.is_dir():
        return []
    return [f for f in folder.iterdir() if f.is_file() and f.name.endswith(("-cache", "-atime"))]


def cache_size(path: str | os.PathLike | None = None) -> tuple[int, int]:
    """``(entries, bytes)`` of the cache in ``path`` (default :func:`cache_dir`)."""
    files = _entries(Path(path) if path is not None else cache_dir())
    return sum(f.name.endswith("-cache") for f in files), sum(f.stat().st_size for f in files)


def clear_cache(path: str | os.PathLike | None = None) -> int:
    """Deletes the cache's entries in ``path`` (default :func:`cache_dir`), and nothing
    else of the folder; returns how many bytes were freed."""
    files = _entries(Path(path) if path is not None else cache_dir())
    size = sum(f.stat().st_size for f in files)
    for f in files:
        f.unlink(missing_ok=True)
    return size


@contextlib.contextmanager
def compiles():
    """The programs compiled in the block, by name (``jit(f)``), from JAX's compile log:
    ``with compiles() as names: ...``. A program counts when it is traced and lowered,
    whether XLA then compiles it or loads it from the persistent cache."""
    import jax

    names: list[str] = []

    class Catch(logging.Handler):
        def emit(self, record):
            text = record.getMessage()
            if text.startswith("Compiling "):
                names.append(text.split()[1])

    handler = Catch(logging.DEBUG)
    logger = logging.getLogger("jax")
    logger.addHandler(handler)
    try:
        with jax.log_compiles():
            yield names
    finally:
        logger.removeHandler(handler)
