"""Re-stamp the committed policies after the behaviour digest changes what it covers.

For a change to the digest itself (not to the step path): each policy's stored physics and env
hashes name kept reference outputs (paperwrap/data/behaviour/<part>-<hash>.npz). Those
references, transformed as the digest now reads them (``--drop-terminal-obs``: the rollouts'
observations after a terminated episode's last step are no longer covered), must equal this
tree's outputs value for value, on every paper. Only then is each policy's ``hashes`` replaced;
the previous ones are appended to ``hashes_previous`` with the note. The reference outputs behind
each new digest go to paperwrap/data/behaviour.

    python scripts/restamp_behaviour.py --drop-terminal-obs --note "..."
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from paperwrap.rl.behaviour import _load_npz, behaviour_outputs, reference_path, save_reference
from paperwrap.rl.evaluate import default_policy_dir
from paperwrap.rl.hashing import config_hashes, hash_inputs

DEST = Path(__file__).parents[1] / "src/paperwrap/data/behaviour"


def drop_terminal_obs(env: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The env reference as the digest now covers it: each rollout's observation after an
    episode's last step (the row before the next reset's) left out."""
    out = dict(env)
    for name in env:
        if not name.endswith("/obs"):
            continue
        ends = env[name[: -len("obs")] + "ends"]
        rows = [int(k) + 1 + i for i, (k, _) in enumerate(ends)]
        out[name] = np.delete(env[name], rows, axis=0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--drop-terminal-obs", action="store_true", required=True)
    ap.add_argument("--note", required=True)
    args = ap.parse_args()
    policies = sorted(default_policy_dir().rglob("policy.pt"))
    stored: dict[str, dict] = {}
    for path in policies:
        meta = torch.load(path, map_location="cpu", weights_only=False)["meta"]
        h = {k: meta["hashes"][k] for k in ("physics", "env")}
        if stored.setdefault(meta["paper"], h) != h:
            raise SystemExit(f"{path}: hashes {h} differ from its paper's other policies")
    new: dict[str, dict] = {}
    for paper, hashes in stored.items():
        out = behaviour_outputs(paper, use_cache=False)
        now = {"physics": out["physics"], "env": {**out["control"], **out["env"]}}
        for part in ("physics", "env"):
            ref = dict(_load_npz(reference_path(part, hashes[part])).get(part, {}))
            ref.pop("__config__", None)
            if part == "env":
                ref = drop_terminal_obs(ref)
            if set(ref) != set(now[part]):
                raise SystemExit(f"{paper} {part}: the outputs differ in what they hold")
            for name, value in now[part].items():
                if not np.array_equal(ref[name], value):
                    raise SystemExit(f"{paper} {part} {name} differs: not the same behaviour")
        for part, (config, outputs) in hash_inputs(paper).items():
            value = config_hashes(paper, "scripted")[part]
            save_reference(part, value, outputs, config, DEST / f"{part}-{value}.npz")
        new[paper] = config_hashes(paper, "scripted")
        print(f"{paper}: {hashes} -> physics {new[paper]['physics']}, env {new[paper]['env']}")
    for path in policies:
        state = torch.load(path, map_location="cpu", weights_only=False)
        meta = state["meta"]
        old = dict(meta["hashes"])
        paper = meta["paper"]
        meta["hashes"] = {**old, "physics": new[paper]["physics"], "env": new[paper]["env"]}
        meta.setdefault("hashes_previous", []).append({"hashes": old, "note": args.note})
        torch.save(state, path)
        print(f"{path.relative_to(default_policy_dir())}: {old['env']} -> {meta['hashes']['env']}")


if __name__ == "__main__":
    main()
