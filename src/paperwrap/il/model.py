"""The trained IL model: the phase net and one skill ensemble per phase, safetensors + JSON.

A model folder holds ``phase.safetensors``, ``skill_FT.safetensors``, ``skill_CT1.safetensors``,
``skill_CT2.safetensors`` (each phase's first skill net), ``skill_<phase>_m<k>.safetensors`` for
the further members of a phase with ``skill_members`` > 1, and ``model.json`` (the resolved
training config, n_IL, the members per phase, the mean demonstrated via-point step per phase
and the losses). The committed one is ``paperwrap/data/il/``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file, save_file

from paperwrap.demos.dataset import PHASES
from paperwrap.il.nets import PhaseNet, SkillEnsemble, SkillNet
from paperwrap.il.relabel import direction_label

__all__ = ["DEFAULT_MODEL_DIR", "ILModel", "ModelError", "skill_file"]

DEFAULT_MODEL_DIR = Path(__file__).resolve().parents[1] / "data" / "il"


def skill_file(phase: str, member: int) -> str:
    """File name of a phase's skill net ``member`` (0: the name a single net always had)."""
    return f"skill_{phase}.safetensors" if member == 0 else f"skill_{phase}_m{member}.safetensors"


class ModelError(FileNotFoundError):
    """A model folder that is missing or incomplete; the message says how to make one."""


@dataclass
class ILModel:
    phase_net: PhaseNet
    skills: dict[str, SkillEnsemble]
    meta: dict

    @property
    def n_il(self) -> int:
        return int(self.meta["n_il"])

    def save(self, folder: str | Path) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        save_file(self.phase_net.state_dict(), folder / "phase.safetensors")
        for ph, ensemble in self.skills.items():
            for k, net in enumerate(ensemble.members):
                save_file(net.state_dict(), folder / skill_file(ph, k))
        members = {ph: len(e.members) for ph, e in self.skills.items()}
        meta = {k: v for k, v in self.meta.items() if k != "weights_sha256"}
        (folder / "model.json").write_text(json.dumps({**meta, "skill_members": members}, indent=2))
        return folder

    @staticmethod
    def load(folder: str | Path | None = None) -> ILModel:
        folder = Path(folder) if folder is not None else DEFAULT_MODEL_DIR
        if not (folder / "model.json").exists():
            raise ModelError(
                f"IL model folder {folder} lacks model.json: train one with "
                "`paperwrap il train --data FILE --out DIR` and pass DIR (the committed model "
                "is paperwrap/data/il)"
            )
        try:
            meta = json.loads((folder / "model.json").read_text())
        except json.JSONDecodeError as exc:
            raise ModelError(
                f"{folder / 'model.json'} is not valid JSON ({exc}); retrain with "
                "`paperwrap il train`"
            ) from None
        # A model saved before ensembles has one net per phase.
        counts = meta.get("skill_members", {})
        if not isinstance(counts, dict):
            counts = {p: counts for p in PHASES}  # reported as bad below
        members = {p: counts.get(p, 1) for p in PHASES}
        bad = {
            p: n
            for p, n in members.items()
            if isinstance(n, bool) or not isinstance(n, int) or n < 1
        }
        if bad:
            raise ModelError(
                f"{folder / 'model.json'}: skill_members must be whole numbers ≥ 1 per phase, "
                f"got {bad}; retrain with `paperwrap il train`"
            )
        skill_files = [skill_file(p, k) for p in PHASES for k in range(members[p])]
        files = ["model.json", "phase.safetensors", *skill_files]
        missing = [f for f in files if not (folder / f).exists()]
        if missing:
            raise ModelError(
                f"IL model folder {folder} lacks {', '.join(missing)}: train one with "
                "`paperwrap il train --data FILE --out DIR` and pass DIR (the committed model "
                "is paperwrap/data/il)"
            )
        # What a policy trained on these nets records (rl/hashing.py): the files' bytes.
        digest = hashlib.sha256()
        for f in files:
            digest.update((folder / f).read_bytes())
        meta = {**meta, "weights_sha256": digest.hexdigest()[:16]}
        phase = PhaseNet()
        phase.load_state_dict(load_file(folder / "phase.safetensors"))
        skills = {}
        for p in PHASES:
            nets = []
            for k in range(members[p]):
                net = SkillNet()
                net.load_state_dict(load_file(folder / skill_file(p, k)))
                nets.append(net)
            skills[p] = SkillEnsemble(nets).eval()
        return ILModel(phase.eval(), skills, meta)

    # ---------------------------------------------------------------- inference (numpy)
    @torch.no_grad()
    def phase_probs(self, p_c: np.ndarray, v: np.ndarray) -> np.ndarray:
        logits = self.phase_net(_t(p_c), _t(v))
        return torch.softmax(logits, dim=-1).numpy().astype(float)

    def phase(self, p_c: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Phase index (…,) into PHASES."""
        return np.argmax(self.phase_probs(p_c, v), axis=-1)

    @torch.no_grad()
    def via(
        self, phase: str, p_c: np.ndarray, p_g: np.ndarray, l_d: np.ndarray | None = None
    ) -> np.ndarray:
        if l_d is None:
            l_d = direction_label(np.asarray(p_g)[..., :3] - np.asarray(p_c)[..., :3])
        return self.skills[phase](_t(p_c), _t(p_g), _t(l_d)).numpy().astype(float)


def _t(x: np.ndarray) -> torch.Tensor:
    return torch.as_tensor(np.asarray(x), dtype=torch.float32)
