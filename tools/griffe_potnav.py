"""A Griffe extension for the docs (mkdocs.yml: ``extensions: [tools/griffe_potnav.py]``).

The layers' folders sit at the repository's top level and install under ``potnav``
(setuptools' package-dir: ``worlds/`` is ``potnav.worlds``), which Griffe's static loader
cannot follow: it finds ``potnav/`` and looks for ``potnav/worlds/``. When ``potnav`` has
been loaded, this loads each layer from where Python imports it and attaches it as
``potnav.<layer>`` (nothing is imported but ``potnav`` itself, which holds no code).

It also makes ``potnav.pipeline``'s jobs (``plan = _cached(_plan.plan)``, a wrapper made by
``functools.wraps``) aliases of the functions they wrap, whose signature and docstring they
carry at run time. In the docstrings it shows Sphinx roles (``:func:`descend```) as code,
since Markdown has none, and fences the doctests that stand outside an ``Examples:``
section as ``pycon`` code (Markdown would read ``>>>`` as a quote, ``a["b"]["c"]`` as a link).
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path
from typing import Any

import griffe

LAYERS = ("worlds", "fields", "navigation", "arms", "envs")
_WRAPPED = re.compile(r"^_cached\((\w+)\.(\w+)\)$")
_ROLE = re.compile(r":(?:py:)?(?:mod|func|class|meth|attr|data|obj|exc|const):`~?([^`]+)`")


class PotnavLayers(griffe.Extension):
    """Attaches the layers' folders to ``potnav`` and turns Sphinx roles into code."""

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        if pkg.path != "potnav":
            return
        for layer in LAYERS:
            if layer in pkg.members:  # an installed wheel: the layer is under potnav/
                continue
            spec = importlib.util.find_spec(f"potnav.{layer}")
            if spec is None or spec.origin is None:
                continue
            module = loader._load_module(layer, Path(spec.origin), parent=pkg)
            pkg.set_member(layer, module)
            loader.expand_exports(module)
            loader.expand_wildcards(module, external=False)
        if "pipeline" in pkg.members:
            _unwrap_jobs(pkg["pipeline"])

    # Griffe 1 calls the same hook on_package_loaded (it runs once: a second call finds
    # the layers attached and the jobs unwrapped).
    on_package_loaded = on_package

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        _strip_roles(obj)


def _unwrap_jobs(module: griffe.Module) -> None:
    for name, member in list(module.members.items()):
        if member.is_alias or not member.is_attribute:
            continue
        found = _WRAPPED.match(str(member.value))
        if found is None or found[1] not in module.members:
            continue
        source = module.members[found[1]]  # ``from potnav.jobs import plan as _plan``
        target = source.target_path if source.is_alias else source.path
        module.set_member(name, griffe.Alias(name, f"{target}.{found[2]}", parent=module))


def _strip_roles(obj: griffe.Object) -> None:
    if obj.docstring is not None:
        obj.docstring.value = _fence_doctests(_ROLE.sub(r"`\1`", obj.docstring.value))


def _fence_doctests(text: str) -> str:
    """``text`` with each run of doctest lines (from a ``>>>`` line to the next blank line)
    in a fenced ``pycon`` block, except in ``Examples:`` sections (Griffe renders those) and
    in fenced blocks."""
    out: list[str] = []
    examples: int | None = None  # the indent of the Examples: header we are under
    fence = doctest = False
    indent = ""
    for line in text.splitlines():
        stripped = line.lstrip()
        depth = len(line) - len(stripped)
        if doctest and not stripped:
            out.append(f"{indent}```")
            doctest = False
        if stripped and examples is not None and depth <= examples:
            examples = None
        if stripped.startswith("```"):
            fence = not fence
        elif not fence and not doctest and stripped.rstrip(":") in ("Examples", "Example"):
            examples = depth
        elif not fence and not doctest and examples is None and stripped.startswith(">>>"):
            indent = line[:depth]
            out.append(f"{indent}```pycon")
            doctest = True
        out.append(line)
    if doctest:
        out.append(f"{indent}```")
    return "\n".join(out)
