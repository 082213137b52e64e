"""PPO hyperparameters. The defaults are ppo1's (the released BaRC code's) except for four choices, which
``barc_bench.curricula.RELEASED_PPO`` sets back: 16 envs of 128 steps, no Adam reset, bootstrapped timeouts
and an orthogonal init (``docs/deviations.md``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

INITS = ("orthogonal", "normc")
LATER_OPTIONS = ("target_kl", "critic_init")  # left out of to_dict while None


# the largest settings a run may ask for (beyond them a typo, not an experiment, exhausts the machine)
PPO_LIMITS = {"frames_per_iter": 1_000_000, "num_envs": 4096, "epochs": 1000, "minibatch_size": 1_000_000}


@dataclass
class PPOConfig:
    frames_per_iter: int = 2048
    """Environment frames collected per PPO iteration (split across ``num_envs`` environments)."""
    num_envs: int = 16
    """Batched environments collecting in lock-step (frames_per_iter must be a multiple)."""
    clip_epsilon: float = 0.2
    """PPO ratio clip."""
    epochs: int = 10
    """Optimization epochs over each batch."""
    minibatch_size: int = 64
    """Frames per gradient step."""
    lr: float = 3e-4
    """Adam step size (constant schedule)."""
    adam_eps: float = 1e-5
    """Adam epsilon."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    gamma: float | None = None
    """Discount; None takes the task's ``[ppo] gamma`` (0.998 car, 0.99 quad)."""
    entropy_coeff: float = 0.0
    """Entropy bonus weight."""
    critic_coeff: float = 1.0
    """Value-loss weight (unclipped squared error, as ppo1)."""
    hidden: tuple[int, ...] = (64, 64)
    """Hidden sizes of the separate tanh policy and value MLPs."""
    init_log_std: float = 0.0
    """Initial state-independent log standard deviation (std 1)."""
    normalized_actions: bool = False
    """True: Gaussian in units of the action box's half-widths (std 1 = one half-width per component). False
    (default, as the released code): in the action's physical units (car: std 1 m/s^2 and 1 1/(m s)). On the
    car, True doubled the speed noise and left PPO stuck near the goal (docs/results.md)."""
    obs_clip: float = 5.0
    """Normalized observations are clipped to [-obs_clip, obs_clip]."""
    max_grad_norm: float | None = None
    """Gradient-norm clip (ppo1 used none)."""
    reset_adam: bool = False
    """True: Adam's moments and step count restart at every TrainPolicy call, as in the released code (a new
    MpiAdam every 20 PPO iterations). False (default): Adam's state persists."""
    init: str = "orthogonal"
    """Initial weights of both MLPs (biases 0). "orthogonal" (default): orthogonal, gain sqrt(2) for hidden
    layers, 0.01 for the policy's mean layer and 1 for the value layer. "normc": the released code's (ppo1's
    ``normc_initializer``): Gaussian weights with each unit's incoming weight vector scaled to norm 1 in the
    hidden and value layers and to 0.01 in the mean layer."""
    critic_init: str | None = None
    """Initial weights of the value MLP alone, one of the ``init`` values. None (default): ``init``'s. Splits
    the initialization between the two networks (whose released normc init matters)."""
    log_extremes: bool = False
    """True: each round's PPO log also holds the largest magnitude of every sampled action component
    (``max_abs_action``, before the env's clipping) and observation component (``max_abs_obs``) over the
    round's training batches (CarReleased: evidence that its wide bounds are never reached). False
    (default): no such fields."""
    target_kl: float | None = None
    """Early stop of a PPO iteration's epochs, per seed, once a minibatch's approximate KL exceeds 1.5
    target_kl (SB3's rule). None (default, as the released code and the paper): all epochs run."""
    timeout_terminal: bool = False
    """True: an episode cut at the horizon counts as terminal in GAE (no bootstrap), as in the released code
    (ppo1 saw the TimeLimit's done). False (default): timeouts bootstrap from the value of the last state."""

    def __post_init__(self) -> None:
        for name in ("frames_per_iter", "num_envs", "epochs", "minibatch_size"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise ValueError(f"PPO {name} must be a positive integer, got {getattr(self, name)!r}")
            if getattr(self, name) > PPO_LIMITS[name]:
                raise ValueError(f"PPO {name} = {getattr(self, name)!r} exceeds {PPO_LIMITS[name]:,}")
        if (
            any(not isinstance(h, int) or isinstance(h, bool) or not 1 <= h <= 4096 for h in self.hidden)
            or len(self.hidden) > 16
        ):
            raise ValueError(f"PPO hidden must be at most 16 layers of 1 to 4096 units, got {self.hidden!r}")
        for name in ("lr", "adam_eps", "clip_epsilon"):
            if not getattr(self, name) > 0:
                raise ValueError(f"PPO {name} must be positive, got {getattr(self, name)!r}")
        if not 0 <= self.gae_lambda <= 1 or (self.gamma is not None and not 0 < self.gamma <= 1):
            raise ValueError("PPO gae_lambda must be in [0, 1] and gamma in (0, 1]")
        if self.frames_per_iter % self.num_envs:
            raise ValueError(f"frames_per_iter={self.frames_per_iter} is not a multiple of num_envs={self.num_envs}")
        if self.frames_per_iter % self.minibatch_size:
            raise ValueError("frames_per_iter must be a multiple of minibatch_size")
        if self.target_kl is not None and not self.target_kl > 0:
            raise ValueError(f"PPO target_kl must be positive (or null: no early stop), got {self.target_kl!r}")
        if self.init not in INITS:
            raise ValueError(f"PPO init must be one of {INITS}, got {self.init!r}")
        if self.critic_init is not None and self.critic_init not in INITS:
            raise ValueError(f"PPO critic_init must be one of {INITS} (or null: init's), got {self.critic_init!r}")
        self.hidden = tuple(self.hidden)

    @property
    def steps_per_iter(self) -> int:
        return self.frames_per_iter // self.num_envs

    def to_dict(self) -> dict[str, Any]:
        """All settings, except options added later while they are off (policy files and config.json of
        earlier runs keep their exact content)."""
        d = asdict(self)
        for key in LATER_OPTIONS:
            if d[key] is None:
                del d[key]
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> PPOConfig:
        from barc_bench.specbase import build_config

        config: PPOConfig = build_config(cls, dict(d), "PPO config")
        return config
