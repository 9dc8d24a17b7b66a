"""Resumable sweeps: each finished chunk on disk, and a manifest that fingerprints the inputs.

A checkpoint directory holds ``manifest.json`` and one file per finished chunk,
``chunk-000017.npz``:

* The manifest names what the sweep was run on, one SHA-256 digest per input (the world,
  the field, the descent parameters and configuration, the starts, both axes, the key, the
  dtype) and the chunking (``chunk_size``, ``members``). A sweep started on a directory
  whose manifest differs is refused, with the inputs that differ named: results of other
  inputs are never mixed in.
* A chunk file holds the chunk's ``status``, ``n_steps``, ``path_length`` and
  ``min_clearance`` and one digest over the manifest's own digest (the sweep's identity),
  the chunk's index and those arrays: a chunk of another sweep, or of another index of this
  one (copied, renamed, swapped), fails it as a damaged chunk does. It is written to a
  temporary file in the same directory, flushed to disk and renamed into place
  (``os.replace``, atomic), so a sweep killed at any moment leaves each chunk either
  complete or absent; a stray temporary file is ignored. A chunk whose file cannot be read,
  has the wrong shapes or fails its digest is reported (a ``CheckpointWarning``) and
  computed again, never used.
* The manifest is created once, without overwriting (``os.link`` of a finished temporary
  file), so of two sweeps started together on one empty directory one writes it and the
  other finds it and is refused if its inputs differ. While a sweep runs it holds an
  exclusive lock (``flock``) on ``lock-<process>``: a second sweep on the same directory
  from the same process index is refused until the first ends, so two writers never
  interleave their chunks (the processes of one distributed sweep each hold their own).
"""

from __future__ import annotations

import fcntl
import hashlib
import io
import json
import os
import tempfile
import warnings
import zipfile
from pathlib import Path

import jax
import numpy as np

from potnav.worlds.checks import ParameterError

__all__ = ["Checkpoint", "CheckpointWarning", "fingerprint", "digest", "RESULTS"]

FORMAT = 2
#: The arrays a chunk file holds, and their dtypes.
RESULTS = (
    ("status", np.int32),
    ("n_steps", np.int32),
    ("path_length", np.float64),
    ("min_clearance", np.float64),
)


class CheckpointWarning(UserWarning):
    """A chunk file that could not be used (and is computed again)."""


def digest(*items) -> str:
    """SHA-256 of a sequence of arrays, strings and numbers (dtype and shape included)."""
    h = hashlib.sha256()
    for x in items:
        if isinstance(x, str):
            h.update(b"s" + x.encode() + b"\0")
            continue
        a = np.ascontiguousarray(np.asarray(x))
        h.update(f"a{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _tree_digest(tree) -> str:
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    return digest(str(treedef), *leaves)


def fingerprint(field, starts, step_sizes, values, params, config, keys, dtype) -> dict:
    """The digest of every input of a sweep, by name."""
    flat, treedef = jax.tree_util.tree_flatten_with_path(field)
    world = [leaf for path, leaf in flat if jax.tree_util.keystr(path).startswith(".world")]
    rest = [leaf for path, leaf in flat if not jax.tree_util.keystr(path).startswith(".world")]
    return {
        "world": digest(*world),
        "field": digest(type(field).__name__, str(treedef), *rest),
        "params": _tree_digest(params),
        "config": digest(repr(config)),
        "starts": digest(starts),
        "step_sizes": digest(step_sizes),
        "values": digest(values),
        "key": digest("unused") if keys is None else digest(keys),
        "dtype": digest(np.dtype(dtype).name),
    }


def _write_atomic(path: Path, data: bytes, replace: bool = True):
    """Writes ``data`` to a temporary file beside ``path``, flushed to disk, then puts it in
    place at once: over any old file (``replace``), or only if there is none (``os.link``:
    then an existing file, another writer's, is left as it is)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if replace:
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)
            except FileExistsError:
                pass
    finally:
        try:
            os.unlink(tmp)
        except FileNotFoundError:  # (replaced into place)
            pass


class Checkpoint:
    """A sweep's checkpoint directory (see the module docstring).

    Args:
      directory: the directory (created if missing).
      inputs: :func:`fingerprint` of the sweep.
      chunk_size, members: the chunking: chunk ``k`` holds members
        ``[k * chunk_size, min((k + 1) * chunk_size, members))``.
    """

    def __init__(self, directory, inputs: dict, chunk_size: int, members: int, process: int = 0):
        self.directory = Path(directory)
        if str(directory) == "":
            raise ParameterError("sweep: checkpoint '' is not a directory; name one")
        self.chunk_size, self.members = int(chunk_size), int(members)
        manifest = {
            "format": FORMAT,
            "what": "potnav sweep",
            "inputs": inputs,
            "chunk_size": self.chunk_size,
            "members": self.members,
        }
        path = self.directory / "manifest.json"
        self._lock = None
        try:
            if self.directory.exists() and not self.directory.is_dir():
                raise NotADirectoryError("it is not a directory")
            self.directory.mkdir(parents=True, exist_ok=True)
            self._lock = self._acquire(self.directory / f"lock-{int(process)}")
            if not path.exists():  # never replaces a manifest another sweep wrote
                _write_atomic(
                    path,
                    (json.dumps(manifest, indent=1, sort_keys=True) + "\n").encode(),
                    replace=False,
                )
        except OSError as e:
            self.close()
            why = e.strerror or str(e)
            raise ParameterError(
                f"sweep: checkpoint {str(self.directory)!r} cannot be used "
                f"({why.lower() if why else e}); choose a directory that "
                "can be written"
            ) from None
        try:
            self._check(path, manifest)
        except BaseException:
            self.close()
            raise
        #: Binds every chunk to this sweep: the digest of the manifest as written.
        self.identity = digest(json.dumps(manifest, sort_keys=True))

    def _acquire(self, path: Path):
        f = open(path, "a+")
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.close()
            raise ParameterError(
                f"sweep: checkpoint {str(self.directory)!r} is in use by "
                "another sweep (it holds its lock); wait for it to end, or "
                "choose another directory"
            ) from None
        return f

    def close(self):
        """Releases the directory's lock (the sweep calls it when it ends)."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _check(self, path: Path, manifest: dict):
        try:
            old = json.loads(path.read_text())
            if not isinstance(old, dict):
                raise ValueError("not a JSON object")
        except (OSError, ValueError) as e:
            raise ParameterError(
                f"sweep: checkpoint {str(path)!r} is not a manifest a sweep "
                f"wrote ({e}); choose another directory"
            ) from e
        if old.get("format") != FORMAT or old.get("what") != manifest["what"]:
            raise ParameterError(
                f"sweep: checkpoint {str(path)!r} is not a manifest of this "
                f"version's sweeps (format {old.get('format')!r}); choose "
                "another directory"
            )
        inputs = old.get("inputs") if isinstance(old.get("inputs"), dict) else {}
        differ = [k for k in manifest["inputs"] if inputs.get(k) != manifest["inputs"][k]]
        differ += [k for k in ("chunk_size", "members") if old.get(k) != manifest[k]]
        if differ:
            raise ParameterError(
                f"sweep: checkpoint {str(self.directory)!r} holds a sweep of other inputs: "
                f"{', '.join(differ)} differ{'s' if len(differ) == 1 else ''}; rerun with the "
                "same inputs to resume, or choose another directory"
            )

    def _chunk_digest(self, k: int, arrays: dict) -> str:
        return digest(self.identity, f"chunk {int(k)}", *(arrays[name] for name, _ in RESULTS))

    def path(self, k: int) -> Path:
        return self.directory / f"chunk-{k:06d}.npz"

    def _size(self, k: int) -> int:
        return min(self.chunk_size, self.members - k * self.chunk_size)

    def load(self, k: int):
        """Chunk ``k``'s results (a dict of arrays), or ``None`` if it is not done or its
        file is unusable (then a :class:`CheckpointWarning` says why)."""
        path = self.path(k)
        if not path.exists():
            return None
        try:
            with np.load(io.BytesIO(path.read_bytes()), allow_pickle=False) as z:
                arrays = {name: z[name] for name, _ in RESULTS}
                stored = str(z["digest"])
            n = self._size(k)
            for name, dtype in RESULTS:
                if arrays[name].shape != (n,) or arrays[name].dtype != dtype:
                    raise ValueError(
                        f"{name} has shape {arrays[name].shape} and dtype "
                        f"{arrays[name].dtype}, not ({n},) {np.dtype(dtype).name}"
                    )
            if stored != self._chunk_digest(k, arrays):
                raise ValueError(
                    "its contents do not match their digest: damaged, or a "
                    "chunk of another sweep or of another index"
                )
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
            warnings.warn(
                f"sweep: checkpoint chunk {str(path)!r} is unusable ({e}); computing it again",
                CheckpointWarning,
                stacklevel=3,
            )
            return None
        return arrays

    def save(self, k: int, arrays: dict):
        """Writes chunk ``k`` (atomically)."""
        arrays = {name: np.ascontiguousarray(arrays[name], dtype) for name, dtype in RESULTS}
        buf = io.BytesIO()
        np.savez(buf, digest=np.asarray(self._chunk_digest(k, arrays)), **arrays)
        _write_atomic(self.path(k), buf.getvalue())
