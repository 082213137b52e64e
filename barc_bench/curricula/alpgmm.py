"""ALP-GMM (Portelas et al., CoRL 2019, "Teacher algorithms for curriculum learning of Deep RL in continuously
parameterized environments"), as a curriculum over start states.

The teacher's task parameters are start states, normalized to [0, 1] over the task's state box
(``task.state_low`` to ``task.state_high``). Each round:

- rho <- ``n_new`` starts: with probability ``random_ratio`` (and always while the history holds fewer than
  ``fit_rate`` starts) a uniform draw in the box; otherwise a draw from the Gaussian mixture's component k,
  chosen with probability proportional to its mean absolute learning progress (ALP), clipped to the box;
  starts that a reset refuses (collisions) are drawn again;
- TrainPolicy(rho) -> each start's competence c (training success rate);
- ALP of a start = |c - c_old|, c_old the competence of its nearest start in the history (Euclidean, in
  normalized coordinates; 0 for the first);
- the (start, ALP) pairs join the history; the mixture is refit on the last ``fit_rate`` pairs, with 2 to
  ``max_components`` full-covariance components, the one of lowest AIC kept.

Hyperparameters are the reference code's (``flowersteam/teachDeepRL``, ``TeachMyAgent``'s ``alp_gmm.py``):
fit on the last 250 pairs, 2 to 10 components by AIC, 20 % random draws, a component chosen in proportion to
its mean ALP (uniformly when all are 0). Deviations:

- its tasks are environment parameters, here start states, and its competence the episode return normalized,
  here the training success rate of a start over its episodes of the round;
- it refits every 250 episodes, here after every round (``n_new`` = 200 starts, each several episodes);
- its nearest neighbour and mixture live in the raw parameter space, here in coordinates normalized to the
  state box (the state components have different units);
- the mixture is this module's EM (numpy with elementwise linear algebra: k-means++ starts, ``em_iters``
  iterations, a 1e-6 covariance floor), not scikit-learn's, drawn with the curriculum's own RNG, so that a
  ``--portable`` run draws the same starts on every CPU.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from barc_bench.curricula.base import Curriculum, Round, RoundEnd, Train, from_tensor, to_tensor, valid_starts


@dataclass
class ALPGMMConfig:
    n_new: int = 200
    """Starts per round (the replay of the growing curricula is ALP-GMM's history, sampled by the mixture)."""
    fit_rate: int = 250
    """Pairs the mixture is fit on (the reference's ``fit_rate``); before that many, draws are uniform."""
    max_components: int = 10
    """The largest mixture tried (2 .. max_components, by AIC; the reference's ``max_k``)."""
    random_ratio: float = 0.2
    """Share of uniform draws once the mixture exists (the reference's ``random_task_ratio``)."""
    em_iters: int = 50
    """EM iterations per fit."""
    ppo_iters: int = 20
    """PPO iterations per round (one round per outer iteration)."""


@dataclass
class Mixture:
    """A fitted Gaussian mixture over (normalized start, ALP): weights (k,), means (k, d + 1), covariances
    (k, d + 1, d + 1)."""

    weights: np.ndarray
    means: np.ndarray
    covs: np.ndarray


# The mixture's linear algebra is written with elementwise operations and reductions only (no BLAS or LAPACK,
# whose kernels are chosen by CPU), so that a --portable run draws the same starts on every machine.
def _cholesky(a: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor of a symmetric positive definite (d, d) matrix."""
    d = len(a)
    low = np.zeros_like(a)
    for j in range(d):
        s = a[j, j] - (low[j, :j] ** 2).sum()
        low[j, j] = np.sqrt(max(s, 1e-12))
        for i in range(j + 1, d):
            low[i, j] = (a[i, j] - (low[i, :j] * low[j, :j]).sum()) / low[j, j]
    return low


def _forward(low: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``low^-1 b`` for a lower-triangular (d, d) ``low`` and (d, n) ``b``, by forward substitution."""
    z = np.zeros_like(b)
    for i in range(len(low)):
        z[i] = (b[i] - (low[i, :i, None] * z[:i]).sum(0)) / low[i, i]
    return z


def _outer_sum(w: np.ndarray, u: np.ndarray) -> np.ndarray:
    """sum_n w_n u_n u_n^T for (n,) weights and (n, d) rows."""
    return (w[:, None, None] * u[:, :, None] * u[:, None, :]).sum(0)


def _log_density(x: np.ndarray, m: Mixture) -> np.ndarray:
    """log(weight_k N(x | mean_k, cov_k)) for every row of ``x`` and component k: (n, k)."""
    out = np.empty((len(x), len(m.weights)))
    for k in range(len(m.weights)):
        chol = _cholesky(m.covs[k])
        z = _forward(chol, (x - m.means[k]).T)
        logdet = 2.0 * np.log(np.diag(chol)).sum()
        out[:, k] = np.log(m.weights[k]) - 0.5 * ((z**2).sum(0) + logdet + x.shape[1] * np.log(2 * np.pi))
    return out


def fit_mixture(x: np.ndarray, k: int, rng: np.random.Generator, iters: int) -> tuple[Mixture, float]:
    """A k-component full-covariance mixture of the rows of ``x`` by EM (k-means++ starts), and its AIC."""
    n, d = x.shape
    centres = [x[rng.integers(n)]]
    for _ in range(1, k):
        d2 = np.min([((x - c) ** 2).sum(1) for c in centres], axis=0)
        centres.append(x[rng.choice(n, p=d2 / d2.sum())] if d2.sum() > 0 else x[rng.integers(n)])
    floor = 1e-6 * np.eye(d)
    spread = _outer_sum(np.full(n, 1.0 / n), x - x.mean(0)) + floor
    m = Mixture(np.full(k, 1.0 / k), np.array(centres), np.array([spread] * k))
    for _ in range(iters):
        log_p = _log_density(x, m)
        top = log_p.max(1, keepdims=True)
        resp = np.exp(log_p - top)
        resp /= resp.sum(1, keepdims=True)
        nk = resp.sum(0) + 1e-12
        means = (resp[:, :, None] * x[:, None, :]).sum(0) / nk[:, None]
        covs = np.array([_outer_sum(resp[:, j] / nk[j], x - means[j]) + floor for j in range(k)])
        m = Mixture(nk / n, means, covs)
    log_p = _log_density(x, m)
    top = log_p.max(1, keepdims=True)
    log_lik = float((top[:, 0] + np.log(np.exp(log_p - top).sum(1))).sum())
    n_params = (k - 1) + k * d + k * d * (d + 1) / 2
    return m, 2.0 * n_params - 2.0 * log_lik


class ALPGMM(Curriculum):
    name = "alp-gmm"

    def __init__(self, spec: Any, task: Any, config: ALPGMMConfig, rng: np.random.Generator):
        super().__init__(spec, task, config, rng)
        self.low, self.high = np.asarray(task.state_low, float), np.asarray(task.state_high, float)
        d = len(self.low)
        self.history = np.empty((0, d))  # normalized starts
        self.competence = np.empty(0)
        self.alp = np.empty(0)
        self.mixture: Mixture | None = None

    # -- sampling ---------------------------------------------------------------------------------------
    def _draw(self, n: int) -> np.ndarray:
        """``n`` normalized starts: uniform, or from the mixture's components weighted by their mean ALP."""
        cfg, d = self.config, len(self.low)
        out = self.rng.uniform(size=(n, d))
        if self.mixture is None:
            return out
        from_mixture = self.rng.uniform(size=n) >= cfg.random_ratio
        alp = np.maximum(self.mixture.means[:, -1], 0.0)
        p = alp / alp.sum() if alp.sum() > 0 else np.full(len(alp), 1.0 / len(alp))
        for i in np.flatnonzero(from_mixture):
            k = self.rng.choice(len(p), p=p)
            draw = self.mixture.means[k] + (_cholesky(self.mixture.covs[k]) * self.rng.standard_normal(d + 1)).sum(1)
            out[i] = draw[:d]
        return np.clip(out, 0.0, 1.0)

    def sample_starts(self, n: int) -> np.ndarray:
        """``n`` starts a reset accepts (states, not normalized), drawn as :meth:`_draw` says."""
        got = np.empty((0, len(self.low)))
        for _ in range(100):
            states = self.low + self._draw(2 * n) * (self.high - self.low)
            got = np.concatenate([got, states[valid_starts(self.task, states)]])
            if len(got) >= n:
                return got[:n]
        raise RuntimeError(f"ALP-GMM: fewer than {n} valid starts in 100 draws of {2 * n}")

    # -- learning progress --------------------------------------------------------------------------------
    def update(self, starts: np.ndarray, competence: np.ndarray) -> np.ndarray:
        """Add starts with their competence to the history; their ALP against their nearest earlier start."""
        x = (starts - self.low) / np.where(self.high > self.low, self.high - self.low, 1.0)
        alp = np.zeros(len(x))
        if len(self.history):
            nearest = np.argmin(((x[:, None, :] - self.history[None]) ** 2).sum(-1), axis=1)
            alp = np.abs(competence - self.competence[nearest])
        self.history = np.concatenate([self.history, x])
        self.competence = np.concatenate([self.competence, competence])
        self.alp = np.concatenate([self.alp, alp])
        if len(self.history) >= self.config.fit_rate:
            data = np.column_stack([self.history, self.alp])[-self.config.fit_rate :]
            fits = [
                fit_mixture(data, k, self.rng, self.config.em_iters) for k in range(2, self.config.max_components + 1)
            ]
            self.mixture = min(fits, key=lambda f: f[1])[0]
        return alp

    def outer_iteration(self, resume: dict | None = None) -> Round:
        """One round per outer iteration: rho <- ALP-GMM's n_new starts; TrainPolicy(rho); the history gains
        each start's competence and ALP, and the mixture is refit. (``resume`` is never given.)"""
        rho = self.sample_starts(self.config.n_new)
        trained = yield Train(rho)
        assert trained is not None  # the runner answers every Train
        smap = trained.success_map
        rate = smap.success_rate
        seen = np.isfinite(rate)
        alp = self.update(smap.starts[seen], rate[seen])
        yield RoundEnd(
            {
                "n_starts": len(rho),
                "n_old_starts": 0,
                "mean_alp": float(alp.mean()) if len(alp) else 0.0,
                "components": 0 if self.mixture is None else len(self.mixture.weights),
            },
            done=True,
        )

    def state_dict(self) -> dict[str, Any]:
        state: dict[str, Any] = {k: to_tensor(getattr(self, k)) for k in ("history", "competence", "alp")}
        if self.mixture is not None:
            state["mixture"] = {k: to_tensor(getattr(self.mixture, k)) for k in ("weights", "means", "covs")}
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for k in ("history", "competence", "alp"):
            setattr(self, k, from_tensor(state[k]))
        mix = state.get("mixture")
        self.mixture = None if mix is None else Mixture(*(from_tensor(mix[k]) for k in ("weights", "means", "covs")))
