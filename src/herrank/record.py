"""``herrank record``: roll out a policy on the door env and write the frames as a GIF."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np

from herrank.core.runtime import headless_gl
from herrank.errors import UsageError

#: Policies ``--policy`` accepts by name.
POLICIES = ("scripted", "zero", "random")

Policy = Callable[[dict, np.random.Generator], np.ndarray]


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``record`` subcommand to ``subparsers``; its handler is ``args.func``."""
    p = subparsers.add_parser(
        "record",
        help="record a GIF of a policy on the door env",
        description="Roll out a policy on herrank/AuboDoor-v0 and write the camera frames as a GIF.",
    )
    p.add_argument("--env", default="herrank/AuboDoor-v0", help="env id (default: %(default)s)")
    p.add_argument(
        "--policy",
        default="scripted",
        help=f"policy to roll out: one of {', '.join(POLICIES)}, or a RUN_DIR of herrank train "
        "(its best policy) (default: %(default)s)",
    )
    p.add_argument("--out", required=True, help="output GIF path")
    p.add_argument("--camera", default="scene_cam", help="camera: scene_cam, ee_cam, side_cam or top_cam")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    p.add_argument("--episodes", type=int, default=1, help="episodes to record, back to back")
    p.add_argument("--size", type=int, default=256, help="frame width and height in pixels")
    p.add_argument("--fps", type=float, default=12.5, help="GIF frame rate")
    p.set_defaults(func=run_record)
    return p


def _make_policy(name: str) -> Policy:
    if name == "scripted":
        from herrank.envs.door import scripted_door_action

        return lambda obs, rng: scripted_door_action(obs)
    if name == "zero":
        return lambda obs, rng: np.zeros(4, dtype=np.float32)
    if name == "random":
        return lambda obs, rng: rng.uniform(-1.0, 1.0, size=4).astype(np.float32)
    if (Path(name) / "config.json").is_file():  # a trained run: its best policy
        from herrank.checkpoint import load_policy

        trained = load_policy(name)
        return lambda obs, rng: trained.act(obs)
    raise UsageError(f"unknown policy {name!r}; choose from {', '.join(POLICIES)} or a run directory")


def run_record(args: argparse.Namespace) -> int:
    """Handler of ``herrank record``: writes ``args.out`` and returns the exit code 0."""
    headless_gl()
    import gymnasium as gym
    import imageio.v2 as imageio

    from herrank.envs import register_envs
    from herrank.envs.door import CAMERAS, AuboDoorEnv

    if args.episodes < 1:
        raise UsageError(f"--episodes must be >= 1, got {args.episodes}")
    if not 16 <= args.size <= 480:
        raise UsageError(f"--size must be in 16..480, got {args.size}")
    if args.fps <= 0:
        raise UsageError(f"--fps must be > 0, got {args.fps}")
    if args.camera not in CAMERAS:
        raise UsageError(f"unknown camera {args.camera!r}; choose from {', '.join(CAMERAS)}")
    policy = _make_policy(args.policy)
    register_envs()
    if args.env not in gym.registry:
        raise UsageError(f"unknown env id {args.env!r}")
    out = Path(args.out)
    if out.suffix.lower() != ".gif":
        raise UsageError(f"--out must end in .gif, got {str(out)!r}")
    if not out.parent.exists():
        raise UsageError(f"output directory {str(out.parent)!r} does not exist")

    env = gym.make(args.env)
    try:
        base = env.unwrapped
        if not isinstance(base, AuboDoorEnv):
            raise UsageError(f"record supports the door env only, not {args.env!r}")
        rng = np.random.default_rng(args.seed)
        frames: list[np.ndarray] = []
        for ep in range(args.episodes):
            obs, info = env.reset(seed=args.seed + ep)
            frames.append(base.render_camera(args.camera, args.size, args.size))
            done = False
            while not done:
                obs, _, terminated, truncated, info = env.step(policy(obs, rng))
                frames.append(base.render_camera(args.camera, args.size, args.size))
                done = terminated or truncated
            print(
                f"episode {ep} (seed {args.seed + ep}): hinge {info['hinge_angle']:.3f} rad, "
                f"ee-handle {info['ee_handle_distance']:.3f} m, success {bool(info['is_success'])}"
            )
    finally:
        env.close()
    imageio.mimsave(out, frames,  # type: ignore[arg-type]
                     duration=1000.0 / args.fps, loop=0)
    print(f"wrote {len(frames)} frames to {out}")
    return 0
