"""PPO on TorchRL (ClipPPOLoss + GAE) with per-start success statistics: TrainPolicy and Evaluate."""

from barc_bench.rl.agent import Agent, build_agent
from barc_bench.rl.config import PPOConfig
from barc_bench.rl.evaluate import EvalResult, evaluate
from barc_bench.rl.success import SuccessMap
from barc_bench.rl.train import Trainer

__all__ = ["Agent", "EvalResult", "PPOConfig", "SuccessMap", "Trainer", "build_agent", "evaluate"]
