"""Algorithms composed from TorchRL: DQN / Double DQN / SARSA (``q_learning``) and PPO (``ppo``)."""

from ..errors import ConfigError  # re-exported: it lived here before osfd_torchrl.errors
from .exploration import FirstMaxQValueModule, QValueEGreedyModule
from .ppo import PPOLearner, make_ppo_learner
from .q_learning import QLearner, make_q_learner
from .sarsa_loss import SARSALoss

__all__ = ["ConfigError", "FirstMaxQValueModule", "PPOLearner", "QValueEGreedyModule",
           "QLearner", "SARSALoss", "make_ppo_learner", "make_q_learner"]
