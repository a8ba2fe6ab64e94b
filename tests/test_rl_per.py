"""Prioritized replay, the PER-weighted SAC update and its fixed action dims (no simulation)."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from paperwrap.rl.config import STAGE1_FORCE_CONSTANTS, TrainConfig
from paperwrap.rl.evaluate import wilson
from paperwrap.rl.learner import Learner
from paperwrap.rl.per import PrioritizedReplay, beta_at
from paperwrap.rl.policy_file import load_policy, save_policy
from paperwrap.rl.sac import sample_actions

OBS, ACT = 31, 13


def _filled(n=200, alpha=0.6, seed=0, sampler="cpprb"):
    rng = np.random.default_rng(seed)
    rb = PrioritizedReplay(1000, OBS, ACT, alpha=alpha, sampler=sampler)
    rb.add(
        rng.normal(size=(n, OBS)).astype(np.float32),
        rng.uniform(-1, 1, (n, ACT)).astype(np.float32),
        rng.normal(size=n).astype(np.float32),
        rng.normal(size=(n, OBS)).astype(np.float32),
        np.zeros(n, np.float32),
    )
    return rb


@pytest.mark.parametrize("sampler", ["cpprb", "seeded"])
def test_high_td_transitions_are_sampled_more_and_weighted_less(sampler):
    rb = _filled(200, sampler=sampler)
    td = np.full(200, 0.01)
    td[:10] = 10.0  # 5 % of the buffer with a large TD error
    rb.update_priorities(np.arange(200), td)
    hits, w_hi, w_lo = 0, [], []
    for _ in range(20):
        s = rb.sample(256, beta=0.5)
        hi = s.indexes < 10
        hits += hi.sum()
        w = s.weights.numpy().ravel()
        w_hi += w[hi].tolist()
        w_lo += w[~hi].tolist()
    frac = hits / (20 * 256)
    assert frac > 0.5  # uniform sampling would give 0.05
    assert np.mean(w_hi) < np.mean(w_lo)  # importance sampling corrects the bias
    assert max(w_hi + w_lo) <= 1.0 + 1e-6


def test_new_transitions_get_the_max_priority():
    rb = _filled(50)
    rb.update_priorities(np.arange(50), np.linspace(0.1, 3.0, 50))
    rb.add(
        *(np.zeros((1, d), np.float32) for d in (OBS, ACT)),
        np.zeros(1),
        np.zeros((1, OBS)),
        np.zeros(1),
    )
    assert rb.priorities[50] == pytest.approx(rb.priorities[:50].max())


@pytest.mark.parametrize("sampler", ["cpprb", "seeded"])
def test_replay_round_trip_keeps_transitions_and_priorities(tmp_path, sampler):
    rb = _filled(80, sampler=sampler)
    rb.update_priorities(np.arange(80), np.arange(80) * 0.1)
    rb.save(tmp_path / "r.npz")
    rb2 = PrioritizedReplay(1000, OBS, ACT, alpha=0.6, sampler=sampler)
    rb2.load(tmp_path / "r.npz")
    assert len(rb2) == 80
    np.testing.assert_allclose(rb2.priorities[:80], rb.priorities[:80], rtol=1e-9)
    with np.load(tmp_path / "r.npz") as z:
        obs = z["obs"]
    rb2.save(tmp_path / "r2.npz")
    with np.load(tmp_path / "r2.npz") as z:
        np.testing.assert_array_equal(z["obs"], obs)


@pytest.mark.parametrize("sampler", ["cpprb", "seeded"])
def test_samples_are_the_transitions_stored_at_their_indexes(sampler):
    """Each sampled row is the transition added at its index (the seeded sampler once drew
    rows of zeros: it kept no copy of what was added)."""
    n = 50
    code = np.arange(n, dtype=np.float32)
    rb = PrioritizedReplay(1000, OBS, ACT, sampler=sampler)
    # Added in two chunks, as the actors send them.
    for lo, hi in ((0, 20), (20, n)):
        c = code[lo:hi]
        rb.add(
            np.repeat(c[:, None], OBS, 1),
            np.repeat(-c[:, None], ACT, 1),
            10 + c,
            np.repeat(c[:, None] + 0.5, OBS, 1),
            (c % 2 == 0).astype(np.float32),
        )
    s = rb.sample(32, 0.4)
    i = torch.as_tensor(s.indexes, dtype=torch.float32)
    assert torch.equal(s.observations, i[:, None].expand(-1, OBS))
    assert torch.equal(s.actions, -i[:, None].expand(-1, ACT))
    assert torch.equal(s.rewards, 10 + i[:, None])
    assert torch.equal(s.next_observations, i[:, None].expand(-1, OBS) + 0.5)
    assert torch.equal(s.dones, (i[:, None] % 2 == 0).float())


def test_seeded_sampler_repeats_and_matches_the_priorities():
    a, b = _filled(100, sampler="seeded"), _filled(100, sampler="seeded")
    for rb in (a, b):
        rb.update_priorities(np.arange(100), np.linspace(0.01, 5, 100))
    np.testing.assert_array_equal(a.sample(64, 0.4).indexes, b.sample(64, 0.4).indexes)


def _model():
    from paperwrap.rl.learner import _Spaces
    from paperwrap.rl.sac import PERSAC

    m = PERSAC(
        "MlpPolicy",
        _Spaces(),
        buffer_size=1,
        batch_size=32,
        seed=0,
        device="cpu",
        policy_kwargs={"net_arch": [32, 32]},
    )
    from stable_baselines3.common.logger import configure

    m.set_logger(configure(None, [""]))
    m.replay_buffer = _filled(200)
    return m


def _critic_params(m):
    return torch.cat([p.detach().flatten().clone() for p in m.critic.parameters()])


def test_is_weights_reach_both_critic_losses(monkeypatch):
    m = _model()
    rb = m.replay_buffer
    orig = rb.sample

    def zero_weights(batch_size, beta):
        s = orig(batch_size, beta)
        s.weights = torch.zeros_like(s.weights)
        return s

    before = _critic_params(m)
    monkeypatch.setattr(rb, "sample", zero_weights)
    m.train(1, 32)
    # Zero weights: zero critic loss, zero gradient, Adam does not move the critics.
    assert torch.allclose(_critic_params(m), before)
    monkeypatch.setattr(rb, "sample", orig)
    m.train(1, 32)
    assert not torch.allclose(_critic_params(m), before)


def test_priorities_follow_the_td_errors_after_every_batch():
    m = _model()
    rb = m.replay_buffer
    before = rb.priorities[:200].copy()  # all at the initial max priority (1.0)
    m.train(3, 32)
    changed = np.flatnonzero(~np.isclose(rb.priorities[:200], before))
    assert 32 <= len(changed) <= 96  # three batches of 32, some indexes drawn twice


def test_beta_anneals_to_one():
    assert beta_at(0, 100, 0.4) == pytest.approx(0.4)
    assert beta_at(50, 100, 0.4) == pytest.approx(0.7)
    assert beta_at(100, 100, 0.4) == pytest.approx(1.0)
    assert beta_at(500, 100, 0.4) == pytest.approx(1.0)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 500), data=st.data())
def test_wilson_interval_contains_the_estimate(n, data):
    k = data.draw(st.integers(0, n))
    lo, hi = wilson(k, n)
    assert 0.0 <= lo <= k / n + 1e-12
    assert k / n <= hi + 1e-12 <= 1.0 + 1e-12


# Stages hand over the policy they are evaluated as: fixed dims learn nothing, start pinned.
FT_FIXED = STAGE1_FORCE_CONSTANTS["FT"]
FIXED_IDX = sorted(FT_FIXED)


def test_fixed_dims_get_no_gradient_and_the_critic_sees_their_constants():
    m = _model()
    m.fixed_dims = dict(FT_FIXED)
    obs = torch.as_tensor(np.random.default_rng(0).uniform(-1, 1, (16, 31)).astype(np.float32))
    a, logp = sample_actions(m.actor, obs, m.fixed_dims)
    want = torch.tensor([FT_FIXED[k] for k in FIXED_IDX])
    assert torch.allclose(a[:, FIXED_IDX], want.expand(16, -1))
    assert logp.shape == (16,) and torch.isfinite(logp).all()
    m.train(1, 32)
    # The actor loss is the last backward pass: the heads of the fixed dims got none of it.
    for head in (m.actor.mu, m.actor.log_std):
        assert torch.all(head.weight.grad[FIXED_IDX] == 0)
        assert torch.any(head.weight.grad[:6] != 0)


def test_entropy_of_fixed_dims_is_left_out_of_the_log_probability():
    m = _model()
    obs = torch.zeros(4, 31)
    torch.manual_seed(0)
    _, all_dims = sample_actions(m.actor, obs, {})
    torch.manual_seed(0)
    _, free_dims = sample_actions(m.actor, obs, dict(FT_FIXED))
    assert not torch.allclose(all_dims, free_dims)


def test_stage_2_starts_from_the_policy_the_initial_row_evaluates(tmp_path):
    m = _model()  # an actor whose unused force outputs are anything at all, as after stage 1
    with torch.no_grad():
        m.log_ent_coef.fill_(np.log(0.3))  # a temperature that stage 1 learned
    path = save_policy(
        m, {"net_arch": [32, 32], "fixed_actions": dict(FT_FIXED)}, tmp_path / "policy.pt"
    )
    initial = load_policy(path)
    cfg = TrainConfig(
        phase="FT",
        stage=2,
        steps=100,
        init_from=str(path),
        sac={"learning_starts": 50, "batch_size": 32, "net_arch": [32, 32]},
    )
    learner = Learner(cfg, tmp_path / "run", progress=False)
    obs = np.random.default_rng(1).uniform(-1, 1, (8, 31)).astype(np.float32)
    before = np.stack([m.policy.predict(o, deterministic=True)[0] for o in obs])
    assert np.abs(before[:, FIXED_IDX] - [FT_FIXED[k] for k in FIXED_IDX]).max() > 0.05
    start = np.stack([learner.model.policy.predict(o, deterministic=True)[0] for o in obs])
    evaluated = np.stack([initial.act(o) for o in obs])
    np.testing.assert_allclose(start, evaluated, atol=1e-4)
    # Stage 2 sets every dim itself: its entropy target counts all 13. Its temperature goes on
    # from the previous stage's, not from SB3's 1.0.
    assert learner.model.target_entropy == -13.0
    assert learner.model.ent_coef_value() == pytest.approx(m.ent_coef_value())
    assert learner.model.ent_coef_value() != pytest.approx(1.0)


def _fill_replay(lr, n=64):
    """n random transitions in a learner's replay, enough for one batch."""
    rng = np.random.default_rng(0)
    lr.replay.add(
        rng.normal(size=(n, OBS)).astype(np.float32),
        rng.uniform(-1, 1, (n, ACT)).astype(np.float32),
        rng.normal(size=n).astype(np.float32),
        rng.normal(size=(n, OBS)).astype(np.float32),
        np.zeros(n, np.float32),
    )


def _actor_params(m):
    return torch.cat([p.detach().flatten().clone() for p in m.actor.parameters()])


def test_critic_warmup_holds_the_actor_and_alpha_while_the_critics_learn():
    m = _model()
    m.actor_frozen = True
    actor0, critic0, alpha0 = _actor_params(m), _critic_params(m), m.ent_coef_value()
    m.train(3, 32)
    assert torch.equal(_actor_params(m), actor0) and m.ent_coef_value() == alpha0
    assert not torch.allclose(_critic_params(m), critic0)
    m.actor_frozen = False
    m.train(1, 32)
    assert not torch.allclose(_actor_params(m), actor0) and m.ent_coef_value() != alpha0


def test_stage_2_preset_warms_its_critic_up_only_when_warm_started(tmp_path):
    from paperwrap.rl.config import STAGE2_CRITIC_WARMUP, preset

    assert preset("FT", 2).sac.critic_warmup_steps == STAGE2_CRITIC_WARMUP > 0
    assert preset("FT", 1).sac.critic_warmup_steps == 0
    assert preset("CT1", 3, "thin").sac.critic_warmup_steps == 0
    assert preset("FT", 1).sac.prior_weight == 0.0
    assert preset("FT", 2).sac.prior_weight == preset("CT2", 3, "thick").sac.prior_weight > 0
    # Stage 2's weight is per phase (chosen on validation seeds); CT2's falls to 0 over the run.
    assert preset("CT1", 2).sac.prior_weight == 0.0
    ct2 = preset("CT2", 2).sac
    assert ct2.prior_weight > 0 and ct2.prior_weight_final == 0.0
    assert preset("FT", 2).sac.prior_weight_final is None
    assert preset("CT2", 3, "thin").sac.prior_weight_final is None
    m = _model()
    path = save_policy(m, {"net_arch": [32, 32], "fixed_actions": {}}, tmp_path / "p.pt")
    small = {"learning_starts": 0, "batch_size": 32, "net_arch": [32, 32]}

    def learner(init_from, name):
        cfg = TrainConfig(phase="FT", stage=2, steps=10_000, init_from=init_from, sac=small)
        cfg.sac.critic_warmup_steps = 500
        lr = Learner(cfg, tmp_path / name, progress=False)
        _fill_replay(lr)
        return lr

    warm = learner(str(path), "warm")
    warm.step = 100
    warm._learn(50)
    assert warm.model.actor_frozen
    warm.step = 600
    warm._learn(50)
    assert not warm.model.actor_frozen
    cold = learner(None, "cold")
    cold.step = 100
    cold._learn(50)
    assert not cold.model.actor_frozen


def _deviation(m, prior, obs):
    with torch.no_grad():
        a = torch.tanh(m.actor.get_action_dist_params(obs)[0])
        b = torch.tanh(prior.get_action_dist_params(obs)[0])
    return float(((a - b) ** 2).sum(1).mean())


def test_prior_penalty_holds_the_actor_near_the_policy_it_started_from():
    import copy

    from paperwrap.rl.sac import prior_penalty

    obs = torch.as_tensor(np.random.default_rng(2).uniform(-1, 1, (64, OBS)), dtype=torch.float32)
    devs = {}
    # A fresh critic's |Q| is small, and the penalty is scaled by it: hence the large weight.
    for weight in (0.0, 1000.0):
        m = _model()
        m.prior_actor = copy.deepcopy(m.actor).requires_grad_(False)
        m.prior_weight = weight
        assert prior_penalty(m.actor, m.prior_actor, obs, {}).item() == 0.0
        m.train(40, 32)
        devs[weight] = _deviation(m, m.prior_actor, obs)
    assert devs[0.0] > 3 * devs[1000.0] > 0


def test_prior_penalty_leaves_out_the_fixed_dims():
    import copy

    from paperwrap.rl.sac import prior_penalty

    m = _model()
    prior = copy.deepcopy(m.actor)
    with torch.no_grad():
        prior.mu.bias[FIXED_IDX] += 2.0  # the prior differs only on the fixed dims
    obs = torch.zeros(4, OBS)
    assert prior_penalty(m.actor, prior, obs, FT_FIXED).item() == pytest.approx(0.0, abs=1e-7)
    assert prior_penalty(m.actor, prior, obs, {}).item() > 0.1


def test_warm_start_with_prior_weight_regularises_toward_the_initial_policy(tmp_path):
    m = _model()
    path = save_policy(
        m, {"net_arch": [32, 32], "fixed_actions": dict(FT_FIXED)}, tmp_path / "policy.pt"
    )
    initial = load_policy(path)
    sac = {"learning_starts": 0, "batch_size": 32, "net_arch": [32, 32], "prior_weight": 1.0}
    sac["prior_dims"] = [0, 1, 2, 3, 4, 5, 12]
    cfg = TrainConfig(phase="FT", stage=2, steps=100, init_from=str(path), sac=sac)
    lr = Learner(cfg, tmp_path / "run", progress=False)
    prior = lr.model.prior_actor
    assert prior is not None and lr.model.prior_weight == 1.0
    assert lr.model.prior_dims == [0, 1, 2, 3, 4, 5, 12]
    assert not any(p.requires_grad for p in prior.parameters())
    obs = np.random.default_rng(3).uniform(-1, 1, (8, OBS)).astype(np.float32)
    with torch.no_grad():
        got = torch.tanh(prior.get_action_dist_params(torch.as_tensor(obs))[0]).numpy()
    np.testing.assert_allclose(got, np.stack([initial.act(o) for o in obs]), atol=1e-4)
    # The prior is not stored in the checkpoint: --resume rebuilds it from init_from, the same
    # as before, however far the actor has moved.
    assert "prior_actor" in lr.model._excluded_save_params()
    with torch.no_grad():
        lr.model.actor.mu.bias.add_(0.5)
    lr.checkpoint()
    back = Learner(cfg, tmp_path / "run", progress=False, resume=True)
    assert back.model.prior_actor is not None and back.model.prior_weight == 1.0
    with torch.no_grad():
        again = torch.tanh(back.model.prior_actor.get_action_dist_params(torch.as_tensor(obs))[0])
        moved = torch.tanh(back.model.actor.get_action_dist_params(torch.as_tensor(obs))[0])
    np.testing.assert_allclose(again.numpy(), got, atol=1e-6)
    assert np.abs(moved.numpy() - got).max() > 0.05  # the actor itself resumed where it was
    sac["prior_weight"] = 0.0
    off = TrainConfig(phase="FT", stage=2, steps=100, init_from=str(path), sac=sac)
    assert Learner(off, tmp_path / "off", progress=False).model.prior_actor is None


def test_prior_penalty_holds_only_the_dims_asked_for():
    import copy

    from paperwrap.rl.config import SACConfig
    from paperwrap.rl.sac import prior_penalty

    m = _model()
    prior = copy.deepcopy(m.actor)
    with torch.no_grad():
        prior.mu.bias[12] += 2.0  # the prior differs only on f_r
    obs = torch.zeros(4, OBS)
    gains = [0, 1, 2, 3, 4, 5]
    assert prior_penalty(m.actor, prior, obs, {}, gains).item() == pytest.approx(0.0, abs=1e-7)
    assert prior_penalty(m.actor, prior, obs, {}, [5, 12]).item() > 0.1
    assert prior_penalty(m.actor, prior, obs, {}).item() > 0.1
    assert SACConfig(prior_dims=gains).prior_dims == gains
    for bad in ([], [0, 0], [13], [-1]):
        with pytest.raises(ValueError, match="prior_dims"):
            SACConfig(prior_dims=bad)


def test_prior_weight_is_constant_or_falls_linearly_to_its_final_value():
    from paperwrap.rl.config import SACConfig
    from paperwrap.rl.learner import prior_weight_at

    const = SACConfig(prior_weight=0.3)
    assert prior_weight_at(0, 100, const) == prior_weight_at(100, 100, const) == 0.3
    falls = SACConfig(prior_weight=0.3, prior_weight_final=0.0)
    assert prior_weight_at(0, 100, falls) == pytest.approx(0.3)
    assert prior_weight_at(50, 100, falls) == pytest.approx(0.15)
    assert prior_weight_at(100, 100, falls) == prior_weight_at(500, 100, falls) == 0.0


def test_learner_applies_the_falling_prior_weight_at_each_update(tmp_path):
    m = _model()
    path = save_policy(m, {"net_arch": [32, 32], "fixed_actions": {}}, tmp_path / "p.pt")
    sac = {
        "learning_starts": 0,
        "batch_size": 32,
        "net_arch": [32, 32],
        "prior_weight": 1.0,
        "prior_weight_final": 0.0,
    }
    cfg = TrainConfig(phase="FT", stage=2, steps=1000, init_from=str(path), sac=sac)
    lr = Learner(cfg, tmp_path / "run", progress=False)
    _fill_replay(lr)
    lr.step = 500
    lr._learn(10)
    assert lr.model.prior_weight == pytest.approx(0.5)
