"""Imitation learning: relabeling, the phase estimation and skill networks, the IL nominal source.

``load_il_nominal()`` is the contract the RL side uses: ``PaperWrapEnv(kind,
nominal=load_il_nominal())``.
"""

from paperwrap.il.model import DEFAULT_MODEL_DIR, ILModel, ModelError
from paperwrap.il.nominal import ILNominal, load_il_nominal
from paperwrap.il.relabel import REFERENCE_DIRECTIONS, direction_label, relabel

__all__ = [
    "DEFAULT_MODEL_DIR",
    "REFERENCE_DIRECTIONS",
    "ILModel",
    "ILNominal",
    "ModelError",
    "direction_label",
    "load_il_nominal",
    "relabel",
]
