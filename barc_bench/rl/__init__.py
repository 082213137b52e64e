"""PPO (TorchRL's GAE, ClipPPOLoss's objective) for populations of seeds, with per-start success statistics:
TrainPolicy and Evaluate."""

from barc_bench.rl.agent import Agent
from barc_bench.rl.config import PPOConfig
from barc_bench.rl.rollouts import EvalResult, evaluate
from barc_bench.rl.success import SuccessMap
from barc_bench.rl.train import PopulationTrainer

__all__ = ["Agent", "EvalResult", "PPOConfig", "PopulationTrainer", "SuccessMap", "evaluate"]
