"""What every job shares: the world it is given, its random starts, its output, its field."""

from __future__ import annotations

import contextlib
import dataclasses

import numpy as np

from potnav import fields, worlds
from potnav import navigation as nav
from potnav.worlds.checks import ParameterError, one_of
from potnav.writers import Output

__all__ = [
    "MAX_SAMPLES",
    "START_MARGIN",
    "load_world",
    "random_starts",
    "writing",
    "worlds_table",
    "descent_paths",
    "minima_rows",
    "build_field",
    "check_kind_options",
    "field_summary",
    "kind_args",
    "shortest_lengths",
]

#: The most rows ``trajectory.csv`` may get (duration / ``sample_dt``).
MAX_SAMPLES = 10_000_000
#: The least clearance of a random start, metres.
START_MARGIN = 0.05


def load_world(world, start=None, goal=None) -> worlds.World:
    """A :class:`worlds.World` from a ``World``, a built-in name, a world file or
    ``"random:SEED"`` (:func:`worlds.resolve`), with its start and goal replaced when given
    (and the result validated)."""
    w = world if isinstance(world, worlds.World) else worlds.resolve(world)
    changes = {k: tuple(v) for k, v in (("start", start), ("goal", goal)) if v is not None}
    return worlds.validate(w.replace(**changes), f"{w.name} (start/goal)") if changes else w


def random_starts(
    world: worlds.World, n: int, seed: int, radius: float | None = None
) -> np.ndarray:
    """The world's start and ``n - 1`` seeded random free starts (within ``radius`` metres
    of it, or anywhere), each with the robot at least :data:`START_MARGIN` clear."""
    return worlds.sample_free(
        world,
        n,
        np.random.default_rng(seed),
        margin=START_MARGIN,
        include_start=True,
        radius=radius,
    )


def writing(out_dir):
    """The job's :class:`Output` (all files or none), or, without ``out_dir``, nothing to
    write into (``None``)."""
    return Output(out_dir) if out_dir is not None else contextlib.nullcontext()


def worlds_table() -> dict:
    """Every built-in world: name, number of obstacles, ``expect`` and description."""
    rows = []
    for name in worlds.names():
        w = worlds.load(name)
        rows.append(
            {
                "name": name,
                "obstacles": len(w.obstacles),
                "expect": w.expect,
                "description": w.description,
            }
        )
    return {"worlds": rows}


def descent_paths(field_, starts_, descent, config, key=None):
    """Paths (trimmed to their steps) and outcome names of a batch of descents."""
    r = nav.descend_batch(field_, starts_, descent, config, key)
    n, path, status = np.asarray(r.n_steps), np.asarray(r.path), np.asarray(r.status)
    return [path[i, : n[i] + 1] for i in range(len(n))], [nav.Status(int(s)).name for s in status]


def minima_rows(atlas):
    return [
        {
            "kind": p.kind,
            "x": float(p.position[0]),
            "y": float(p.position[1]),
            "potential": float(p.potential),
            "basin_fraction": float(p.basin_fraction),
            "eigenvalues": [float(e) for e in p.eigenvalues],
            "n_starts": int(p.n_starts),
            "gradient_norm": float(p.gradient_norm),
            "against": p.against,
        }
        for p in atlas.points
    ]


def build_field(
    world,
    *,
    kind: str | None = None,
    params: fields.FieldParams = fields.FieldParams(),
    spec: fields.FieldSpec = fields.FieldSpec(),
    kappa: float | None = None,
    grid_resolution: float | None = None,
):
    """The field of ``kind`` on ``world`` (see the module docstring): ``None`` is the
    additive field of ``params`` and ``spec``; ``"khatib"`` and ``"gnron"`` the same with
    that repulsion; the others take their own options and refuse ``params`` and ``spec``
    that are not the defaults (they would not be used)."""
    if kind is None:
        kind = spec.repulsive if spec.repulsive in fields.ADDITIVE_KINDS else None
        if kind is None:  # another registered repulsive form: the additive field itself
            if kappa is not None or grid_resolution is not None:
                one_of("build_field", "kind", kind, fields.KINDS)
            return fields.Field(world, params, spec)
    check_kind_options(kind, params=params, spec=spec, kappa=kappa, grid_resolution=grid_resolution)
    if kind in fields.ADDITIVE_KINDS:
        return fields.make_field(
            kind,
            world,
            params=params,
            spec=dataclasses.replace(spec, repulsive=kind),
            kappa=kappa,
            resolution=grid_resolution,
        )
    return fields.make_field(kind, world, kappa=kappa, resolution=grid_resolution)


def check_kind_options(
    kind: str,
    *,
    params: fields.FieldParams = fields.FieldParams(),
    spec: fields.FieldSpec = fields.FieldSpec(),
    kappa: float | None = None,
    grid_resolution: float | None = None,
) -> None:
    """:func:`build_field`'s refusals, without building: ``kind`` is one of
    :data:`fields.KINDS`, and an option of another kind is refused, not ignored (``params``
    and ``spec`` not the defaults for a kind that is not additive, ``kappa`` but for the
    navigation function, ``grid_resolution`` but for the grid kinds)."""
    from potnav.fields.kinds import OPTIONS

    one_of("build_field", "kind", kind, fields.KINDS)
    if kind not in fields.ADDITIVE_KINDS:
        for name, value, default in (
            ("params", params, fields.FieldParams()),
            ("spec", spec, fields.FieldSpec()),
        ):
            if value != default:
                raise ParameterError(
                    f"build_field.{name} must be the default for the {kind} "
                    f"field (it has its own options), got {value}"
                )
    for name, option, value in (
        ("kappa", "kappa", kappa),
        ("grid_resolution", "resolution", grid_resolution),
    ):
        if value is not None and option not in OPTIONS[kind]:
            raise ParameterError(
                f"build_field.{name} must be None for the {kind} field "
                f"(its options: {', '.join(OPTIONS[kind])}), got {value!r}"
            )


def field_summary(f) -> dict:
    """What a summary says of its field: its kind and that kind's numbers."""
    out = {"kind": f.kind}
    if isinstance(f, fields.NavigationFunction):
        out["kappa"] = float(np.max(np.asarray(f.params.kappa)))
    elif isinstance(f, fields.GridField):
        out.update(resolution=f.spec.resolution, build_seconds=f.build_seconds, flat_nodes=f.n_flat)
    return out


def kind_args(kind, kappa, grid_resolution, params, spec):
    return dict(kind=kind, params=params, spec=spec, kappa=kappa, grid_resolution=grid_resolution)


def shortest_lengths(world, pts) -> np.ndarray:
    """The exact any-angle shortest path lengths (:func:`worlds.shortest_path`: feasible,
    and at most a few parts in 10^4 above the exact) from ``pts`` to the world's goal, inf
    where none joins them (one visibility graph for all of them)."""
    graph = worlds.VisibilityGraph(world)
    return np.array([graph.shortest_path(p).length for p in np.asarray(pts, float)])
