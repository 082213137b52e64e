"""BaRC: backward reachability curriculum (paper Algorithm 1), read top to bottom in :meth:`BaRC.outer_iteration`.

Algorithm 1 (the paper's, with old_starts starting empty here: docs/deviations.md)::

    starts <- {s_g}; old_starts <- {}
    for i in 1 .. N_iter:                                      (the runner: one outer iteration per log row)
        starts_set <- ExpandBackwards(starts, T)
        repeat:
            rho <- Sample(starts_set, N_new) u Sample(old_starts, N_old)
            pi, success_map <- TrainPolicy(rho, pi)            (the runner, batched over a population)
            starts <- Select(success_map, C_select)
            old_starts <- old_starts u starts
            frac <- Evaluate(rho, pi)                          (the runner, batched)
        until frac >= C_pass

Evaluate is the fraction of rho from which the current policy (deterministic, mean actions) reaches the goal,
as the paper's Algorithm 1 says; the released code used |selected| / |rho| from the training episodes
instead (``pass_criterion = "selected"``), which counts every start without a finished training episode as a
failure. ``max_rounds`` caps the repeat loop (the paper has no cap; the run's frame budget still ends it).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from barc_bench.curricula.base import (
    GrowingCurriculum,
    Round,
    RoundEnd,
    Train,
    from_tensor,
    select,
    to_tensor,
    valid_starts,
)
from barc_bench.kindbase import TaskLogic
from barc_bench.models import from_spec
from barc_bench.reach import ReachableSet, expand_backwards
from barc_bench.reach.certify import reaches_target
from barc_bench.spec import TaskSpec


@dataclass
class BaRCConfig:
    n_new: int = 200
    """N_new: starts sampled from the BRS per round."""
    n_old: int = 100
    """N_old: starts replayed from old_starts per round (uniform, with replacement)."""
    horizon: float | None = None
    """T (s): BRS horizon per expansion; None takes the task's ``curriculum.horizon`` (0.1 s)."""
    horizon_schedule: list[float] | None = None
    """[T_first, T_last, n]: a growing T instead of ``horizon``. The k-th outer iteration (k = 0, 1, ...) expands
    by T_first + (T_last - T_first) min(k, n) / n, so T_last from iteration n on (a fork of the released code
    grew T from 0.1 s to 0.5 s over 20 iterations). None: the fixed ``horizon``. Not in the paper."""
    c_pass: float = 0.5
    """C_pass: fraction of rho from which the policy reaches the goal needed to end the outer iteration."""
    c_select: float = 0.5
    """C_select: a start is selected when its training success rate is >= this."""
    ppo_iters: int = 20
    """N_TP: PPO iterations per TrainPolicy round."""
    max_rounds: int = 10
    """Rounds per outer iteration before it ends without passing; 0: no cap, loop until the stage passes (the
    paper; the run's frame budget still ends it)."""
    pass_criterion: str = "evaluate"
    """"evaluate": frac = Evaluate(rho, pi), deterministic rollouts from every start of rho (Algorithm 1);
    "selected": the released code's |selected| / |unique starts of rho| from the training episodes."""
    sampler: str | None = None
    """How rho's new starts are drawn from the BRS; None takes the task's ``curriculum.sampler``. "rejection":
    uniform in the BRS (the paper); "contour_edges": the released code's default, 5 N_new uniform draws in the
    BRS box enlarged by 20 % of each bound's magnitude, resampled with replacement by weight
    1 / |sum of subsystem values| (near the summed zero level, not required inside the BRS)."""
    certify: bool | None = None
    """Keep only BRS samples that reach the current starts' neighbourhoods within T under the full curriculum
    model (``reach.certify``); None takes the task's ``curriculum.certify``. Not in the paper."""


SAMPLERS = ("rejection", "contour_edges")
PASS_CRITERIA = ("evaluate", "selected")
CERTIFY_TRIES = 20  # extra batches of 2 N_new BRS samples drawn to find N_new certified ones


def contour_edges(
    brs: ReachableSet, n: int, rng: np.random.Generator, reject: Callable[[np.ndarray], np.ndarray]
) -> np.ndarray:
    """The released code's default BRS sampler: 5n uniform draws in the BRS bounding box enlarged by 20 % of
    each bound's magnitude (clipped to the model's box; periodic axes as they are), minus rejected states,
    then n draws with replacement weighted by 1 / |sum of the subsystem values| (ties broken at 1e-12)."""
    model = brs.model
    lo, hi = brs.bounds
    lo2, hi2 = lo - 0.2 * np.abs(lo), hi + 0.2 * np.abs(hi)
    fixed = np.array(model.periodic)
    lo2 = np.where(fixed, lo, np.maximum(lo2, model.state_lo))
    hi2 = np.where(fixed, hi, np.minimum(hi2, model.state_hi))
    cand = model.wrap(rng.uniform(lo2, hi2, size=(5 * n, len(lo))))
    cand = cand[~np.asarray(reject(cand), dtype=bool)]
    if len(cand) == 0:
        raise RuntimeError("contour_edges sampling: every candidate was rejected")
    w = 1.0 / np.maximum(np.abs(brs.value_sum(cand)), 1e-12)
    w[~np.isfinite(w)] = 0.0
    return cand[rng.choice(len(cand), size=n, replace=True, p=w / w.sum())]


def _check_schedule(config: BaRCConfig) -> None:
    sched = config.horizon_schedule
    ok = isinstance(sched, (list, tuple)) and len(sched) == 3
    ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in sched)
    if not ok or not (sched[0] > 0 and sched[1] > 0 and sched[2] >= 1 and float(sched[2]).is_integer()):
        raise ValueError(f"BaRC horizon_schedule must be [T_first > 0, T_last > 0, iterations >= 1], got {sched!r}")
    if config.horizon is not None:
        raise ValueError("BaRC takes horizon or horizon_schedule, not both")


class BaRC(GrowingCurriculum):
    name = "barc"

    def __init__(self, spec: TaskSpec, task: TaskLogic, config: BaRCConfig, rng: np.random.Generator):
        super().__init__(spec, task, config, rng)
        self.model = from_spec(spec)
        table = spec["curriculum"]
        self.sampler = config.sampler if config.sampler is not None else table.get("sampler", "rejection")
        self.certify = config.certify if config.certify is not None else bool(table.get("certify", False))
        if self.sampler not in SAMPLERS:
            raise ValueError(f"BaRC sampler must be one of {SAMPLERS}, got {self.sampler!r}")
        if config.pass_criterion not in PASS_CRITERIA:
            raise ValueError(f"BaRC pass_criterion must be one of {PASS_CRITERIA}, got {config.pass_criterion!r}")
        if config.max_rounds < 0:
            raise ValueError(f"BaRC max_rounds must be >= 0 (0: no cap), got {config.max_rounds}")
        if config.horizon_schedule is not None:
            _check_schedule(config)
        self.expansions = 0  # outer iterations begun (the schedule's k)
        self.brs = None  # the current outer iteration's starts_set
        self._open: dict[str, Any] | None = None  # the running iteration: the BRS's starts, rounds done

    def outer_iteration(self, resume: dict[str, Any] | None = None) -> Round:
        """One outer iteration of Algorithm 1 (see the module docstring), stepped by the runner; ``resume``
        (:meth:`open_state` of an interrupted one) recomputes its starts_set from the starts it was expanded
        from and goes on with the next round."""
        cfg = self.config
        brs_from = self.starts if resume is None else from_tensor(resume["brs_from"])
        done = 0 if resume is None else int(resume["rounds"])
        if resume is None:
            horizon, self.expansions = self.horizon(self.expansions), self.expansions + 1
        else:  # an interrupted iteration keeps its T (the schedule's counter already counts it)
            horizon = float(resume["horizon"]) if "horizon" in resume else cfg.horizon
        # starts_set <- ExpandBackwards(starts, T)
        self.brs = expand_backwards(self.model, brs_from, horizon)
        lo, hi = self.brs.bounds
        stage = {"brs_bounds": [lo.tolist(), hi.tolist()], "brs_from": len(brs_from)}
        self._open = {"brs_from": brs_from, "rounds": done, "horizon": horizon}
        for rounds in itertools.count(done + 1):
            # rho <- Sample(starts_set, N_new) u Sample(old_starts, N_old)
            new, info = self.sample_starts_set(cfg.n_new)
            rho = self.with_replay(new)
            # pi, success_map <- TrainPolicy(rho, pi); frac <- Evaluate(rho, pi)
            trained = yield Train(rho, evaluate=True)
            success_map = trained.success_map
            if trained.evaluated is None:
                raise ValueError("BaRC needs Evaluate(rho, pi): the success per start of rho (the paper's Evaluate)")
            # starts <- Select(success_map, C_select); old_starts <- old_starts u starts
            selected = select(success_map, cfg.c_select)
            self.keep(selected)
            frac = float(np.mean(trained.evaluated))
            unique = len(np.unique(success_map.starts, axis=0))
            frac_released = len(np.unique(selected, axis=0)) / unique if len(selected) else 0.0
            # until frac >= C_pass
            passed = (frac if cfg.pass_criterion == "evaluate" else frac_released) >= cfg.c_pass
            log = {
                "round": rounds,
                "frac_successful": frac,
                "frac_selected": len(selected) / len(success_map.starts),
                "frac_selected_unique": frac_released,
                "passed": passed,
                "n_starts": len(self.starts),
                "n_old_starts": len(self.old_starts),
                **info,
            }
            self._open["rounds"] = rounds
            yield RoundEnd(log, done=passed or (cfg.max_rounds > 0 and rounds >= cfg.max_rounds), stage=stage)

    def horizon(self, k: int) -> float | None:
        """T of the k-th outer iteration (k = 0, 1, ...); None: the task's ``curriculum.horizon``."""
        if self.config.horizon_schedule is None:
            return self.config.horizon
        first, last, n = self.config.horizon_schedule
        return first + (last - first) * min(k, int(n)) / int(n)

    def open_state(self) -> dict[str, Any] | None:
        if self._open is None:
            return None
        held = {"brs_from": to_tensor(self._open["brs_from"]), "rounds": self._open["rounds"]}
        if self.config.horizon_schedule is not None:  # (fixed-T checkpoints keep their old contents)
            held["horizon"] = self._open["horizon"]
        return held

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        if self.config.horizon_schedule is not None:
            state["expansions"] = self.expansions
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.expansions = int(state.get("expansions", 0))

    def sample_starts_set(self, n: int) -> tuple[np.ndarray, dict]:
        """``n`` new starts from the current BRS (by the configured sampler; only valid starts), and the log
        fields: the fraction of them that truly reach the current starts within T under the full curriculum
        model, and with ``certify`` how many certified ones were kept."""
        invalid = lambda s: ~valid_starts(self.task, s)  # noqa: E731
        draw = (
            (lambda k: self.brs.sample(k, self.rng, reject=invalid))
            if self.sampler == "rejection"
            else (lambda k: contour_edges(self.brs, k, self.rng, invalid))
        )
        new = draw(n)
        ok = reaches_target(self.model, self.starts, new, self.brs.horizon)
        info = {"certified_fraction": float(ok.mean())}
        if self.certify:
            kept, tries = [new[ok]], 0
            while sum(len(k) for k in kept) < n and tries < CERTIFY_TRIES:
                more = draw(2 * n)
                kept.append(more[reaches_target(self.model, self.starts, more, self.brs.horizon)])
                tries += 1
            new = np.concatenate(kept)[:n]
            info["certified_kept"] = len(new)
            if len(new) < n:  # too few certified states: fill with plain BRS samples (logged)
                new = np.concatenate([new, draw(n - len(new))])
        return new, info
