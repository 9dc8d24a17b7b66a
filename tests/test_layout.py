"""The layout's laws, read from the source: one top-level name, the layers' order, no import
circles, no private names across modules; the wheel, and a working folder that cannot shadow."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The layers from the bottom up; each may import only those before it (and itself).
LAYERS = ("worlds", "fields", "navigation", "arms", "envs", "potnav")
OTHER_TREES = ("tests", "benchmarks", "examples")


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts) if parts[0] == "potnav" else ".".join(("potnav", *parts))


def _sources():
    """``{module name: (path, tree)}`` of every module of the library."""
    out = {}
    for layer in LAYERS:
        for path in sorted((ROOT / layer).rglob("*.py")):
            out[_module_name(path)] = (path, ast.parse(path.read_text(), str(path)))
    return out


SOURCES = _sources()


def _layer(module: str) -> str:
    """The layer of a ``potnav...`` module name."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS[:-1] else "potnav"


def _imports(module: str, tree: ast.AST, is_package: bool):
    """``(line, imported module, names)`` of every import in ``tree`` (relative ones
    resolved; inside functions too)."""
    base = module.split(".") if is_package else module.split(".")[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name, ()
        elif isinstance(node, ast.ImportFrom):
            name = node.module or ""
            if node.level:
                name = ".".join(base[: len(base) - node.level + 1] + ([name] if name else []))
            yield node.lineno, name, tuple(a.name for a in node.names)


def _ours(module: str, names) -> list:
    """The library modules an import statement loads: the module, or (``from pkg import
    sub``) the submodules it names."""
    subs = [f"{module}.{n}" for n in names if f"{module}.{n}" in SOURCES]
    return subs or ([module] if module in SOURCES else [])


def test_only_potnav_is_imported_by_its_top_level_name():
    """No module, test, benchmark or example imports ``fields``, ``envs``, ... as top-level
    names (they would load a second copy of a layer, or someone else's package); doctests
    and README snippets neither."""
    bad = []
    files = [p for p, _ in SOURCES.values()]
    for tree in OTHER_TREES:
        files += sorted((ROOT / tree).rglob("*.py"))
    for path in files:
        text = path.read_text()
        for lineno, name, _ in _imports("x", ast.parse(text), False):
            if name.split(".")[0] in LAYERS[:-1]:
                bad.append(f"{path.relative_to(ROOT)}:{lineno}: import of {name}")
    for path in files + [ROOT / "README.md"]:
        for lineno, line in enumerate(path.read_text().splitlines(), 1):
            code = line.strip()
            if code.startswith((">>> ", "... ")):
                code = code[4:]
                head = code.split()
                if (
                    len(head) > 1
                    and head[0] in ("import", "from")
                    and head[1].split(".")[0].rstrip(",") in LAYERS[:-1]
                ):
                    bad.append(f"{path.relative_to(ROOT)}:{lineno}: {code}")
    assert not bad, "\n".join(bad)


def test_layers_import_only_downwards():
    """worlds <- fields <- navigation <- arms <- envs <- the application; timing (and the
    parameter checks) load no JAX."""
    bad = []
    for module, (path, tree) in SOURCES.items():
        mine = LAYERS.index(_layer(module))
        for lineno, name, names in _imports(module, tree, path.name == "__init__.py"):
            if name.split(".")[0] == "potnav" and name != "potnav":
                theirs = LAYERS.index(_layer(name))
                if theirs > mine:
                    bad.append(
                        f"{path.relative_to(ROOT)}:{lineno}: {_layer(module)} imports {name}"
                    )
            if module.startswith(("potnav.navigation.timing", "potnav.worlds")):
                if name.split(".")[0] == "jax" or name.startswith("potnav.fields"):
                    bad.append(f"{path.relative_to(ROOT)}:{lineno}: {module} loads {name}")
    assert not bad, "\n".join(bad)


def test_no_import_circles():
    """No module imports, directly or through others, one that imports it (lazy imports
    inside functions count too; a package's ``__init__`` re-exporting its own modules does
    not)."""
    graph = {}
    for module, (path, tree) in SOURCES.items():
        deps = set()
        for _, name, names in _imports(module, tree, path.name == "__init__.py"):
            for dep in _ours(name, names):
                if dep != module and not (
                    path.name == "__init__.py" and dep.startswith(module + ".")
                ):
                    deps.add(dep)
        graph[module] = deps
    circles, state = [], {}

    def visit(m, stack):
        state[m] = 1
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                circles.append(" -> ".join(stack[stack.index(d) :] + [d]))
            elif d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not circles, "\n".join(circles)


def _private_uses(path: Path, tree: ast.AST, module: str):
    bound = set()  # the local names that stand for a library module
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("potnav"):
                    bound.add(a.asname or a.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("potnav"):
            for a in node.names:
                full = f"{node.module}.{a.name}"
                if full in SOURCES:
                    bound.add(a.asname or a.name)
                elif a.name.startswith("_") and node.module != module:
                    yield node.lineno, f"from {node.module} import {a.name}"
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in bound
            and node.attr.startswith("_")
            and not node.attr.startswith("__")
        ):
            yield node.lineno, f"{node.value.id}.{node.attr}"


def test_no_module_uses_another_modules_private_names():
    """Neither the library nor its tests reach into another module's ``_private`` names."""
    bad = []
    files = [(p, t, m) for m, (p, t) in SOURCES.items()]
    for tree in OTHER_TREES:
        for p in sorted((ROOT / tree).rglob("*.py")):
            files.append((p, ast.parse(p.read_text()), ""))
    for path, tree, module in files:
        for lineno, what in _private_uses(path, tree, module):
            bad.append(f"{path.relative_to(ROOT)}:{lineno}: {what}")
    assert not bad, "\n".join(bad)


def test_the_wheel_installs_potnav_alone(tmp_path):
    """The built wheel holds one top-level package, ``potnav`` (the layers under it, the
    world library's JSON too), and works from where it is unpacked, without the checkout."""
    src = tmp_path / "src"  # a copy: setuptools builds in the source tree (build/)
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    for layer in LAYERS:
        shutil.copytree(
            ROOT / layer,
            src / layer,
            ignore=shutil.ignore_patterns("__pycache__"),
        )
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--quiet",
            "-w",
            str(tmp_path),
            str(src),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    (wheel,) = tmp_path.glob("potnav-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert top == {"potnav"}, top
    for layer in LAYERS[:-1]:
        assert f"potnav/{layer}/__init__.py" in names, layer
    assert "potnav/worlds/library/u_trap.json" in names
    assert "potnav/worlds/maps/rooms-25.map.scen" in names
    assert "potnav/worlds/maps/ompl/BugTrap_planar_env.json" in names
    assert not any(n.startswith(("potnav/tests", "tests/")) for n in names)
    unpacked = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(unpacked)
    code = (
        "import sys\n"
        f"sys.path.insert(0, {str(unpacked)!r})\n"
        "sys.meta_path[:] = [f for f in sys.meta_path if 'editable' not in repr(f).lower()]\n"
        "from potnav import worlds, navigation\n"
        "assert worlds.__file__.startswith(sys.path[0]), worlds.__file__\n"
        "assert navigation.__file__.startswith(sys.path[0]), navigation.__file__\n"
        "assert worlds.resolve(worlds.map_files()['ompl/BugTrap_planar.cfg']).name == 'BugTrap'\n"
        "print(len(worlds.names()), navigation.cubic(0.0, 1.0, 1.0).duration)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split()[1] == "1.0"


def test_folders_named_like_a_layer_in_the_working_folder_do_not_shadow_it(tmp_path):
    """A user's own ``envs/``, ``fields/`` or ``navigation.py`` beside their script leaves
    potnav's layers (and the Gymnasium env id) alone."""
    for name in ("envs", "fields", "worlds", "arms"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text(f"raise ImportError('the user\\'s {name}')\n")
    (tmp_path / "navigation.py").write_text('raise ImportError("the user\'s navigation")\n')
    code = (
        "import gymnasium\n"
        "from potnav import envs, fields, worlds, navigation as nav\n"
        "env = gymnasium.make('potnav/PointNav-v0', world='open')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(obs.shape, nav.Status.REACHED.name, len(worlds.names()) > 0)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
        env=dict(os.environ, PYTHONPATH=""),
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["(6,)", "REACHED", "True"]


def test_no_parameter_shadows_a_name_of_its_module():
    """A function's parameters never hide a function, class or import of its own module
    (``starts`` the argument beside ``starts()`` the function read as one thing)."""
    bad = []
    for module, (path, tree) in SOURCES.items():
        top = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
        for n in tree.body:
            if isinstance(n, (ast.Import, ast.ImportFrom)):
                top |= {(a.asname or a.name).split(".")[0] for a in n.names}
        for n in ast.walk(tree):
            if isinstance(n, (ast.FunctionDef, ast.Lambda)):
                a = n.args
                for arg in a.posonlyargs + a.args + a.kwonlyargs:
                    if arg.arg in top:
                        bad.append(
                            f"{path.relative_to(ROOT)}:{n.lineno}: "
                            f"{getattr(n, 'name', 'lambda')}({arg.arg})"
                        )
    assert not bad, "\n".join(bad)
