"""Reinforcement learning of the force-control parameters: SB3 SAC + cpprb PER, Ape-X on Ray.

See docs/rl.md. Modules: ``per`` (prioritized replay), ``sac`` (PER-weighted SAC), ``actor``
(Ape-X collectors), ``learner`` (the training loop, run dir, checkpoints), ``config`` (stages
and presets), ``evaluate`` (Table I/II/IV protocol), ``plots``, ``hashing``, ``policy_file``.
"""

from paperwrap.rl.config import STAGE1_FORCE_CONSTANTS, TrainConfig, preset
from paperwrap.rl.per import PrioritizedReplay
from paperwrap.rl.sac import PERSAC

__all__ = ["PERSAC", "STAGE1_FORCE_CONSTANTS", "PrioritizedReplay", "TrainConfig", "preset"]
