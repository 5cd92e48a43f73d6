"""Checkpoints: an interrupted run resumed from its last checkpoint ends bit for bit as the
uninterrupted run (fixed and adaptive steps, with and without a Verlet skin, with gravity)."""
import numpy as np
import pytest

from sphcourse.scenes import make_scene
from sphcourse.solver.engine import Checkpoints, SceneError, latest_checkpoint, load_checkpoint, run


class Interrupt(Exception):
    pass


def _interrupt_at(k):
    def progress(step, t):
        if step == k:
            raise Interrupt
    return progress


def _same(a, b):
    assert a.steps == b.steps and a.t == b.t
    for f in a.state:
        np.testing.assert_array_equal(a.state[f], b.state[f], err_msg=f)
    for f in a.history:
        np.testing.assert_array_equal(a.history[f], b.history[f], err_msg=f)
    np.testing.assert_array_equal(a.dts, b.dts)


def _scenes():
    yield "sod-lab", lambda: make_scene("sod-lab", snapshot_every=10), 25, 10
    yield "sod-lab adaptive", lambda: make_scene("sod-lab", eta=1.3, cfl=0.3, t_end=0.1), 23, 7

    def planet():
        s = make_scene("planet-relax", t_end=0.4, stop_after=10.0)
        s.neighbour_skin = 0.2
        return s
    yield "planet, gravity, skin 0.2", planet, 9, 4


@pytest.mark.parametrize("name,make,stop,every", list(_scenes()), ids=[c[0] for c in _scenes()])
def test_resume_gives_the_uninterrupted_result(tmp_path, name, make, stop, every):
    full = run(make())
    with pytest.raises(Interrupt):
        run(make(), checkpoints=Checkpoints(tmp_path, every), progress=_interrupt_at(stop))
    last = latest_checkpoint(tmp_path)
    assert last.name == f"checkpoint_{(stop // every) * every:07d}.npz"
    assert not list(tmp_path.glob(".*.tmp"))          # written atomically
    resumed = run(make(), resume=last)
    _same(full, resumed)
    assert len(resumed.snapshots) == len(full.snapshots)
    for a, b in zip(full.snapshots, resumed.snapshots, strict=True):
        assert a["t"] == b["t"] and np.array_equal(a["x"], b["x"])


def test_checkpoint_of_another_scene_is_refused(tmp_path):
    run(make_scene("sod-lab", n_steps=4), checkpoints=Checkpoints(tmp_path, 2))
    ck = latest_checkpoint(tmp_path)
    assert load_checkpoint(ck)["step"] == 4
    with pytest.raises(SceneError, match="written by a different scene"):
        run(make_scene("sod-lab", n_steps=4, alpha=0.5), resume=ck)


def test_checkpoint_interval_must_be_a_positive_integer(tmp_path):
    for bad in (0, -3, 2.5, True):
        with pytest.raises(SceneError, match="every must be a positive integer"):
            Checkpoints(tmp_path, bad)
