"""Tabular Q-learning, vectorised over many robots at once (:mod:`.tabular`)."""

from pipeline.models.qlearning.tabular import TabularQLearner

__all__ = ["TabularQLearner"]
