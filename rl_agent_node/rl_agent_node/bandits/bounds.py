"""What theory says the regret of a K-armed bandit instance should be.

- Lai and Robbins (1985): any strategy whose regret is o(T^b) for every b > 0 on every
  instance has, asymptotically, E[regret(T)] >= (sum over suboptimal a of
  Delta_a / KL(theta_a, theta*)) ln T, Delta_a = theta* - theta_a and KL the Kullback-Leibler
  divergence between the arms' reward distributions. An asymptotic statement: at finite T a
  strategy may sit below it.
- Auer, Cesa-Bianchi and Fischer (2002), Theorem 1: UCB1 with rewards in [0, 1] has
  E[regret(T)] <= 8 sum_a ln T / Delta_a + (1 + pi^2 / 3) sum_a Delta_a, for every T.
"""
from __future__ import annotations

import math

import numpy as np


def gaps(theta) -> np.ndarray:
    theta = np.asarray(theta, dtype=np.float64)
    return theta.max() - theta


def kl_bernoulli(p, q) -> np.ndarray:
    """KL(Bernoulli(p) || Bernoulli(q)), elementwise; infinite when q is 0 or 1 and p is not."""
    p, q = np.asarray(p, dtype=np.float64), np.asarray(q, dtype=np.float64)
    with np.errstate(divide='ignore', invalid='ignore'):
        a = np.where(p > 0, p * np.log(p / q), 0.0)
        b = np.where(p < 1, (1 - p) * np.log((1 - p) / (1 - q)), 0.0)
    return a + b


def lai_robbins_constant(theta, distribution: str = 'bernoulli',
                         reward_std: float = 1.0) -> float:
    """sum over suboptimal arms of Delta_a / KL(theta_a, theta*): the factor of ln T."""
    theta = np.asarray(theta, dtype=np.float64)
    delta = gaps(theta)
    sub = delta > 0
    if distribution == 'bernoulli':
        kl = kl_bernoulli(theta[sub], theta.max())
    else:   # equal-variance Gaussians
        kl = delta[sub] ** 2 / (2.0 * reward_std ** 2)
    with np.errstate(divide='ignore'):
        return float(np.sum(np.where(np.isinf(kl), 0.0, delta[sub] / kl)))


def lai_robbins(theta, t, distribution: str = 'bernoulli', reward_std: float = 1.0):
    """The asymptotic lower bound at pull count(s) ``t``."""
    return lai_robbins_constant(theta, distribution, reward_std) * np.log(np.asarray(t, float))


def ucb1_bound(theta, t):
    """Auer et al. (2002)'s finite-time upper bound on UCB1's expected regret at ``t``."""
    delta = gaps(theta)
    sub = delta[delta > 0]
    return (8.0 * np.sum(1.0 / sub) * np.log(np.asarray(t, float))
            + (1.0 + math.pi ** 2 / 3.0) * np.sum(sub))
