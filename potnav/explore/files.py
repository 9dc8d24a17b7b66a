"""The page's world files: Save writes a regular file inside the out folder, atomically
(:func:`save_world`); Load reads any world file, no larger than the page computes, and a
refusal quotes nothing of the file (:func:`load_source`)."""

from __future__ import annotations

import ast
import os
import re
import stat
from pathlib import Path

from potnav import worlds
from potnav.explore.edits import check_size, world_size
from potnav.worlds.checks import ParameterError
from potnav.writers import Output, slug

__all__ = ["FileExists", "save_path", "save_world", "load_source"]


class FileExists(ParameterError):
    """A save would replace a file that is there (say so, and let the user choose)."""


def save_path(name: str, out_dir) -> Path:
    """Where :func:`save_world` writes the world named ``name``: ``<out_dir>/<slug>.json``."""
    name = str(name).strip()
    if not name:
        raise ParameterError("save: give the world a name")
    return Path(out_dir) / f"{slug(name)}.json"


def save_world(world: worlds.World, name: str, out_dir, overwrite: bool = False) -> Path:
    """Writes ``world`` renamed ``name`` as ``<out_dir>/<name>.json`` (a world file every
    command loads), creating the folder; returns the path. A regular file that is there is
    replaced only with ``overwrite`` (else :class:`FileExists`); anything else there (a
    symbolic link, a folder, a device) is refused: Save writes only a regular file inside
    ``out_dir``. The file is written beside and moved into place (:class:`writers.Output`),
    so a failed save (a full disk) leaves the file that was there as it was."""
    path = save_path(name, out_dir)
    name = str(name).strip()
    renamed = worlds.validate(world.replace(name=name), name)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as e:
        raise ParameterError(f"not saved: {path}: {e.strerror or e}") from None
    if mode is not None:
        if stat.S_ISLNK(mode):
            raise ParameterError(
                f"{path} is a symbolic link: not replaced (Save writes only regular files "
                "in the out folder)"
            )
        if not stat.S_ISREG(mode):
            raise ParameterError(f"{path} is not a regular file: not replaced")
        if not overwrite:
            raise FileExists(f"{path} exists")
    with Output(path.parent) as out:
        target = out / path.name
        worlds.save(renamed, target.staged)
    return path


#: A quoted span of a message: '...' or "..." (an id, a name, a line of the file).
_QUOTED = re.compile(r"'(?:[^'\\]|\\.)*'|\"(?:[^\"\\]|\\.)*\"")


def _file_text(source: str) -> str:
    """The text of ``source`` if it is a regular file (at most the readers' limit), else
    ``""``."""
    try:
        if not stat.S_ISREG(os.stat(source).st_mode):
            return ""
        with open(source, "rb") as f:
            return f.read(worlds.MAX_FILE_BYTES).decode("utf-8", "replace")
    except OSError:
        return ""


def _files_text(source: str, message: str) -> str:
    """The text of ``source`` and of every file that ``message`` names as ``path:`` (a file
    that ``source`` refers to, such as a ``.cfg``'s obstacles), beside it or as given."""
    texts = [_file_text(source)]
    folder = os.path.dirname(source)
    for name in set(re.findall(r"(\S+?):(?:\s|$)", message)) - {source}:
        for path in {name, os.path.join(folder, name)}:
            texts.append(_file_text(path))
    return "\n".join(texts)


def _unquoted(message: str, text: str) -> str:
    """``message`` with every quoted span that holds some of ``text`` (a file's content)
    replaced by '…' (a span shortened with '...' counts if any piece of it is in there;
    one that cannot be read back is replaced too)."""

    def hide(m):
        try:
            inner = str(ast.literal_eval(m.group(0)))
        except (ValueError, SyntaxError):
            return "'…'"
        pieces = [p for p in inner.split("...") if p]
        return "'…'" if any(p in text for p in pieces) else m.group(0)

    return _QUOTED.sub(hide, message)


def load_source(source: str) -> worlds.World:
    """A built-in name or a world file (any format :func:`worlds.resolve` reads), no larger
    than the page computes (:func:`check_size`). A refusal names the source as the user
    typed it and the problem, but quotes nothing of the file's own text (a name, an id, a
    line: shown as '…'): the page shows what it is told, and a file may hold what its owner
    would not show."""
    source = str(source).strip()
    if not source:
        raise ParameterError("load: give a built-in world name or a world file")
    try:
        world = worlds.resolve(source)
    except Exception as e:  # noqa: BLE001 - any refusal of the file, said without its text
        text = str(e) if isinstance(e, worlds.WorldError) else f"{type(e).__name__}: {e}"
        head = source + ": " if text.startswith(source + ": ") else ""
        body = _unquoted(text[len(head) :], _files_text(source, text))
        if not isinstance(e, worlds.WorldError):
            body = f"not read ({body})"
        raise worlds.WorldError((head or source + ": ") + body) from None
    check_size(*world_size(world), source)
    return world
