"""The field kinds side by side on one world, and the navigation function's kappa sweep."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from potnav import fields, figures, worlds
from potnav import navigation as nav
from potnav.jobs.common import (
    START_MARGIN,
    build_field,
    field_summary,
    load_world,
    shortest_lengths,
    writing,
)
from potnav.worlds.checks import ParameterError, integer, one_of
from potnav.writers import save_figure, slug, write_csv, write_json

__all__ = ["compare", "compare_kind", "kappa_sweep", "COMPARE_DESCENT", "COMPARE_CONFIG"]

#: The descent that :func:`compare` gives every field: steps of a fixed length (the fields'
#: gradients differ in scale by orders of magnitude; a normalised step compares their
#: directions), the safeguard on.
COMPARE_DESCENT = nav.DescentParams(step_size=0.02)
COMPARE_CONFIG = nav.DescentConfig(method="normalised", max_steps=4000)


def compare_kind(
    world, kind, kappa, grid_resolution, pts, descent, config, atlas_resolution, shortest
):
    """One row of :func:`compare`, and the field and descents for the figure."""
    t0 = time.perf_counter()
    f = build_field(
        world,
        kind=kind,
        kappa=kappa if kind == "navigation" else None,
        grid_resolution=grid_resolution if kind in fields.GRID_KINDS else None,
    )
    build = time.perf_counter() - t0
    atlas = nav.find_minima(f, resolution=atlas_resolution)
    t0 = time.perf_counter()
    r = nav.descend_batch(f, pts, descent, config)
    status = np.asarray(r.status)
    descend_seconds = time.perf_counter() - t0
    ok = status == nav.Status.REACHED
    # A descent that reached the goal stopped within its tolerance: the whole way is its
    # path and the straight step from there to the goal.
    rest = np.linalg.norm(np.asarray(r.final_position, float) - np.asarray(world.goal), axis=1)
    length = np.asarray(r.path_length, float) + rest
    ref = shortest[ok]
    good = np.isfinite(ref) & (ref > 0)
    ratio = length[ok][good] / ref[good]
    row = {
        "field": kind,
        "local_minima": len(atlas.of_kind("local_minimum")),
        "saddles": len(atlas.of_kind("saddle")),
        "stalls": len(atlas.of_kind("stall")),
        "success_rate": float(ok.mean()),
        "outcomes": {st.name.lower(): int(np.sum(status == st)) for st in nav.Status},
        "mean_path_ratio": float(ratio.mean()) if len(ratio) else float("nan"),
        "build_seconds": build,
        "descent_seconds": descend_seconds,
        **{k: v for k, v in field_summary(f).items() if k != "kind"},
    }
    return row, f, r


def compare(
    world,
    *,
    kinds=fields.KINDS,
    starts: int = 256,
    seed: int = 0,
    kappa: float | None = None,
    grid_resolution: float | None = None,
    descent: nav.DescentParams = COMPARE_DESCENT,
    config: nav.DescentConfig = COMPARE_CONFIG,
    atlas_resolution: int = 31,
    paths: int = 12,
    out_dir=None,
    svg: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Every field kind on one world, side by side: the local minima the atlas finds, the
    success rate of descents from ``starts`` seeded free starts, their mean path length
    relative to the exact any-angle shortest path's (:func:`worlds.shortest_path`), and the build and descent times (wall clock, compilation included); writes
    ``compare.csv``, ``compare.json`` and ``compare_<world>.png`` (every field with ``paths``
    of the descents). ``progress(done, total)`` hears of each kind as it is done."""
    world = load_world(world)
    kinds = tuple(kinds)
    if not kinds:
        raise ParameterError("compare.kinds must name at least one of fields.KINDS, got ()")
    for k in kinds:
        one_of("compare", "kinds", k, fields.KINDS)
    if kappa is not None and "navigation" not in kinds:
        raise ParameterError(
            f"compare.kappa is for the navigation field, which kinds {kinds} does not include"
        )
    if grid_resolution is not None and not set(kinds) & set(fields.GRID_KINDS):
        raise ParameterError(
            f"compare.grid_resolution is for the grid fields, which kinds {kinds} does not include"
        )
    n = integer("compare", "starts", starts, 1, 100_000)
    paths = integer("compare", "paths", paths, 0, n)
    pts = worlds.sample_free(world, n, np.random.default_rng(seed), margin=START_MARGIN)
    try:
        shortest = shortest_lengths(world, pts)
        no_exact = None
    except ParameterError as e:  # too many corners for the visibility graph: no ratio
        shortest, no_exact = np.full(len(pts), np.nan), str(e)
    config = dataclasses.replace(config, escapes=0)
    with writing(out_dir) as out:
        rows, drawn = [], []
        for i, kind in enumerate(kinds):
            row, f, r = compare_kind(
                world,
                kind,
                kappa,
                grid_resolution,
                pts,
                descent,
                config,
                atlas_resolution,
                shortest,
            )
            rows.append(row)
            drawn.append((kind, f, r))
            if progress is not None:
                progress(i + 1, len(kinds))
        summary = {
            "world": world.name,
            "starts": n,
            "seed": seed,
            "method": config.method,
            "step_size": float(descent.step_size),
            "max_steps": config.max_steps,
            "reference": "exact any-angle (worlds.shortest_path)",
            "fields": rows,
        }
        if no_exact is not None:
            summary["no_shortest_path"] = no_exact
        if not out:
            summary["files"] = []
            return summary
        cols = [
            "field",
            "local_minima",
            "saddles",
            "stalls",
            "success_rate",
            "mean_path_ratio",
            "build_seconds",
            "descent_seconds",
        ]
        files = [write_csv(out / "compare.csv", cols, [[r[c] for c in cols] for r in rows])]
        files += save_figure(
            figures.compare_figure(world, drawn, rows, paths),
            out,
            f"compare_{slug(world.name)}",
            svg,
        )
        summary["files"] = files + [write_json(out / "compare.json", dict(summary, files=files))]
    return summary


def kappa_sweep(
    world="sphere_world", kappas=(1, 2, 3, 4, 5, 6, 8, 10, 12, 16), resolution: int = 31
) -> dict:
    """The minima atlas of the navigation function for every ``kappa``: the local minima
    and the share of grid starts that reach the goal, and the smallest kappa from which on
    the atlas finds no spurious minimum and every free start reaches the goal."""
    world = load_world(world)
    rows = []
    for k in kappas:
        atlas = nav.find_minima(
            fields.navigation_function(world, kappa=float(k)), resolution=resolution
        )
        free = atlas.free
        rows.append(
            {
                "kappa": float(k),
                "local_minima": len(atlas.of_kind("local_minimum")),
                "saddles": len(atlas.of_kind("saddle")),
                "stalls": len(atlas.of_kind("stall")),
                "reached": float(np.mean(atlas.status[free] == nav.Status.REACHED)),
            }
        )
    clean = [r["local_minima"] == 0 and r["reached"] == 1.0 for r in rows]
    threshold = next((rows[i]["kappa"] for i in range(len(rows)) if all(clean[i:])), None)
    return {"world": world.name, "resolution": resolution, "rows": rows, "threshold": threshold}
