"""SB3's SAC with prioritized replay: IS-weighted critic losses, priorities from TD errors.

Only `train()` is overridden, where PER and the staged training need it: the batch comes from
the `PrioritizedReplay` with the current β, each critic's squared TD error is multiplied by the
batch's importance-sampling weights, and the batch's priorities are set to the new |TD error|
after every gradient step. Action dims the env holds fixed enter the critics at their constants
and leave the entropy (`sample_actions`), a critic warm-up can hold actor and α
(`actor_frozen`), and the actor loss can carry a penalty for leaving the policy the stage began
from (`prior_penalty`). Networks, optimisers, entropy tuning and target updates are SB3's.
"""

from __future__ import annotations

import numpy as np
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.utils import polyak_update

from paperwrap.rl.per import PERSamples, PrioritizedReplay

__all__ = [
    "PERSAC",
    "pin_fixed_dims",
    "prior_penalty",
    "sample_actions",
    "smoothness_penalty",
    "td_errors",
]


def sample_actions(actor, obs: th.Tensor, fixed: dict[int, float]) -> tuple[th.Tensor, th.Tensor]:
    """Squashed-Gaussian actions with the fixed dims set, and the log-probability of the rest.

    The environment overrides the fixed dims (stage 1, the position-only ablation), so the
    replay holds only their constants. The critic must then be asked about the same constants,
    not about whatever the actor's unused outputs drift to, and those outputs carry no entropy
    that the temperature would have to balance.
    """
    actions, log_prob = actor.action_log_prob(obs)
    if not fixed:
        return actions, log_prob
    dist = actor.action_dist
    per_dim = dist.distribution.log_prob(dist.gaussian_actions) - th.log(
        1 - actions**2 + dist.epsilon
    )
    idx = [int(k) for k in fixed]
    free = [k for k in range(actions.shape[1]) if k not in idx]
    actions = actions.clone()  # the constants carry no gradient back to the actor
    actions[:, idx] = actions.new_tensor([float(v) for v in fixed.values()])
    return actions, per_dim[:, free].sum(dim=1)


def pin_fixed_dims(actor, fixed: dict[int, float]) -> None:
    """Make the actor output the constants on `fixed` dims, as its evaluation applies them.

    A stage-1 actor never learned those outputs (the environment overrode them), so a stage 2
    warm-started from it would otherwise begin from an arbitrary force (measured: f_r at 0 N
    and the force gains at the ends of their range, against the 3 N the initial policy is
    evaluated with). The mean head of each fixed dim becomes the constant; its spread becomes
    the average of the learned dims', so the force starts out as uncertain as the gains.
    """
    if not fixed:
        return
    idx = [int(k) for k in fixed]
    free = [k for k in range(actor.mu.out_features) if k not in idx]
    with th.no_grad():
        w_std = actor.log_std.weight[free].mean(0)
        b_std = actor.log_std.bias[free].mean()
        for k, v in fixed.items():
            k = int(k)
            actor.mu.weight[k].zero_()
            actor.mu.bias[k] = float(np.arctanh(np.clip(v, -0.999, 0.999)))
            actor.log_std.weight[k] = w_std
            actor.log_std.bias[k] = b_std


def prior_penalty(
    actor, prior, obs: th.Tensor, fixed: dict[int, float], dims: list[int] | None = None
) -> th.Tensor:
    """Mean squared distance of the actor's deterministic actions from the prior's, free dims.

    Measured in the squashed action space ([-1, 1] per dim), summed over the dims the policy
    sets (only those in ``dims`` when given) and averaged over the batch. The prior is the
    frozen policy a stage starts from.
    """
    mean, _, _ = actor.get_action_dist_params(obs)
    with th.no_grad():
        prior_mean, _, _ = prior.get_action_dist_params(obs)
    diff = (th.tanh(mean) - th.tanh(prior_mean)) ** 2
    held = range(diff.shape[1]) if dims is None else dims
    pinned = {int(i) for i in fixed}
    free = [k for k in held if k not in pinned]
    return diff[:, free].sum(dim=1).mean()  # 0 (with a gradient) when no dim is left


def smoothness_penalty(
    actor,
    obs: th.Tensor,
    next_obs: th.Tensor,
    dones: th.Tensor,
    fixed: dict[int, float],
    sigma: float,
) -> tuple[th.Tensor, th.Tensor]:
    """CAPS's temporal and spatial smoothness terms (Mysore et al. 2021), free dims.

    Temporal: squared distance of the deterministic actions at s and at the stored next state
    (non-terminal transitions only). Spatial: the same at s and at s + N(0, sigma²). Both in the
    squashed action space, summed over the dims the policy sets and averaged over the batch.
    A policy whose gains jump between the ends of their range from one step to the next pays
    for every jump.
    """
    free = [k for k in range(actor.action_dist.action_dim) if k not in {int(i) for i in fixed}]

    def act(o: th.Tensor) -> th.Tensor:
        mean, _, _ = actor.get_action_dist_params(o)
        return th.tanh(mean)[:, free]

    a = act(obs)
    live = (1.0 - dones.reshape(-1)).clamp(min=0.0)
    temporal = (((a - act(next_obs)) ** 2).sum(dim=1) * live).sum() / live.sum().clamp(min=1.0)
    spatial = ((a - act(obs + sigma * th.randn_like(obs))) ** 2).sum(dim=1).mean()
    return temporal, spatial


def td_errors(
    policy, ent_coef: float, gamma: float, batch: PERSamples, fixed: dict[int, float] | None = None
) -> th.Tensor:
    """|δ| per transition, mean over the critics: the actors' initial priorities (Ape-X)."""
    with th.no_grad():
        next_a, next_logp = sample_actions(policy.actor, batch.next_observations, fixed or {})
        next_q = th.cat(policy.critic_target(batch.next_observations, next_a), dim=1)
        next_q = th.min(next_q, dim=1, keepdim=True)[0] - ent_coef * next_logp.reshape(-1, 1)
        target = batch.rewards + (1 - batch.dones) * gamma * next_q
        qs = policy.critic(batch.observations, batch.actions)
        return th.stack([(q - target).abs() for q in qs]).mean(0).reshape(-1)


class PERSAC(SAC):
    """SAC whose critic losses are weighted by PER's importance-sampling weights."""

    per_beta: float = 0.4
    fixed_dims: dict[int, float] = {}  # noqa: RUF012 (set per run: the env's fixed action dims)
    actor_frozen: bool = False  # the critic warm-up: actor and α held, the critics learn
    # Behaviour regularisation toward the policy a warm-started stage begins from (frozen copy);
    # its weight is relative to the batch's mean |Q|, as TD3+BC scales its BC term.
    prior_actor = None
    prior_weight: float = 0.0
    prior_dims: list[int] | None = None  # the dims it holds (None: every free dim)
    # CAPS smoothness weights (temporal, spatial) and the spatial term's observation noise;
    # like the prior's weight, relative to the batch's mean |Q|.
    smooth_weights: tuple[float, float] = (0.0, 0.0)
    smooth_sigma: float = 0.05
    last_weights_mean: float = 1.0  # what the last batch's weights were (logged; tests read it)

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        if not isinstance(self.replay_buffer, PrioritizedReplay):
            raise TypeError(
                "PERSAC.train needs a PrioritizedReplay as model.replay_buffer "
                "(paperwrap.rl.learner.Learner sets one)"
            )
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]
        self._update_learning_rate(optimizers)

        ent_coef_losses, ent_coefs, actor_losses, critic_losses, td_means = [], [], [], [], []
        prior_pens: list[float] = []
        smooth_t: list[float] = []
        for gradient_step in range(gradient_steps):
            batch = self.replay_buffer.sample(batch_size, beta=self.per_beta)
            w = batch.weights
            actions_pi, log_prob = sample_actions(self.actor, batch.observations, self.fixed_dims)
            log_prob = log_prob.reshape(-1, 1)

            ent_coef_loss = None
            learn_actor = not self.actor_frozen
            if (
                learn_actor
                and self.ent_coef_optimizer is not None
                and self.log_ent_coef is not None
            ):
                ent_coef = th.exp(self.log_ent_coef.detach())
                ent_coef_loss = -(
                    self.log_ent_coef * (log_prob + self.target_entropy).detach()
                ).mean()
                ent_coef_losses.append(ent_coef_loss.item())
                self.ent_coef_optimizer.zero_grad()
                ent_coef_loss.backward()
                self.ent_coef_optimizer.step()
            elif self.log_ent_coef is not None:  # held during the critic warm-up
                ent_coef = th.exp(self.log_ent_coef.detach())
            else:
                ent_coef = self.ent_coef_tensor
            ent_coefs.append(ent_coef.item())

            with th.no_grad():
                next_actions, next_log_prob = sample_actions(
                    self.actor, batch.next_observations, self.fixed_dims
                )
                next_q = th.cat(self.critic_target(batch.next_observations, next_actions), dim=1)
                next_q, _ = th.min(next_q, dim=1, keepdim=True)
                next_q = next_q - ent_coef * next_log_prob.reshape(-1, 1)
                target_q = batch.rewards + (1 - batch.dones) * self.gamma * next_q

            current_q = self.critic(batch.observations, batch.actions)
            # The one change from SB3: each critic's squared error weighted by the IS weights.
            critic_loss = 0.5 * sum((w * (q - target_q) ** 2).mean() for q in current_q)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            with th.no_grad():
                td = th.stack([(q - target_q).abs() for q in current_q]).mean(0).reshape(-1)
            self.replay_buffer.update_priorities(batch.indexes, td.numpy())
            td_means.append(float(td.mean()))
            self.last_weights_mean = float(w.mean())

            if learn_actor:
                q_pi = th.cat(self.critic(batch.observations, actions_pi), dim=1)
                min_q_pi, _ = th.min(q_pi, dim=1, keepdim=True)
                actor_loss = (ent_coef * log_prob - min_q_pi).mean()
                if self.prior_actor is not None and self.prior_weight > 0:
                    pen = prior_penalty(
                        self.actor,
                        self.prior_actor,
                        batch.observations,
                        self.fixed_dims,
                        self.prior_dims,
                    )
                    actor_loss = actor_loss + (
                        self.prior_weight * min_q_pi.abs().mean().detach() * pen
                    )
                    prior_pens.append(pen.item())
                lam_t, lam_s = self.smooth_weights
                if lam_t > 0 or lam_s > 0:
                    l_t, l_s = smoothness_penalty(
                        self.actor,
                        batch.observations,
                        batch.next_observations,
                        batch.dones,
                        self.fixed_dims,
                        self.smooth_sigma,
                    )
                    actor_loss = actor_loss + min_q_pi.abs().mean().detach() * (
                        lam_t * l_t + lam_s * l_s
                    )
                    smooth_t.append(l_t.item())
                actor_losses.append(actor_loss.item())
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()

            if gradient_step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

        self._n_updates += gradient_steps
        if gradient_steps:
            self.logger.record("train/ent_coef", float(np.mean(ent_coefs)))
            if actor_losses:
                self.logger.record("train/actor_loss", float(np.mean(actor_losses)))
            self.logger.record("train/critic_loss", float(np.mean(critic_losses)))
            self.logger.record("train/td_error", float(np.mean(td_means)))
            self.logger.record("train/per_beta", self.per_beta)
            if prior_pens:
                self.logger.record("train/prior_penalty", float(np.mean(prior_pens)))
                self.logger.record("train/prior_weight", self.prior_weight)
            if smooth_t:
                self.logger.record("train/smooth_temporal", float(np.mean(smooth_t)))
            if ent_coef_losses:
                self.logger.record("train/ent_coef_loss", float(np.mean(ent_coef_losses)))

    def _excluded_save_params(self) -> list[str]:
        # The prior is rebuilt from the run's init_from on --resume, not stored in model.zip.
        return [*super()._excluded_save_params(), "prior_actor"]

    def ent_coef_value(self) -> float:
        if self.log_ent_coef is not None:
            return float(th.exp(self.log_ent_coef.detach()))
        return float(self.ent_coef_tensor)
