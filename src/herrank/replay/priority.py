"""Energy-based prioritisation (EBP, Zhao & Tresp 2018): the trajectory energy of an episode's
achieved goal, stored per episode in the buffer's ``priority`` slot. How it becomes sampling
weights, beside the ranking filter and soft rank priority, is :mod:`herrank.replay.sampler`'s.
"""

from __future__ import annotations

import numpy as np

__all__ = ["trajectory_energy"]


def trajectory_energy(
    achieved_goal: np.ndarray, dt: float, clip_energy: float = 0.5, g: float = 9.81, m: float = 1.0
) -> np.ndarray:
    """EBP trajectory energy of each episode's achieved goal, ``(n,)``.

    As in Zhao & Tresp's ``energy_transition``: per step the potential energy
    ``m g (z_t - z_0)`` plus the kinetic energy ``0.5 m |v_t|^2`` with ``v_t = (ag_t - ag_{t-1})/dt``;
    the first step's energy and every later step's increase are clipped to ``[0, clip_energy]``
    and summed over the episode.

    Args:
        achieved_goal: ``(n, T+1, goal_dim)``; the last axis is xyz (z is up), or xy.
        dt: seconds between steps (0.04 for Fetch: 20 substeps of 0.002 s).
        clip_energy: upper clip of each step's energy increase.
    """
    ag = np.asarray(achieved_goal, dtype=np.float64)
    # planar goals (the 2-D toy envs) have no height and so no potential energy
    height = ag[:, 1:, 2] - ag[:, :1, 2] if ag.shape[-1] >= 3 else np.zeros(ag[:, 1:, 0].shape)
    velocity = np.diff(ag, axis=1) / dt
    total = m * g * height + 0.5 * m * np.sum(velocity**2, axis=-1)  # (n, T)
    transition = total.copy()
    transition[:, 1:] = np.diff(total, axis=1)
    return np.clip(transition, 0.0, clip_energy).sum(axis=1)
