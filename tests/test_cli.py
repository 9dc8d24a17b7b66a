"""The potnav command line: each command writes what it promises; bad input exits 2 with
one line on stderr and no traceback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from potnav import cli


def run(*args):
    """Runs the real console entry point in a subprocess (what a user meets)."""
    p = subprocess.run([sys.executable, "-m", "potnav.cli", *args], capture_output=True,
                       text=True, timeout=300)
    return p.returncode, p.stdout, p.stderr


def _png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_worlds_lists_every_builtin_as_json(capsys):
    import worlds
    assert cli.main(["worlds", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["worlds"]
    assert [r["name"] for r in rows] == worlds.names()
    assert all(r["expect"] and r["description"] for r in rows)


def test_field_writes_png_and_svg_and_a_summary(tmp_path, capsys):
    assert cli.main(["field", "u_trap", "--out-dir", str(tmp_path), "--svg", "--json",
                     "--resolution", "60", "--part", "repulsive", "--rho0", "0.8"]) == 0
    summary = json.loads(capsys.readouterr().out)
    png = tmp_path / "field_u_trap_repulsive.png"
    assert summary["files"] == [str(png), str(tmp_path / "field_u_trap_repulsive.svg")]
    w, h = _png_size(png)
    assert 300 <= w <= 2000 and 300 <= h <= 2000
    assert (tmp_path / "field_u_trap_repulsive.svg").read_text().lstrip().startswith("<?xml")
    assert summary["potential_min"] == 0.0 and summary["potential_max"] > 0


def test_demo_writes_the_gallery(tmp_path, capsys):
    assert cli.main(["demo", "--out-dir", str(tmp_path), "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    w, h = _png_size(tmp_path / "worlds.png")
    assert w > 500 and h > 500


def test_help_of_every_command_exits_0():
    for cmd in (["--help"], ["worlds", "--help"], ["field", "--help"], ["demo", "--help"]):
        assert cli.main(cmd) == 0


@pytest.mark.parametrize("args,words", [
    (["field", "no_such_world"], "no such built-in world or file"),
    (["field", str(Path(__file__).parent / "bad_worlds" / "bow_tie.json")],
     "obstacle 'o3': Self-intersection"),
    (["field", "u_trap", "--rho0", "-1"], "--rho0 must be positive and finite"),
    (["field", "u_trap", "--eta", "abc"], "--eta must be a number"),
    (["field", "u_trap", "--resolution", "1"], "--resolution must be at least 2"),
    (["field", "u_trap", "--out-dir", "/proc/potnav"], "cannot create output folder"),
    (["frobnicate"], "invalid choice"),
])
def test_bad_input_exits_2_with_one_line_and_no_traceback(args, words):
    code, out, err = run(*args)
    assert code == 2, (code, err)
    assert err.count("\n") == 1 and words in err, err
    assert "Traceback" not in err
