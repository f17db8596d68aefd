"""Whose gradients the A3C learner applies, and how much each may weigh (pure, no ROS).

Anybody on the domain can publish on the learner's ``a3c_gradients``, well-formed and of the
current version. The learner node hands each gradient over with its writer's participant
(``writer_ids.participant``) and the gradient; :meth:`GradientIntake.admit` says whether to
apply it and by how much to scale it:

* A worker is its writer's participant, bound to the worker id its first gradient carries: a
  gradient with another id from that participant, or with a bound id from another
  participant, is refused (``worker``), so one process is one worker, whatever ids it sends.
  At most ``max_workers`` are bound; a worker silent for ``forget_after`` seconds is forgotten.
* Clip (with ``refuse_above_clip``): a gradient whose global norm is above ``max_norm`` (the
  workers' own clip, ``max_grad_norm``, beyond rounding) is refused (``clip``): a worker
  following the contract clips every gradient it sends to that norm, so one above it comes
  from a worker that does not (a poisoner sending huge gradients, or a worker configured with
  another ``max_grad_norm`` than the learner's). Without ``refuse_above_clip`` it is scaled
  down to ``max_norm`` instead.
* Norm: a gradient is scaled down to ``max_norm`` and, with ``norm_factor`` > 0, to that many
  times the median norm of the last ``NORM_HISTORY`` gradients applied.
* Rate (with ``rate_factor`` > 0): over the last ``window`` seconds a worker may have at most ``rate_factor`` x the
  median count of the workers active for a whole window (at least two), plus ``rate_slack``:
  a worker sending as fast as it can is refused (``rate``) beyond a typical worker's share.
* Drift (with ``drift_factor`` > 0): each worker's applied gradients are summed with a decay
  of time constant ``drift_tau`` (how far it has pushed the parameters lately); a gradient
  that would take that sum beyond ``drift_factor`` x the median over the active workers is
  refused (``drift``). Honest workers' gradients are noisy and partly cancel; a poisoner
  pushing one way all the time reaches the bound and is held to what keeps it there.

The median-norm and drift bounds are off by default: on sparse-reward FrozenLake they shrank
or refused the rare rewarding gradients honest learning needs, and did not stop a poisoner
anyway (docs/security.md, "What is not guaranteed"). So is the rate bound: on a loaded machine
honest workers run unevenly and one of them crossed it, and it did not stop a poisoner either.
The clip refusal stops a poisoner only while it sends gradients above the clip: one that
scales its gradients to the clip itself is applied (scaled to the clip, its effect is the
same), and nothing here stops it.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import math

import numpy as np

# Applied gradients' norms whose median is the norm bound's reference.
NORM_HISTORY = 256
# How far above ``max_norm`` a clipped gradient's norm may come out of rounding.
CLIP_TOLERANCE = 1e-6


@dataclass
class Worker:
    worker_id: int
    applied: deque = field(default_factory=deque)     # monotonic times of applied gradients
    last_seen: float = 0.0
    since: float = 0.0                 # its first gradient
    drift: np.ndarray | None = None    # its applied gradients, summed with decay
    drift_at: float = 0.0
    refused: set = field(default_factory=set)   # the reasons it was refused for


@dataclass
class GradientIntake:
    max_norm: float = 0.0            # 0: no absolute bound
    refuse_above_clip: bool = False  # refuse (not scale) a gradient above max_norm
    norm_factor: float = 0.0        # 0: no bound relative to the median norm
    rate_factor: float = 0.0        # 0: no rate bound
    rate_slack: int = 10
    window: float = 2.0
    drift_factor: float = 0.0       # 0: no drift bound
    drift_tau: float = 2.0
    max_workers: int = 64
    forget_after: float = 30.0
    workers: dict = field(default_factory=dict)       # participant (or worker id) -> Worker
    norms: deque = field(default_factory=lambda: deque(maxlen=NORM_HISTORY))
    counters: dict = field(default_factory=lambda: {'rejected_worker': 0, 'rejected_rate': 0,
                                                    'rejected_drift': 0, 'rejected_clip': 0,
                                                    'scaled_norm': 0})
    # Whether the last refusal was its worker's first for that reason (to log it once).
    first_refusal: bool = False

    def admit(self, participant: bytes | None, worker_id: int, vector: np.ndarray,
              now: float) -> tuple[str | None, float]:
        """(the reason to refuse the gradient ``vector``, None to apply it; the factor to
        scale it by)."""
        norm = float(np.linalg.norm(vector))
        key = worker_id if participant is None else participant
        worker = self.workers.get(key)
        if worker is None:
            self._forget(now)
            taken = any(w.worker_id == worker_id for w in self.workers.values())
            if taken or len(self.workers) >= self.max_workers:
                return self._refuse('worker')
            worker = self.workers[key] = Worker(worker_id, since=now)
        elif worker.worker_id != worker_id:
            return self._refuse('worker')
        worker.last_seen = now
        if self.refuse_above_clip and self.max_norm > 0 and \
                norm > self.max_norm * (1.0 + CLIP_TOLERANCE):
            return self._refuse('clip', worker)
        while worker.applied and now - worker.applied[0] > self.window:
            worker.applied.popleft()
        if self.rate_factor > 0 and \
                len(worker.applied) >= self.rate_factor * self._median_count(now) + self.rate_slack:
            return self._refuse('rate', worker)
        bound = self.norm_factor * float(np.median(self.norms)) \
            if self.norms and self.norm_factor > 0 else np.inf
        if self.max_norm > 0:
            bound = min(bound, self.max_norm)
        scale = 1.0
        if norm > bound > 0:
            scale = bound / norm
            self.counters['scaled_norm'] += 1
        drift = self._drift(worker, now)
        if drift is not None and self.drift_factor > 0:
            pushed = drift + scale * vector
            others = [float(np.linalg.norm(self._drift(w, now)))
                      for w in self.workers.values() if w.drift is not None
                      and now - w.last_seen <= self.window]
            if len(others) >= 2 and float(np.linalg.norm(pushed)) > \
                    self.drift_factor * float(np.median(others)) + norm * scale:
                return self._refuse('drift', worker)
        worker.drift = scale * vector if drift is None else drift + scale * vector
        worker.applied.append(now)
        self.norms.append(norm * scale)
        return None, scale

    def _drift(self, worker: Worker, now: float) -> np.ndarray | None:
        """The worker's decayed sum, decayed to ``now``."""
        if worker.drift is not None and now > worker.drift_at:
            worker.drift = worker.drift * math.exp(-(now - worker.drift_at) / self.drift_tau)
        worker.drift_at = now
        return worker.drift

    def _median_count(self, now: float) -> float:
        """The median count of the workers active for a whole window (one that joined
        lately has a short count), or no bound while there are fewer than two."""
        established = [len(w.applied) for w in self.workers.values()
                       if now - w.last_seen <= self.window and now - w.since >= self.window]
        return float(np.median(established)) if len(established) >= 2 else np.inf

    def _forget(self, now: float) -> None:
        for key in [k for k, w in self.workers.items() if now - w.last_seen > self.forget_after]:
            del self.workers[key]

    def _refuse(self, reason: str, worker: Worker | None = None) -> tuple[str, float]:
        self.counters[f'rejected_{reason}'] += 1
        self.first_refusal = worker is not None and reason not in worker.refused
        if worker is not None:
            worker.refused.add(reason)
        return reason, 0.0
