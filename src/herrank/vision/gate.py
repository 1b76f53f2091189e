"""The detection-gated door controller (``herrank run --gate``): scan until the handle detector
fires on the end-effector camera, then hand over to the pushing policy.

Each episode starts with the tool at a random point in front of the door (many starts do not see
the handle). The controller scans a fixed serpentine of waypoints around the door's *nominal*
handle position (it does not know the sampled one), checking the camera at every step. When the
gate fires it hands over to the policy for ``push_steps`` steps. An episode succeeds only if the
door ends at the goal *and* the hand-over was not a false positive: a hand-over while the
simulator says the handle is out of view (label 0) counts as a failure whatever happens next.

Gates: ``none`` (the ungated policy, which acts from the start for the same total budget),
``oracle`` (the simulator's label), or a detector ``model.pt``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from herrank.errors import UsageError

#: Random start of the tool relative to the sampled handle (m).
SCAN_START_BOX = ((-0.45, -0.5, -0.4), (-0.25, 0.5, 0.4))
#: Scan waypoints relative to the nominal handle position (m): a serpentine in front of the door.
SCAN_WAYPOINTS = tuple((-0.35, y, z) for z, ys in ((0.2, (-0.25, 0.0, 0.25)), (0.0, (0.25, 0.0, -0.25)),
                                                    (-0.2, (-0.25, 0.0, 0.25))) for y in ys)


@dataclass
class EpisodeResult:
    """One gated episode."""

    episode: int
    gate: str
    handed_over: bool
    handover_step: int
    start_label: int
    handover_label: int
    handover_visible_px: int
    handover_depth: float
    false_handover: bool
    door_at_goal: bool
    success: bool
    hinge: float


class CNNGate:
    """Fires when the detector's handle probability exceeds ``threshold``."""

    def __init__(self, path: str | Path, threshold: float = 0.5) -> None:
        from herrank.vision.fit import load_cnn

        path = Path(path)
        if not path.is_file():
            raise UsageError(f"gate {path} does not exist (a handle detector model.pt, 'oracle' or 'none')")
        self.model, meta = load_cnn(path, "handle")
        self.input_size = int(meta["input_size"])
        self.threshold = threshold

    @torch.no_grad()
    def fires(self, image: np.ndarray) -> bool:
        """Handle in view, by the detector?"""
        from herrank.vision.dataset import resize
        from herrank.vision.model import to_input

        x = to_input(torch.from_numpy(np.array(resize(image, self.input_size)[None])))
        return bool(self.model.predict_proba(x)[0, 1] > self.threshold)


def _scan_action(env: Any, waypoints: np.ndarray, k: int) -> tuple[np.ndarray, int]:
    u: Any = env.unwrapped
    ee = u.ee_position()
    if np.linalg.norm(waypoints[k] - ee) < 0.02:
        k = (k + 1) % len(waypoints)
    move = (waypoints[k] - ee) / 0.05
    peak = float(np.abs(move).max())
    action = np.zeros(4)
    action[:3] = move / max(peak, 1.0)
    return action, k


def run_gated(policy_run: Path, gate: str, episodes: int = 100, seed: int = 0, scan_steps: int = 60,
              push_steps: int = 50, env_id: str = "herrank/AuboDoor-v0", threshold: float = 0.5,
              progress: bool = True) -> tuple[dict[str, Any], list[EpisodeResult]]:
    """Run ``episodes`` seeded episodes with ``gate`` (``none``, ``oracle`` or a model path);
    returns a summary and the per-episode results. Episode ``i`` uses seed ``seed + i`` for the
    door and the start, so every gate sees the same episodes."""
    from herrank.checkpoint import load_policy
    from herrank.envs.make import make_goal_env
    from herrank.vision.handle import HandleLabeler, random_start

    if episodes <= 0 or scan_steps <= 0 or push_steps <= 0:
        raise UsageError("--episodes, --scan-steps and --push-steps must be positive")
    cnn = None if gate in ("none", "oracle") else CNNGate(gate, threshold)
    policy = load_policy(policy_run)
    env = make_goal_env(env_id)
    u: Any = env.unwrapped
    if not hasattr(u, "render_camera"):
        env.close()
        raise UsageError(f"{env_id} has no end-effector camera; the gate needs herrank/AuboDoor-v0")
    labeler = HandleLabeler(u.model, 256, "ee_cam")
    results: list[EpisodeResult] = []
    try:
        for i in tqdm(range(episodes), desc=f"gate {Path(gate).name}", disable=not progress):
            obs, _ = env.reset(seed=seed + i)
            rng = np.random.default_rng([seed, i])
            random_start(env, rng, SCAN_START_BOX)
            obs = u._get_obs()
            nominal = u.handle_position() - (u.model.body_pos[u._frame_body] - u.door_centre)
            waypoints = nominal + np.asarray(SCAN_WAYPOINTS)
            k, t = 0, 0
            ev = labeler.evidence(u.data)
            start_label = int(ev["label"])
            handed = gate == "none"
            while not handed and t < scan_steps:
                if t > 0:
                    ev = labeler.evidence(u.data)
                if gate == "oracle":
                    handed = ev["label"] == 1
                else:
                    handed = cnn.fires(u.render_camera("ee_cam", 256, 256))  # type: ignore[union-attr]
                if handed:
                    break
                action, k = _scan_action(env, waypoints, k)
                obs, *_ = u.step(action)
                t += 1
            info: dict[str, Any] = {"is_success": 0.0, "hinge_angle": u.hinge_angle}
            if handed:
                for _ in range(scan_steps + push_steps if gate == "none" else push_steps):
                    obs, _, _, _, info = u.step(policy.act(obs))
            false = bool(handed and gate != "none" and ev["label"] == 0)
            at_goal = bool(info["is_success"] > 0)
            results.append(EpisodeResult(
                i, gate, bool(handed), t, start_label, int(ev["label"]), int(ev["visible_px"]),
                float(ev["depth"]), false, at_goal, bool(handed and at_goal and not false),
                float(info["hinge_angle"])))
    finally:
        labeler.close()
        env.close()
    n = len(results)
    summary = {
        "gate": gate, "episodes": n, "seed": seed, "scan_steps": scan_steps, "push_steps": push_steps,
        "success_rate": sum(r.success for r in results) / n,
        "handover_rate": sum(r.handed_over for r in results) / n,
        "false_handover_rate": sum(r.false_handover for r in results) / n,
        "door_at_goal_rate": sum(r.door_at_goal for r in results) / n,
        "median_handover_step": float(np.median([r.handover_step for r in results if r.handed_over]))
        if any(r.handed_over for r in results) else None,
        "start_sees_handle_rate": sum(r.start_label == 1 for r in results) / n,
    }
    return summary, results


def write_results(results: list[EpisodeResult], path: Path) -> None:
    """Per-episode CSV."""
    import csv

    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(asdict(results[0])))
        w.writeheader()
        for r in results:
            w.writerow(asdict(r))
