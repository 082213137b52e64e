"""Environments: gymnasium Env, native VectorEnv and TorchRL EnvBase over one batched simulator."""
