"""herrank: DDPG + HER with experience ranking for goal-conditioned robot manipulation."""

# Headless rendering: mujoco picks its GL backend when first imported, so set it before any
# herrank module (or gymnasium_robotics) imports mujoco. A user's own MUJOCO_GL wins.
from herrank.core.runtime import headless_gl

headless_gl()

from herrank.envs import register_envs  # noqa: E402

register_envs()

__version__ = "0.1.0"


def load_policy(run_dir: str, which: str = "best"):  # noqa: ANN201 - re-exported
    """Load a trained deterministic policy from ``run_dir`` (see :func:`herrank.checkpoint.load_policy`)."""
    from herrank.checkpoint import load_policy as _load

    return _load(run_dir, which=which)


__all__ = ["load_policy", "register_envs", "__version__"]
