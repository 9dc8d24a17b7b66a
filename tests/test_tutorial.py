"""The tutorial (examples/tutorial.ipynb) runs from top to bottom, and what it tells a
student to see is what it shows: its key numbers are checked here.

``POTNAV_WRITE_TUTORIAL=1`` also writes the executed notebook back (its outputs are what a
reader sees without running it)."""

import json
import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "tutorial.ipynb"

#: The values the tutorial's text states, read back from its kernel.
CHECK = """
import json
print("CHECK " + json.dumps({
    "plain": [r_plain.outcome.name, rounded(r_plain.final_position)],
    "atlas": sorted((p.kind, round(p.basin_fraction, 2)) for p in atlas.points),
    "escapes": [r_esc.outcome.name, int(r_esc.n_escapes), round(float(r_esc.path_length))],
    "navigation": {str(k): v[0] for k, v in nav_runs.items()},
    "sphere": r_sphere.outcome.name,
    "wavefront": [r_wf.outcome.name, [p.kind for p in atlas_wf.points]],
    "timed": [round(tr.duration, 1), len(tr.info["path"]), bool(lim.within([0.5, 0.5], [0.5, 0.5]))],
    "executed": [ex.reached_goal, len(ex.contacts), ex.max_error],
    "agents": [khatib_agent["is_success"], wavefront_agent["is_success"]],
}))
"""


def test_the_tutorial_runs_and_shows_what_it_says():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    for cell in nb.cells:  # run from scratch
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
    client = nbclient.NotebookClient(
        nb,
        timeout=900,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOK.parent)}},
    )
    nb.cells.append(nbformat.v4.new_code_cell(CHECK))
    client.execute()
    text = "".join(o.get("text", "") for o in nb.cells[-1].outputs if o.output_type == "stream")
    got = json.loads(text.split("CHECK ", 1)[1])
    errors = [
        o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"
    ]
    assert not errors
    assert got["plain"] == ["LOCAL_MINIMUM", [4.71, 5.0]]
    assert got["atlas"] == [["goal", 0.73], ["local_minimum", 0.27]]
    assert got["escapes"] == ["REACHED", 5, 263]
    assert set(got["navigation"].values()) <= {"LOCAL_MINIMUM", "OSCILLATION"}
    assert got["sphere"] == "REACHED"
    assert got["wavefront"] == ["REACHED", ["goal"]]
    duration, points, within = got["timed"]
    assert duration == pytest.approx(22.4, abs=0.05) and points < 300 and within
    reached, contacts, err = got["executed"]
    assert reached and contacts == 0 and err < 0.001
    assert got["agents"] == [False, True]
    figures = sum(
        o.output_type == "display_data" and "image/png" in o.get("data", {})
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.outputs
    )
    assert figures == 6
    if os.environ.get("POTNAV_WRITE_TUTORIAL"):
        nb.cells.pop()
        nbformat.write(nb, NOTEBOOK)
