"""The paper's own numbers (seed text, Tables I, II and IV), for the report's side-by-side columns.

Counts as the paper prints them: {phase or subtask: (successes, tears, wrinkles, runs)}. Table
III's fractions are paperwrap.il.evaluate.PAPER_TABLE3 and Table I's trained rates
paperwrap.rl.evaluate.PAPER_TABLE_I (the same numbers as rates).
"""

from __future__ import annotations

__all__ = ["PAPER_TABLE_II", "PAPER_TABLE_II_F_IDL", "PAPER_TABLE_IV", "PAPER_TABLE_I_COUNTS"]

#: Table I (medium paper, 10 runs a subtask).
PAPER_TABLE_I_COUNTS: dict[str, dict[str, tuple[int, int, int, int]]] = {
    "initial": {"FT": (5, 6, 21, 40), "CT1": (15, 41, 9, 80), "CT2": (19, 0, 8, 40)},
    "trained": {"FT": (38, 0, 2, 40), "CT1": (77, 2, 1, 80), "CT2": (39, 0, 1, 40)},
}
#: Table II (trained policies per paper).
PAPER_TABLE_II: dict[str, dict[str, tuple[int, int, int, int]]] = {
    "thick": {"FT": (36, 0, 3, 40), "CT1": (78, 1, 1, 80), "CT2": (40, 0, 0, 40)},
    "medium": {"FT": (38, 0, 2, 40), "CT1": (77, 2, 1, 80), "CT2": (39, 0, 1, 40)},
    "thin": {"FT": (31, 4, 4, 40), "CT1": (61, 12, 7, 80), "CT2": (34, 1, 5, 40)},
}
#: Table II's mean ‖f_idl‖ [N] (CT2 has no force axis: N/A in the paper).
PAPER_TABLE_II_F_IDL: dict[str, dict[str, float]] = {
    "thick": {"FT": 12.41, "CT1": 10.15},
    "medium": {"FT": 9.84, "CT1": 4.96},
    "thin": {"FT": 1.53, "CT1": 3.63},
}
#: Table IV (20 runs on FT-1 and CT1-1).
PAPER_TABLE_IV: dict[str, dict[str, tuple[int, int, int, int]]] = {
    "il_rl": {"FT": (19, 0, 1, 20), "CT1": (18, 2, 0, 20)},
    "rl_only": {"FT": (5, 4, 10, 20), "CT1": (4, 5, 5, 20)},
    "position_only": {"FT": (3, 11, 3, 20), "CT1": (3, 9, 6, 20)},
}
