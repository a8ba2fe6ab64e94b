"""Table III with teeth: held-out boxes in both directions, and leaks refused."""

import numpy as np
import pytest

from paperwrap.demos.paths import DEFAULT_BOX
from paperwrap.experiments.table3 import (
    HELD_OUT,
    MARGIN,
    LeakyModel,
    excluded,
    held_out_boxes,
    leaks,
    run_table3,
)


@pytest.mark.parametrize(("cond", "dim", "r"), [("length", 0, 0.08), ("width", 1, 0.08),
                                                ("height", 2, 0.04)])  # fmt: skip
def test_varied_rows_reach_both_ends_of_the_range(cond, dim, r):
    boxes = held_out_boxes(cond, 20, seed=3)
    off = np.array([b["size"][dim] - DEFAULT_BOX[dim] for b in boxes])
    assert (off < 0).sum() == 10 and (off > 0).sum() == 10
    assert np.all(np.abs(off) >= HELD_OUT[0] * r - 1e-12) and np.all(np.abs(off) <= r + 1e-12)
    others = [k for k in range(3) if k != dim]
    assert all(b["size"][k] == DEFAULT_BOX[k] for b in boxes for k in others)


def test_default_row_runs_over_seeded_placements():
    boxes = held_out_boxes("default", 20, seed=1)
    assert len({b["shift"] for b in boxes}) == 20
    assert all(b["size"] == DEFAULT_BOX for b in boxes)


def test_leaks_are_counted_in_the_varied_dimension():
    boxes = held_out_boxes("length", 4, seed=0)
    far = [[DEFAULT_BOX[0], 0.0, 0.0]]  # the default length: > 6 cm from every test box
    assert leaks("length", boxes, far) == 0
    near = [[boxes[-1]["size"][0] + 0.5 * MARGIN, 9.0, 9.0]]  # other dimensions do not count
    assert leaks("length", boxes[-1:], near) == 1
    assert leaks("length", boxes[:2], near) == 0  # the boxes below the default are far from it
    lo, hi = excluded(0)
    assert lo == pytest.approx(0.8 * 0.08 - MARGIN) and hi == pytest.approx(0.08 + MARGIN)


def test_a_model_trained_on_test_boxes_is_refused():
    class Model:
        def __init__(self):
            self.meta = {"train_boxes": [b["size"] for b in held_out_boxes("width", 2, 5202)]}

    with pytest.raises(LeakyModel, match="within 1 cm"):
        run_table3(Model(), boxes=2)


def test_committed_model_leaves_every_held_out_box_out():
    """The committed IL nets were trained on demos drawn outside Table III's held-out bands
    (demos.boxes): no test box of any condition lies within 1 cm of a training box in its
    varied dimension, at the table's own draws (run_table3: seed 5000 + 101 per condition)."""
    from paperwrap.il.evaluate import CONDITIONS
    from paperwrap.il.model import ILModel

    train = [list(b) for b in ILModel.load(None).meta["train_boxes"]]
    assert len(train) >= 100
    for ci, cond in enumerate(CONDITIONS):
        assert leaks(cond, held_out_boxes(cond, 20, 5000 + 101 * ci), train) == 0, cond


def test_a_box_the_arm_cannot_reach_is_counted_not_raised(monkeypatch):
    """Held-out boxes at the ranges' far ends can be out of the UR3e's reach: the cell config
    refuses them, and the table counts them as unwrappable instead of stopping."""
    import paperwrap.experiments.table3 as t3
    import paperwrap.il.evaluate as ev
    from paperwrap.il.evaluate import CONDITIONS

    class Run:
        def __init__(self, phase):
            self.phases = [phase]

    far = {"size": (0.6, 0.6, 0.2), "shift": (0.0, 0.0), "yaw": 0.0}
    ok = {"size": DEFAULT_BOX, "shift": (0.0, 0.0), "yaw": 0.0}
    monkeypatch.setattr(ev, "rollout", lambda model, cfg, ref, s, g: Run(ref.phase))
    monkeypatch.setattr(t3, "held_out_boxes", lambda cond, n, seed: [far] + [ok] * (n - 1))

    class Model:
        def __init__(self):
            self.meta = {"train_boxes": []}

    res = t3.run_table3(Model(), boxes=2)
    assert res["unwrappable"] == dict.fromkeys(CONDITIONS, 1)
    assert res["samples"]["length"]["boxes"] == 1 and res["table3"]["length"]["CT1"] == 1.0
