"""Algorithms composed from TorchRL: DQN / Double DQN / SARSA (``q_learning``) and PPO (``ppo``)."""

from .ppo import PPOLearner, make_ppo_learner
from .q_learning import ConfigError, QLearner, make_q_learner
from .sarsa_loss import SARSALoss

__all__ = ["ConfigError", "PPOLearner", "QLearner", "SARSALoss", "make_ppo_learner", "make_q_learner"]
