"""Gymnasium environments: ``TendonWalker-v0`` (:class:`.tendon_walker.TendonWalkerEnv`)."""

from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv

__all__ = ["TendonWalkerEnv"]
