"""Compiling once: traced settings and canonical shapes share programs, the CLI's light
commands load no JAX, and the persistent compilation cache is safe to use and to break."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from potnav import cache, fields, worlds
from potnav import navigation as nav
from potnav.cache import compiles
from potnav.fields.buckets import bucket

HEAVY = ("jax", "matplotlib", "ompl", "toppra")


def test_buckets_are_few_and_close():
    """Every size has a bucket at most 1.5 times larger (beyond the floor), two buckets per
    doubling, and a bucket is its own bucket."""
    sizes = np.arange(1, 5000)
    b = np.array([bucket(n) for n in sizes])
    assert np.all(b >= sizes) and np.all(b[sizes > 1] <= 1.5 * sizes[sizes > 1])
    assert all(bucket(int(v)) == v for v in set(b.tolist()))
    assert len(set(b.tolist())) == 2 * 12 + 1
    assert bucket(100, 32) == bucket(120, 32) == 128 and bucket(1, 32) == 32


def test_one_bucket_of_worlds_sizes_and_step_counts_compiles_each_program_once():
    """The canonical descent, sweep and field calls on `corridor`, then again on
    `narrow_gap` (another world of the same bucket), with 100 starts then 120, 300 steps
    then 500, and field grids of 100 then 110 points a side: the second round compiles
    nothing."""
    a, b = worlds.load("corridor"), worlds.load("narrow_gap")
    assert fields.compile_world(a).edge_a.shape == fields.compile_world(b).edge_a.shape

    def round_(world, n, steps, resolution):
        field = fields.Field(world)
        starts = worlds.sample_free(world, n, np.random.default_rng(n))
        nav.descend_batch(field, starts, config=nav.DescentConfig(max_steps=steps))
        nav.sweep(field, starts[:24], [0.01, 0.02], [0.5, 1.0], nav.DescentConfig(max_steps=steps))
        fields.potential_grid(field, resolution=resolution)

    with compiles() as first:
        round_(a, 100, 300, 100)
    with compiles() as second:
        round_(b, 120, 500, 110)
    assert second == [], second
    assert first.count("jit(_queue)") <= 2, first  # descend_batch's and the sweep's


def test_results_do_not_depend_on_the_padding():
    """A batch of 37 starts (padded to 48) and each of its first 5 starts alone (padded to
    32): the same outcomes, steps and final positions, bit for bit; the field at 37 points
    equals the field at each point alone."""
    world = worlds.load("u_trap")
    field = fields.Field(world)
    starts = worlds.sample_free(world, 37, np.random.default_rng(3))
    config = nav.DescentConfig(max_steps=400)
    batch = nav.descend_batch(field, starts, config=config)
    assert batch.status.shape == (37,) and batch.path.shape == (37, 401, 2)
    for i in range(5):
        one = nav.descend(field, starts[i], config=config)
        assert int(one.status) == int(batch.status[i])
        assert int(one.n_steps) == int(batch.n_steps[i])
        np.testing.assert_array_equal(one.final_position, batch.final_position[i])
        np.testing.assert_array_equal(one.path, batch.path[i])
    u = field.potential(starts)
    for i in range(5):
        assert field.potential(starts[i]) == u[i]


def test_a_descent_s_counts_are_traced():
    """max_steps, window, walk_steps and max_backtracks split off as traced int32 limits;
    the static shape holds only the method, safeguard, escapes and path keeping."""
    shape, limits = nav.DescentConfig(method="armijo", max_steps=77, window=8).split()
    assert (shape.method, shape.safeguard, shape.escapes, shape.record_path) == (
        "armijo",
        True,
        0,
        True,
    )
    assert [int(v) for v in limits] == [77, 8, 100, 20]
    assert all(np.asarray(v).dtype == np.int32 for v in limits)
    assert nav.DescentConfig(max_steps=5).split()[0] == nav.DescentConfig(max_steps=9).split()[0]


def _run(code, env=None, check=True):
    e = dict(os.environ)
    e.update(env or {})
    r = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        env=e,
        timeout=600,
    )
    if check:
        assert r.returncode == 0, r.stderr
    return r


@pytest.mark.parametrize("argv", [["--help"], ["field", "--help"], ["plan", "--help"], ["worlds"]])
def test_the_cli_s_light_commands_load_no_jax(argv):
    r = _run(
        f"""
        import sys
        from potnav import cli
        code = cli.main({argv!r})
        heavy = [m for m in {HEAVY!r} if m in sys.modules]
        print(code, heavy)
        """
    )
    assert r.stdout.strip().splitlines()[-1] == "0 []", r.stdout


def test_the_cache_folder_follows_the_settings(tmp_path, monkeypatch):
    for var in ("JAX_COMPILATION_CACHE_DIR", cache.ENV, "XDG_CACHE_HOME"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert cache.cache_dir() == tmp_path / ".cache" / "potnav" / "jax"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.cache_dir() == tmp_path / "xdg" / "potnav" / "jax"
    monkeypatch.setenv(cache.ENV, str(tmp_path / "mine"))
    assert cache.cache_dir() == tmp_path / "mine"
    monkeypatch.setenv(cache.ENV, "off")
    assert cache.cache_dir() is None
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "jax's"))
    assert cache.cache_dir() == tmp_path / "jax's"  # JAX's own setting wins


def test_a_bad_cache_folder_is_reported_in_one_line_and_the_command_runs(tmp_path):
    """A folder that is a file, one that cannot be made, and a full disk: one line on
    stderr each, and `potnav field` still runs (uncached)."""
    a_file = tmp_path / "file"
    a_file.write_text("not a folder")
    env = {"JAX_COMPILATION_CACHE_DIR": ""}
    for folder, says in (
        (a_file, "is not a folder"),
        (a_file / "below", "is not writable"),
    ):
        r = _run(
            f"""
            from potnav import cli
            raise SystemExit(cli.main(["field", "open", "--out-dir", {str(tmp_path / "o")!r},
                                       "--quiet", "--resolution", "8"]))
            """,
            env={**env, cache.ENV: str(folder)},
        )
        lines = [line for line in r.stderr.splitlines() if "compilation cache" in line]
        assert len(lines) == 1 and says in lines[0], r.stderr
    r = _run(
        f"""
        import shutil, collections
        from potnav import cache
        usage = collections.namedtuple("usage", "total used free")
        shutil.disk_usage = lambda path: usage(1 << 30, (1 << 30) - 1000, 1000)
        print(cache.enable_cache({str(tmp_path / "full")!r}))
        """,
        env=env,
    )
    assert r.stdout.strip() == "None" and "is full" in r.stderr


def test_a_corrupt_cache_entry_is_never_loaded(tmp_path):
    """Every entry of a warm cache overwritten with garbage: the next process warns,
    compiles again and computes the same numbers (JAX checks what it reads)."""
    code = f"""
        import warnings
        warnings.simplefilter("always")
        from potnav import cache
        cache.enable_cache({str(tmp_path / "c")!r})
        import jax, jax.numpy as jnp
        f = jax.jit(lambda x: jnp.sin(x) * 3.0 + jnp.cumsum(x))
        print(repr(float(f(jnp.arange(5.0)).sum())))
        """
    env = {"JAX_COMPILATION_CACHE_DIR": "", "JAX_COMPILATION_CACHE_MAX_SIZE": "-1"}
    first = _run(code, env=env).stdout.strip()
    entries = [p for p in (tmp_path / "c").iterdir() if p.is_file()]
    assert entries
    for p in entries:
        p.write_bytes(b"garbage" * 10)
    again = _run(code, env=env)
    assert again.stdout.strip() == first
    assert "Error reading persistent compilation cache entry" in again.stderr


def test_the_cache_command_shows_and_clears(tmp_path, capsys, monkeypatch):
    from potnav import cli

    folder = tmp_path / "c"
    folder.mkdir()
    (folder / "jit_f-abc-cache").write_bytes(b"x" * 2048)
    (folder / "notes.txt").write_text("not the cache's")
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(folder))
    assert cli.main(["cache", "--json"]) == 0
    out = capsys.readouterr().out
    assert '"entries": 1' in out and '"bytes": 2048' in out
    assert cli.main(["cache", "--clear"]) == 0
    assert "cleared" in capsys.readouterr().out
    assert [p.name for p in folder.iterdir()] == ["notes.txt"]  # only the entries go
