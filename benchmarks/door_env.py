"""Benchmark of herrank/AuboDoor-v0: speed next to FetchReach-v4, rendering, scripted policy.

Run single-threaded from the repository root:

    OMP_NUM_THREADS=1 MUJOCO_GL=egl python benchmarks/door_env.py

Writes ``benchmarks/results/door_env.json`` and the still ``docs/door_scene.png``.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import gymnasium as gym  # noqa: E402
import gymnasium_robotics  # noqa: E402
import imageio.v2 as imageio  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from herrank.envs import register_envs  # noqa: E402
from herrank.envs.door import CAMERAS, AuboDoorEnv, push_handle, scripted_door_action  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def steps_per_second(env_id: str, steps: int, repeats: int, seed: int = 0) -> dict:
    """Median env steps/s over ``repeats`` runs of ``steps`` random-action steps (resets included)."""
    env = gym.make(env_id)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
        rates.append(steps / (time.perf_counter() - t0))
    env.close()
    return {"median": statistics.median(rates), "all": rates, "steps": steps}


def render_ms(frames: int, repeats: int) -> dict:
    """Median milliseconds per 256x256 frame for each camera (renderer already created)."""
    env = AuboDoorEnv()
    obs, _ = env.reset(seed=0)
    for _ in range(15):
        obs, *_ = env.step(scripted_door_action(obs))
    out = {}
    for cam in CAMERAS:
        env.render_camera(cam)  # warm up (creates the renderer)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(frames):
                env.render_camera(cam, 256, 256)
            times.append(1000.0 * (time.perf_counter() - t0) / frames)
        out[cam] = {"median_ms": statistics.median(times), "all_ms": times}
    env.close()
    return out


def policy_stats(policy: str, episodes: int, seed0: int) -> dict:
    """Final hinge angle / distance / success over seeded episodes of a named policy."""
    env = AuboDoorEnv()
    rng = np.random.default_rng(seed0)
    hinge, dist, success, first_open, start_dist = [], [], [], [], []
    for i in range(episodes):
        obs, info = env.reset(seed=seed0 + i)
        start_dist.append(info["ee_handle_distance"])
        opened_at = None
        for t in range(50):
            if policy == "scripted":
                action = scripted_door_action(obs)
            elif policy == "zero":
                action = np.zeros(4)
            else:
                action = rng.uniform(-1.0, 1.0, 4)
            obs, _, _, _, info = env.step(action)
            if opened_at is None and info["hinge_angle"] > 0.05:
                opened_at = t + 1
        hinge.append(info["hinge_angle"])
        dist.append(info["ee_handle_distance"])
        success.append(info["is_success"])
        first_open.append(opened_at)
    env.close()
    hinge_a, dist_a = np.array(hinge), np.array(dist)
    closed = dist_a[hinge_a <= 0.05]
    opened_steps = [s for s in first_open if s is not None]
    return {
        "episodes": episodes,
        "seeds": [seed0, seed0 + episodes - 1],
        "opened_frac": float(np.mean(hinge_a > 0.05)),
        "success_frac": float(np.mean(success)),
        "final_hinge_percentiles_0_50_100": np.percentile(hinge_a, [0, 50, 100]).tolist(),
        "steps_to_open_median_max": (
            [float(np.median(opened_steps)), int(max(opened_steps))] if opened_steps else None
        ),
        "closed_final_distance_quartiles": (
            np.percentile(closed, [25, 50, 75]).tolist() if closed.size else None
        ),
        "start_distance_min_median_max": np.percentile(start_dist, [0, 50, 100]).tolist(),
    }


def force_calibration() -> list[dict]:
    """Hinge angle after a force along the door normal at the handle, once the door is at rest."""
    env = AuboDoorEnv()
    rows = []
    for force, seconds in [
        (2.0, 1.0),
        (4.0, 1.0),
        (5.0, 1.0),
        (6.0, 1.0),
        (10.0, 0.1),
        (15.0, 0.2),
        (20.0, 0.2),
    ]:
        hinge = push_handle(env, force, seconds)
        rows.append({"force_N": force, "seconds": seconds, "hinge_rad": hinge})
    env.close()
    return rows


def save_still(path: Path) -> float:
    """Scene-camera image of the scripted policy mid-push; returns the hinge angle shown."""
    env = AuboDoorEnv()
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        obs, _, _, _, info = env.step(scripted_door_action(obs))
        if info["hinge_angle"] > 0.12:
            break
    imageio.imwrite(path, env.render_camera("scene_cam", 480, 480))
    env.close()
    return info["hinge_angle"]


def main() -> None:
    """Measure and write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="steps per speed repeat")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "door_env.json"))
    args = ap.parse_args()
    register_envs()
    gym.register_envs(gymnasium_robotics)

    results: dict = {
        "command": "OMP_NUM_THREADS=1 MUJOCO_GL=egl python benchmarks/door_env.py",
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
            "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
            "mujoco_gl": os.environ.get("MUJOCO_GL"),
        },
        "versions": {
            "mujoco": mujoco.__version__,
            "gymnasium": gym.__version__,
            "gymnasium_robotics": gymnasium_robotics.__version__,
        },
    }
    results["steps_per_second"] = {
        env_id: steps_per_second(env_id, args.steps, args.repeats)
        for env_id in ("herrank/AuboDoor-v0", "FetchReach-v4")
    }
    results["render_ms_256"] = render_ms(frames=30, repeats=args.repeats)
    results["scripted"] = policy_stats("scripted", 100, 0)
    results["zero"] = policy_stats("zero", 100, 0)
    results["random"] = policy_stats("random", 400, 10000)
    results["force_calibration"] = force_calibration()
    still = ROOT / "docs" / "door_scene.png"
    still.parent.mkdir(exist_ok=True)
    results["still"] = {"path": "docs/door_scene.png", "hinge_rad": save_still(still)}

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    sps = results["steps_per_second"]
    print(
        f"steps/s: door {sps['herrank/AuboDoor-v0']['median']:.0f}, "
        f"FetchReach {sps['FetchReach-v4']['median']:.0f}"
    )
    for cam, r in results["render_ms_256"].items():
        print(f"render {cam}: {r['median_ms']:.1f} ms/frame")
    s = results["scripted"]
    print(
        f"scripted: opened {s['opened_frac']:.2f}, success {s['success_frac']:.2f}; "
        f"zero opened {results['zero']['opened_frac']:.2f}; "
        f"random opened {results['random']['opened_frac']:.3f}, closed-distance quartiles "
        f"{np.round(results['random']['closed_final_distance_quartiles'], 3).tolist()}"
    )
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
