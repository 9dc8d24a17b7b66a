"""The documentation site builds strictly (a broken link, page or API reference fails),
with every layer's API page, the tutorial and the gallery in it."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mkdocs")
ROOT = Path(__file__).resolve().parents[1]


def test_the_site_builds_strictly(tmp_path):
    site = tmp_path / "site"
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=dict(os.environ, NO_MKDOCS_2_WARNING="1"),
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "WARNING" not in done.stderr, done.stderr[-3000:]
    pages = {
        "api/worlds": "sample_free",
        "api/fields": "potential_grid",
        "api/navigation": "find_minima",
        "api/arms": "ArmField",
        "api/envs": "PotentialNavEnv",
        "api/pipeline": "compare_planners",
        "tutorial": "LOCAL_MINIMUM",
        "gallery": "figures/u_trap_minima.png",
        "explore": "potnav explore",
        "worlds": "MovingAI",
    }
    for page, text in pages.items():
        html = (site / page / "index.html").read_text()
        assert text in html, f"{page} lacks {text!r}"
    assert (site / "figures" / "u_trap_minima.png").stat().st_size > 10_000
