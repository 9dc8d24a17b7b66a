"""Writing a command's files: all of them or none (a staging folder), CSV, JSON, figures."""

from __future__ import annotations

import csv
import json
import math
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from potnav.worlds.checks import ParameterError

__all__ = ["Output", "Target", "write_csv", "write_json", "save_figure", "jsonable", "slug"]


class Target(str):
    """The final path of an output file (what summaries report), with ``staged``: where it
    is written until the whole job has succeeded."""

    staged: Path


class Output:
    """The output folder of a job. Files are written into a staging folder inside it and
    moved into place only when the whole job has succeeded (:meth:`commit`); on any failure
    (:meth:`discard`) nothing is left behind, not even a folder made for it. As a context
    manager it commits on success and discards on an exception.

    ``out / name`` gives the :class:`Target` of a file; names are file names, never paths
    (a name with a separator would be a way out of the folder).
    """

    def __init__(self, path):
        path = os.fspath(path)
        if not path or not path.strip():
            raise ParameterError("out_dir must name a folder, got ''")
        self.dir = Path(os.path.normpath(path))  # lexically: 'new/../out' is 'out'
        self._made = []  # folders this job made, deepest last
        try:
            missing, p = [], Path(os.path.abspath(self.dir))
            while not p.exists():
                missing.append(p)
                if p.parent == p:
                    break
                p = p.parent
            if p.exists() and not p.is_dir():
                raise ParameterError(
                    f"cannot use output folder {path!r}: {str(p)!r} is not a folder"
                )
            for d in reversed(missing):
                d.mkdir()
                self._made.append(d)
            if not os.access(self.dir, os.W_OK | os.X_OK):
                raise ParameterError(f"output folder {path!r} is not writable")
            self._stage = Path(tempfile.mkdtemp(prefix=".potnav-partial-", dir=self.dir))
        except OSError as e:
            self._remove_made()
            raise ParameterError(f"cannot create output folder {path!r}: {e.strerror or e}") from e
        except ParameterError:
            self._remove_made()
            raise
        self._names: list[str] = []

    def __truediv__(self, name: str) -> Target:
        if os.sep in name or (os.altsep and os.altsep in name) or name in ("", ".", ".."):
            raise ValueError(f"output file name {name!r} is not a plain file name")
        final = self.dir / name
        if final.exists() and not final.is_file():
            raise ParameterError(f"cannot write {str(final)!r}: it exists and is not a file")
        target = Target(str(final))
        target.staged = self._stage / name
        self._names.append(name)
        return target

    def commit(self) -> None:
        try:
            for name in self._names:
                staged = self._stage / name
                if staged.exists():
                    os.replace(staged, self.dir / name)
        except OSError as e:
            raise ParameterError(f"cannot write into {str(self.dir)!r}: {e.strerror or e}") from e
        finally:
            shutil.rmtree(self._stage, ignore_errors=True)

    def discard(self) -> None:
        shutil.rmtree(self._stage, ignore_errors=True)
        self._remove_made()

    def _remove_made(self) -> None:
        for d in reversed(self._made):
            try:
                d.rmdir()
            except OSError:
                break

    def __enter__(self) -> Output:
        return self

    def __exit__(self, kind, value, tb) -> None:
        if kind is None:
            self.commit()
        else:
            self.discard()


def slug(name: str) -> str:
    """A world name as part of a file name: letters, digits, '.', '-' and '_' only."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "world"


def write_csv(path: Target, header, rows) -> str:
    with open(path.staged, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    return str(path)


def jsonable(x):
    """NumPy to Python, NaN and inf to None (JSON has no NaN)."""
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def write_json(path: Target, summary) -> str:
    path.staged.write_text(json.dumps(jsonable(summary), indent=1) + "\n")
    return str(path)


def save_figure(fig, out: Output, stem: str, svg: bool = False, dpi: int = 100) -> list[str]:
    """``stem.png`` (and ``stem.svg``) in ``out``; closes the figure."""
    import matplotlib.pyplot as plt

    files = []
    for ext in ["png"] + (["svg"] if svg else []):
        path = out / f"{stem}.{ext}"
        fig.savefig(path.staged, dpi=dpi, bbox_inches="tight")
        files.append(str(path))
    plt.close(fig)
    return files
