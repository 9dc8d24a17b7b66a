"""A package's names, loaded from their modules on first use (PEP 562), so that importing
the package costs nothing until a name is used: ``potnav --help`` loads no JAX."""

from __future__ import annotations

import importlib

__all__ = ["lazy_names"]


def lazy_names(package: str, modules: dict[str, tuple[str, ...]], namespace: dict):
    """``(__getattr__, __dir__, __all__)`` for ``package``, whose names are those of
    ``modules`` (a submodule's name, relative to the package, to the names it exports).
    A name is imported from its module on first use and kept in ``namespace`` (the
    package's globals), so that it is a plain attribute from then on."""
    where = {name: module for module, names in modules.items() for name in names}

    def __getattr__(name):
        module = where.get(name)
        if module is None:
            if name in modules:  # a submodule itself
                return importlib.import_module(f"{package}.{name}")
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        namespace[name] = value
        return value

    def __dir__():
        return sorted(set(namespace) | set(where))

    return __getattr__, __dir__, list(where)
