"""Which of the wrap plan's 16 subtasks the simulated cell can run, and with which scene.

The turntable presents the side being wrapped to the robot (paperwrap.task.plan), so a subtask
is simulated by the scene of its kind on the presented side (`CellConfig.presented`):

- FT-1, FT-2: the fold scene on a long side. FT-2 is FT-1 mirrored by the turntable's half
  turn; the first flap, which FT-2's flap overlaps on the top face, is not simulated.
- FT-3, FT-4: the fold scene on an end (the box turned a quarter turn), with the end flap,
  (sheet x − L)/2 long; the side triangles folded before it are not simulated.
- CT1-1, CT1-3: the press scene along the bottom long edge onto the side face (the sheet
  clamped under the box rises off the table and leans on the side face; its upper end is held
  by the flap folded over the top), the tool into the face and 45° down as in the plan.
- CT1-2, CT1-4: the press scene, along the top long edge onto the top face, chained from the
  fold (it presses the flap the scripted fold left).
- CT1-5 … CT1-8: the press scene along a vertical edge of the presented end onto the end face:
  the side triangle, the long flap's end leaning off the side face round the corner, its free
  end held. The four are mirror images of each other; the cell simulates the left edge for all.
- CT2-1 … CT2-4: the pinch scene, a standing mountain fold on the top face of the presented long
  side: the ears are straight mountain folds in the cell, not triangular ones. (On the end the
  pinch tore in 3 of 3 runs at middle gains; the long-side fin is the one the cell is tested on.)

Only the top-edge press chains from the fold (they share one mesh); the bottom- and
vertical-edge presses start from their own layout of the sheet, without the fold's plastic state.
"""

from __future__ import annotations

from dataclasses import dataclass

from paperwrap.config import CellConfig

__all__ = [
    "DEFAULT_SUBTASK",
    "SUBTASKS_BY_PHASE",
    "SUBTASK_SCENES",
    "UNSIMULATED",
    "SubtaskScene",
    "subtask_scene",
]


@dataclass(frozen=True)
class SubtaskScene:
    kind: str  # "fold", "press" or "pinch"
    presented: str  # "long_side" or "end" (CellConfig.presented)
    press_edge: str = "top"  # CellConfig.press_edge

    def cell_config(self, cfg: CellConfig) -> CellConfig:
        """``cfg`` with the turntable presenting this scene's side (and its press edge)."""
        return cfg.model_copy(update={"presented": self.presented, "press_edge": self.press_edge})


SUBTASK_SCENES: dict[str, SubtaskScene] = {
    "FT-1": SubtaskScene("fold", "long_side"),
    "FT-2": SubtaskScene("fold", "long_side"),
    "FT-3": SubtaskScene("fold", "end"),
    "FT-4": SubtaskScene("fold", "end"),
    "CT1-1": SubtaskScene("press", "long_side", "bottom"),
    "CT1-2": SubtaskScene("press", "long_side"),
    "CT1-3": SubtaskScene("press", "long_side", "bottom"),
    "CT1-4": SubtaskScene("press", "long_side"),
    **{f"CT1-{k}": SubtaskScene("press", "end", "vertical") for k in range(5, 9)},
    "CT2-1": SubtaskScene("pinch", "long_side"),
    "CT2-2": SubtaskScene("pinch", "long_side"),
    "CT2-3": SubtaskScene("pinch", "long_side"),
    "CT2-4": SubtaskScene("pinch", "long_side"),
}

UNSIMULATED: dict[str, str] = {}  # every subtask of the plan has a scene

SUBTASKS_BY_PHASE: dict[str, list[str]] = {
    phase: [s for s in SUBTASK_SCENES if s.startswith(phase + "-")]
    for phase in ("FT", "CT1", "CT2")
}

#: The subtask a scene kind stands for when no subtask is named.
DEFAULT_SUBTASK = {"fold": "FT-1", "press": "CT1-2", "pinch": "CT2-1"}


def subtask_scene(subtask: str) -> SubtaskScene:
    """The scene that simulates ``subtask``; a clear error for unknown or unsimulated ones."""
    if subtask in SUBTASK_SCENES:
        return SUBTASK_SCENES[subtask]
    simulated = ", ".join(SUBTASK_SCENES)
    if subtask in UNSIMULATED:
        raise ValueError(
            f"subtask '{subtask}' is not simulated: {UNSIMULATED[subtask]}. "
            f"Simulated subtasks: {simulated}"
        )
    raise ValueError(
        f"unknown subtask '{subtask}': the plan's ids are FT-1..4, CT1-1..8, "
        f"CT2-1..4; simulated: {simulated}"
    )
