"""One way to name a world: :func:`resolve` takes every form a user or a file may give."""

from __future__ import annotations

import os

from potnav.worlds.checks import ParameterError
from potnav.worlds.generate import KINDS, random_world
from potnav.worlds.io import load
from potnav.worlds.maps import map_world
from potnav.worlds.model import World
from potnav.worlds.ompl_cfg import read_cfg
from potnav.worlds.polymaps import read_poly

__all__ = ["resolve", "RANDOM_OBSTACLES"]

#: Obstacles of a ``"random:SEED"`` world (of every kind in :data:`worlds.generate.KINDS`).
RANDOM_OBSTACLES = 12


def resolve(source) -> World:
    """A validated :class:`World` from a ``World``, a built-in name, a world file path (a
    JSON or GeoJSON world, a MovingAI ``.map``, a Shortest Path Lab ``.poly`` or an OMPL.app
    ``.cfg``, each with its defaults), or ``"random:SEED"`` (a seeded
    :func:`worlds.random_world` of :data:`RANDOM_OBSTACLES` obstacles of every kind).

    >>> from potnav import worlds
    >>> worlds.resolve("random:3").name, worlds.resolve("u_trap").expect
    ('random_3', 'local_minimum')
    """
    if isinstance(source, World):
        return load(source)
    if isinstance(source, str) and source.startswith("random:"):
        try:
            seed = int(source.split(":", 1)[1])
        except ValueError:
            raise ParameterError(
                f"world {source!r}: a random world is 'random:SEED' with an integer SEED"
            ) from None
        return random_world(seed, n_obstacles=RANDOM_OBSTACLES, kinds=KINDS)
    if isinstance(source, (str, os.PathLike)):
        suffix = os.fspath(source).rsplit(".", 1)[-1].lower() if "." in os.fspath(source) else ""
        reader = {"map": map_world, "poly": read_poly, "cfg": read_cfg}.get(suffix, load)
        return reader(source)
    raise ParameterError(
        f"world must be a worlds.World, a name, a path or 'random:SEED', "
        f"got {type(source).__name__}"
    )
