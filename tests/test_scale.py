"""Sweeps beyond one device: sharded batches, several processes, resumable checkpoints.

Every member of a batch runs on its own clock, so the laws here are bit-identities: a batch
split across 4 devices, a sweep split across 2 processes and a sweep killed and resumed
each give exactly the arrays of one uninterrupted run on one device.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import jax
import numpy as np
import pytest

from potnav import fields, worlds
from potnav import navigation as nav
from potnav.navigation.planning.checkpoint import Checkpoint, CheckpointWarning
from potnav.navigation.planning.devices import local_devices

ROOT = Path(__file__).resolve().parents[1]

# One small sweep, shared by every test here (its compiled chunk is reused).
STEPS = np.geomspace(0.005, 0.3, 4)
RHO0 = np.array([0.3, 1.0, 2.0])
CONFIG = nav.DescentConfig(max_steps=300, safeguard=False)
CHUNK = 16


def _starts():
    return worlds.sample_free(worlds.load("cluttered"), 8, np.random.default_rng(7), margin=0.05)


def _sweep(**kw):
    return nav.sweep(
        fields.Field("cluttered"), _starts(), STEPS, RHO0, CONFIG, chunk_size=CHUNK, **kw
    )


def _arrays(r):
    return {k: getattr(r, k) for k in ("status", "n_steps", "path_length", "min_clearance")}


def assert_same(a, b):
    for k in a:
        assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
        assert np.array_equal(a[k], b[k]), f"{k} differs in {np.sum(a[k] != b[k])} runs"


@pytest.fixture(scope="module")
def reference():
    """The sweep on one device, one process, without a checkpoint."""
    return _arrays(_sweep())


def _script(body: str) -> str:
    return textwrap.dedent(f"""
        import sys, json
        sys.path.insert(0, {str(ROOT)!r})
        import numpy as np
        """) + textwrap.dedent(body)


# -- the queue -------------------------------------------------------------------------------
def _batch_runs(slot_counts):
    f = fields.Field("cluttered")
    q = worlds.sample_free(worlds.load("cluttered"), 1200, np.random.default_rng(11), margin=0.05)
    cfg = nav.DescentConfig(max_steps=300)
    return [nav.descend_batch(f, q, config=cfg, slots=n) for n in slot_counts]


def _assert_same_runs(runs):
    for r in runs[1:]:
        for k in nav.DescentResult._fields:
            assert np.array_equal(np.asarray(getattr(runs[0], k)), np.asarray(getattr(r, k))), k


@pytest.mark.slow  # make test's budget: the longest, covered in part by cheaper tests
def test_the_queue_its_tail_and_the_gathered_segment_test_change_no_result():
    """1,200 starts on `cluttered` with 1,024 slots (the slots whose segments need the exact
    test are gathered and tested alone), 511 (every slot tested in place) and 1,200 (no
    queue); and with 64 slots (a long queue that finishes in a queue of 16) against 128
    (no tail queue): the same results, bit for bit."""
    from potnav.navigation.planning import descent_queue, descent_step

    assert (
        511 < descent_step.SEGMENT_GATHER_MIN <= 1024
        and 1200 >= descent_queue.TAIL_QUEUE * 64 > 1200 // 2
    )
    wide = _batch_runs((1024, 511, 1200))
    assert np.asarray(wide[0].min_clearance).min() > 0
    _assert_same_runs(wide)
    _assert_same_runs(_batch_runs((64, 128)))


def test_results_do_not_depend_on_the_batch_width():
    """The same 1,200 starts stepped 1,024, 128 and 64 at a time: the same bits. The field's
    obstacle sums run in a fixed order and its gradient is taken in forward mode
    (``fields.distance.obstacle_sum``, ``fields.protocol.forward_gradient``); with
    ``jnp.sum`` and reverse mode, XLA on a CPU summed in an order chosen by the width, and
    batches under 256 members differed from wider ones in the last bit."""
    _assert_same_runs(_batch_runs((1024, 128, 64)))


# -- devices --------------------------------------------------------------------------------
DEVICE_SCRIPT = """
    import jax
    from potnav import fields, worlds, navigation as nav
    from tests.test_scale import _sweep, _arrays, _starts
    assert len(jax.devices()) == 4, jax.devices()
    out = {}
    r = _sweep()
    out.update({"sweep/" + k: v for k, v in _arrays(r).items()})
    u = fields.Field("u_trap")
    q = worlds.sample_free(worlds.load("u_trap"), 203, np.random.default_rng(3), margin=0.05)
    cfg = nav.DescentConfig(max_steps=400, escapes=2, walk_steps=30)
    one = nav.descend_batch(u, q, config=cfg, key=jax.random.key(1), devices=1)
    four = nav.descend_batch(u, q, config=cfg, key=jax.random.key(1))
    three = nav.descend_batch(u, q, config=cfg, key=jax.random.key(1), devices=jax.devices()[1:])
    for name, r in (("one", one), ("four", four), ("three", three)):
        out.update({f"batch_{name}/" + k: np.asarray(v) for k, v in r._asdict().items()})
    atlas = nav.find_minima(u, resolution=15)
    out["minima/labels"] = atlas.labels
    np.savez(sys.argv[1], **out)
"""


@pytest.mark.slow  # make test's budget: the longest, covered in part by cheaper tests
def test_a_batch_split_across_4_devices_is_bit_identical_to_one_device(reference, tmp_path):
    """descend_batch, sweep and find_minima on 4 host devices (a subprocess with
    ``--xla_force_host_platform_device_count=4``) against one device, here and there."""
    env = dict(
        os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4", JAX_PLATFORMS="cpu"
    )
    out = tmp_path / "four.npz"
    p = subprocess.run(
        [sys.executable, "-c", _script(DEVICE_SCRIPT), str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    z = np.load(out)
    assert_same(reference, {k: z["sweep/" + k] for k in reference})
    for part in ("four", "three"):
        for k in nav.DescentResult._fields:
            assert np.array_equal(z[f"batch_one/{k}"], z[f"batch_{part}/{k}"]), (part, k)
    u = fields.Field("u_trap")
    here = nav.find_minima(u, resolution=15)
    assert np.array_equal(here.labels, z["minima/labels"])
    q = worlds.sample_free(worlds.load("u_trap"), 203, np.random.default_rng(3), margin=0.05)
    cfg = nav.DescentConfig(max_steps=400, escapes=2, walk_steps=30)
    mine = nav.descend_batch(u, q, config=cfg, key=jax.random.key(1))
    for k, v in mine._asdict().items():
        assert np.array_equal(np.asarray(v), z[f"batch_one/{k}"]), k


@pytest.mark.parametrize(
    "devices, words",
    [
        (0, "count from 1"),
        (5, "count from 1"),
        ("cpu", "a count"),
        ([], "not be empty"),
        (["cpu:0"], "jax devices"),
        (True, "a count"),
    ],
)
def test_bad_devices_are_refused_naming_them(devices, words):
    with pytest.raises(worlds.ParameterError, match=words):
        local_devices(devices)


def test_a_device_listed_twice_is_refused():
    d = jax.devices()[0]
    with pytest.raises(worlds.ParameterError, match="twice"):
        local_devices([d, d])


# -- processes ------------------------------------------------------------------------------
HOST_SCRIPT = """
    import jax
    pid, port, out = int(sys.argv[1]), sys.argv[2], sys.argv[3]
    jax.distributed.initialize(coordinator_address=f"localhost:{port}", num_processes=2,
                               process_id=pid)
    from tests.test_scale import _sweep, _arrays
    seen = []
    r = _sweep(progress=lambda done, total: seen.append((done, total)))
    np.savez(out, **_arrays(r))
    print(json.dumps({"process": jax.process_index(), "progress": seen}))
"""


def _free_port():
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


@pytest.mark.slow  # covered in one process by test_a_sweep_deals_its_chunks_to_the_processes
def test_a_sweep_on_two_processes_gives_every_process_the_whole_result(reference, tmp_path):
    """Two local processes after ``jax.distributed.initialize`` (gloo collectives on the
    CPU): each runs half the chunks, and each returns the one-process sweep, bit for bit."""
    port = _free_port()
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-c",
                _script(HOST_SCRIPT),
                str(i),
                str(port),
                str(tmp_path / f"p{i}.npz"),
            ],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    outs = [p.communicate(timeout=600) for p in procs]
    for p, (so, se) in zip(procs, outs):
        assert p.returncode == 0, se[-3000:]
    total = STEPS.size * RHO0.size * 8
    n_chunks = -(-total // CHUNK)
    for i, (so, _) in enumerate(outs):
        info = json.loads(so.strip().splitlines()[-1])
        assert info["process"] == i
        mine = [c for c in range(n_chunks) if c % 2 == i]  # round-robin deal
        assert (
            info["progress"][-1][0]
            == info["progress"][-1][1]
            == sum(min(CHUNK, total - c * CHUNK) for c in mine)
        )
        z = np.load(tmp_path / f"p{i}.npz")
        assert_same(reference, {k: z[k] for k in reference})


def test_a_sweep_deals_its_chunks_to_the_processes_and_gathers_them(reference, monkeypatch):
    """The two-process sweep's law in one process: as process 1 of 2, then process 0 of 2
    (``jax.process_count`` and ``process_index`` stand-ins; the gather a stand-in that
    hands each the other's arrays), each computes exactly its round-robin chunks and
    returns the whole one-process result, bit for bit."""
    from potnav.navigation.planning import sweeps

    total = STEPS.size * RHO0.size * 8
    n_chunks = -(-total // CHUNK)
    outs = {}
    monkeypatch.setattr(jax, "process_count", lambda: 2)

    def gather(out):
        outs[me] = {k: v.copy() for k, v in out.items()}
        return {
            k: np.stack([outs.get(i, {k: np.zeros_like(v)})[k] for i in (0, 1)])
            for k, v in out.items()
        }

    monkeypatch.setattr(sweeps, "allgather", gather)
    for me in (1, 0):
        monkeypatch.setattr(jax, "process_index", lambda me=me: me)
        seen = []
        r = _sweep(progress=lambda done, total: seen.append(done))
        mine = [c for c in range(n_chunks) if c % 2 == me]
        assert seen[-1] == sum(min(CHUNK, total - c * CHUNK) for c in mine)
        if me == 0:  # (process 1 ran first: it saw zeros for process 0's chunks)
            assert_same(reference, _arrays(r))


# -- checkpoints ----------------------------------------------------------------------------
KILL_SCRIPT = """
    import os, signal
    from tests.test_scale import _sweep
    half = int(sys.argv[2])
    def progress(done, total):  # the sweep kills itself once half its chunks are on disk
        if done >= half:
            os.kill(os.getpid(), signal.SIGKILL)
    _sweep(checkpoint=sys.argv[1], progress=progress)
"""


def _chunks(d):
    return sorted(Path(d).glob("chunk-*.npz"))


@pytest.mark.slow  # covered in one process by test_checkpoint_fuzz_resumes_to_the_uninterrupted
def test_a_sweep_killed_halfway_resumes_to_the_uninterrupted_result(reference, tmp_path):
    """SIGKILL a checkpointing sweep (a subprocess that kills itself once half its chunks
    are on disk: a bound on work, not on time), then rerun it on the same directory: the
    finished chunks are not recomputed (their files are untouched) and the arrays equal an
    uninterrupted run's."""
    ck = tmp_path / "ck"
    total_chunks = -(-STEPS.size * RHO0.size * 8 // CHUNK)
    half = total_chunks // 2
    p = subprocess.run(
        [sys.executable, "-c", _script(KILL_SCRIPT), str(ck), str(half * CHUNK)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert p.returncode == -signal.SIGKILL, p.stderr[-3000:]
    done = {f.name: f.stat().st_mtime_ns for f in _chunks(ck)}
    assert len(done) == half
    assert (ck / "manifest.json").exists()
    calls = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no chunk may be reported unusable
        r = _sweep(checkpoint=ck, progress=lambda d, t: calls.append(d))
    assert_same(reference, _arrays(r))
    assert len(_chunks(ck)) == total_chunks
    for f in _chunks(ck):
        if f.name in done:
            assert f.stat().st_mtime_ns == done[f.name], f"{f.name} was written again"
    assert not list(ck.glob(".*.tmp"))


def test_a_corrupted_chunk_is_detected_and_recomputed(reference, tmp_path):
    ck = tmp_path / "ck"
    _sweep(checkpoint=ck)
    files = _chunks(ck)
    files[0].write_bytes(files[0].read_bytes()[:40])  # truncated: not a zip any more
    z = dict(np.load(files[1]))
    z["n_steps"] = z["n_steps"] + 1  # plausible but wrong: the digest catches it
    np.savez(files[1], **z)
    (ck / ".chunk-000002.npz.x.tmp").write_bytes(b"half a write")  # left by a kill
    with pytest.warns(CheckpointWarning) as caught:
        r = _sweep(checkpoint=ck)
    said = " ".join(str(w.message) for w in caught)
    assert files[0].name in said and files[1].name in said and "digest" in said
    assert len(caught) == 2, said
    assert_same(reference, _arrays(r))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert_same(reference, _arrays(_sweep(checkpoint=ck)))  # rewritten, now sound


def test_a_checkpoint_of_other_inputs_is_refused_naming_what_differs(tmp_path):
    ck = tmp_path / "ck"
    f, q = fields.Field("cluttered"), _starts()
    nav.sweep(f, q, STEPS[:2], RHO0[:2], CONFIG, chunk_size=CHUNK, checkpoint=ck)
    with pytest.raises(worlds.ParameterError, match=r"step_sizes differs"):
        nav.sweep(f, q, STEPS[1:3], RHO0[:2], CONFIG, chunk_size=CHUNK, checkpoint=ck)
    with pytest.raises(worlds.ParameterError, match=r"starts, members differ"):
        nav.sweep(f, q[:4], STEPS[:2], RHO0[:2], CONFIG, chunk_size=CHUNK, checkpoint=ck)
    with pytest.raises(worlds.ParameterError, match=r": world differs"):
        nav.sweep(
            fields.Field("maze"), q, STEPS[:2], RHO0[:2], CONFIG, chunk_size=CHUNK, checkpoint=ck
        )
    with pytest.raises(worlds.ParameterError, match=r": field differs"):
        nav.sweep(
            fields.Field("cluttered", fields.FieldParams(eta=2.0)),
            q,
            STEPS[:2],
            RHO0[:2],
            CONFIG,
            chunk_size=CHUNK,
            checkpoint=ck,
        )
    with pytest.raises(worlds.ParameterError, match=r"config differs"):
        nav.sweep(
            f,
            q,
            STEPS[:2],
            RHO0[:2],
            nav.DescentConfig(max_steps=301, safeguard=False),
            chunk_size=CHUNK,
            checkpoint=ck,
        )
    (tmp_path / "file").write_text("x")
    with pytest.raises(worlds.ParameterError, match="not a directory"):
        nav.sweep(f, q, STEPS[:2], RHO0[:2], CONFIG, checkpoint=tmp_path / "file")
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "manifest.json").write_text("{not json")
    with pytest.raises(worlds.ParameterError, match="not a manifest"):
        nav.sweep(f, q, STEPS[:2], RHO0[:2], CONFIG, checkpoint=tmp_path / "bad")


def test_chunks_of_another_sweep_or_index_are_recomputed_never_used(reference, tmp_path):
    """The issue's case: chunk 0 of a sweep with other step sizes copied in, and two of
    the sweep's own chunks swapped. Each is reported and recomputed; the result equals an
    uninterrupted run's (before, success_rate silently went from [[1,0],[1,0]] to
    [[1,1],[0,0]])."""
    ck, other = tmp_path / "ck", tmp_path / "other"
    _sweep(checkpoint=ck)
    nav.sweep(
        fields.Field("cluttered"),
        _starts(),
        STEPS[::-1],
        RHO0,
        CONFIG,
        chunk_size=CHUNK,
        checkpoint=other,
    )
    mine, theirs = _chunks(ck), _chunks(other)
    mine[0].write_bytes(theirs[0].read_bytes())
    a, b = mine[1].read_bytes(), mine[2].read_bytes()
    mine[1].write_bytes(b)
    mine[2].write_bytes(a)
    with pytest.warns(CheckpointWarning) as caught:
        r = _sweep(checkpoint=ck)
    said = " ".join(str(w.message) for w in caught)
    assert len(caught) == 3 and all(f.name in said for f in mine[:3]), said
    assert "another sweep" in said
    assert_same(reference, _arrays(r))


def test_a_second_writer_is_refused_while_a_sweep_holds_the_directory(tmp_path):
    inputs = {"starts": "x"}
    with Checkpoint(tmp_path / "ck", inputs, 16, 64):
        with pytest.raises(worlds.ParameterError, match="in use by another sweep"):
            Checkpoint(tmp_path / "ck", inputs, 16, 64)
        # Another process of one distributed sweep holds its own lock.
        Checkpoint(tmp_path / "ck", inputs, 16, 64, process=1).close()
    Checkpoint(tmp_path / "ck", inputs, 16, 64).close()  # released when the sweep ends
    with pytest.raises(worlds.ParameterError, match="other inputs"):
        Checkpoint(tmp_path / "ck", {"starts": "y"}, 16, 64)


@pytest.mark.parametrize("where", ["under_a_file", "empty"])
def test_a_checkpoint_where_none_can_be_written_is_refused_in_one_line(tmp_path, where):
    (tmp_path / "file").write_text("x")
    path = {"under_a_file": str(tmp_path / "file" / "ck"), "empty": ""}[where]
    with pytest.raises(worlds.ParameterError, match="checkpoint") as e:
        nav.sweep(
            fields.Field("cluttered"),
            _starts(),
            STEPS[:1],
            RHO0[:1],
            CONFIG,
            chunk_size=CHUNK,
            checkpoint=path,
        )
    assert "\n" not in str(e.value)
    assert not Path("manifest.json").exists()


def test_checkpoint_fuzz_resumes_to_the_uninterrupted_result_bit_for_bit(reference, tmp_path):
    """Seeded damage to a finished checkpoint: chunks copied from another sweep, renamed,
    truncated, duplicated over others, deleted. Every resumed result equals the
    uninterrupted run's."""
    other = tmp_path / "other"
    nav.sweep(
        fields.Field("cluttered"),
        _starts(),
        STEPS[::-1],
        RHO0,
        CONFIG,
        chunk_size=CHUNK,
        checkpoint=other,
    )
    pristine = tmp_path / "pristine"
    _sweep(checkpoint=pristine)
    rng = np.random.default_rng(28)
    for trial in range(6):
        ck = tmp_path / f"ck{trial}"
        shutil.copytree(pristine, ck)
        files, theirs = _chunks(ck), _chunks(other)
        for _ in range(3):
            i, j = rng.choice(len(files), 2, replace=False)
            what = rng.integers(5)
            if what == 0:
                files[i].write_bytes(theirs[i].read_bytes())  # another sweep's
            elif what == 1:
                shutil.copy(pristine / files[j].name, files[i])  # duplicated
            elif what == 2:
                data = (pristine / files[i].name).read_bytes()
                files[i].write_bytes(data[: rng.integers(len(data))])  # truncated
            elif what == 3 and files[i].exists():
                os.replace(files[i], files[j])  # renamed over another
            else:
                files[i].unlink(missing_ok=True)  # lost
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CheckpointWarning)
            assert_same(reference, _arrays(_sweep(checkpoint=ck)))
