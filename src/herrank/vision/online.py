"""Online fine-tuning of the handle detector on the RL image stream (the paper's second CNN).

:class:`HandleFrames` wraps the door env (inside each rollout worker): every ``every`` steps it
renders the end-effector camera at the data-set size, labels the frame with the simulator's
ground truth (:class:`~herrank.vision.handle.HandleLabeler`), shrinks it to the detector's input
size and, on the episode's last step, hands the frames, labels and render time home in ``info``.

:class:`OnlineDetector` (in the trainer) holds out every 4th labelled frame until its hold-out set
is full, keeps a pool of recent frames for training, and runs SGD on class-balanced batches with
``lr = lr0 / (1 + decay * step)``, the paper's slowly decreasing learning rate. It reports the
accuracy of the detector *as loaded* and *as fine-tuned* on the same hold-out set.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from herrank.checkpoint import atomic_torch_save, safe_load
from herrank.errors import UsageError
from herrank.vision.dataset import resize
from herrank.vision.fit import load_cnn, predict
from herrank.vision.model import to_input

FRAMES_KEY = "handle_frames"
LABELS_KEY = "handle_labels"
RENDER_S_KEY = "handle_render_s"
DETECTOR_FILE = "handle_detector.pt"
DETECTOR_STATE = "detector_state.pt"


class HandleFrames(gym.Wrapper):
    """Adds labelled end-effector frames of the episode to the last step's ``info``.

    Args:
        env: a door env (``herrank/AuboDoor-v0``), TimeLimit included.
        every: render one frame every this many steps (steps 0, every, 2 every, ...).
        input_size: frames are resized (PIL box filter, as the data set loader) to this size.
        render_size: render and label size (the data set's 256).
        camera: camera name.
    """

    def __init__(self, env: gym.Env, every: int = 5, input_size: int = 128, render_size: int = 256,
                 camera: str = "ee_cam") -> None:
        super().__init__(env)
        from herrank.vision.handle import HandleLabeler, check_camera

        u = env.unwrapped
        if not hasattr(u, "render_camera"):
            raise UsageError(f"{type(u).__name__} has no cameras; the handle detector needs the door env")
        check_camera(u.model, camera)  # type: ignore[attr-defined]
        self.every, self.input_size, self.render_size, self.camera = every, input_size, render_size, camera
        self._labeler: HandleLabeler | None = None
        self._frames: list[np.ndarray] = []
        self._labels: list[int] = []
        self._t = 0
        self._render_s = 0.0

    def _grab(self) -> None:
        from herrank.vision.handle import HandleLabeler

        tic = time.perf_counter()
        u = self.env.unwrapped
        if self._labeler is None:
            self._labeler = HandleLabeler(u.model, self.render_size, self.camera)  # type: ignore[attr-defined]
        image = u.render_camera(self.camera, self.render_size, self.render_size)  # type: ignore[attr-defined]
        self._frames.append(resize(image, self.input_size))
        self._labels.append(int(self._labeler.evidence(u.data)["label"]))  # type: ignore[attr-defined]
        self._render_s += time.perf_counter() - tic

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Reset and grab the first frame."""
        obs, info = self.env.reset(**kwargs)
        self._frames, self._labels, self._t, self._render_s = [], [], 0, 0.0
        self._grab()
        return obs, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        """Step; grab every ``every`` steps; hand the frames home on the last step."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._t += 1
        done = terminated or truncated
        if self._t % self.every == 0 and not done:
            self._grab()
        if done:
            info = {**info, FRAMES_KEY: np.stack(self._frames), LABELS_KEY: np.asarray(self._labels, np.int64),
                    RENDER_S_KEY: self._render_s}
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        """Free the labeller's renderer."""
        if self._labeler is not None:
            self._labeler.close()
            self._labeler = None
        super().close()


class OnlineDetector:
    """The handle detector inside RL: accuracy on the stream, and optional online SGD.

    Args:
        path: a fitted handle detector (``model.pt`` from ``herrank fit-cnn --task handle``).
        online: fine-tune (else only measure).
        lr, decay, momentum: SGD with ``lr = lr / (1 + decay * step)``.
        steps: SGD steps per :meth:`train` call; batch: images per step.
        holdout: size of the held-out stream set; pool: recent frames kept for training.
        seed: sampling seed.
    """

    def __init__(self, path: str | Path, online: bool = False, lr: float = 1e-3, decay: float = 2e-3,
                 momentum: float = 0.9, steps: int = 2, batch: int = 16, holdout: int = 300,
                 pool: int = 2000, seed: int = 0) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise UsageError(f"handle detector {self.path} does not exist (fit one with "
                             "'herrank fit-cnn --task handle')")
        self.model, self.meta = load_cnn(self.path, "handle")
        self.initial = copy.deepcopy(self.model).eval()
        self.input_size = int(self.meta["input_size"])
        self.online, self.steps, self.batch = online, steps, batch
        self.lr0, self.decay = lr, decay
        self.opt = torch.optim.SGD(self.model.parameters(), lr=lr, momentum=momentum)
        self.sched = torch.optim.lr_scheduler.LambdaLR(self.opt, lambda k: 1.0 / (1.0 + decay * k))
        self.holdout_size, self.pool_size = holdout, pool
        self.rng = np.random.default_rng(seed)
        s = self.input_size
        self.hold_x = np.zeros((0, s, s, 3), np.uint8)
        self.hold_y = np.zeros(0, np.int64)
        self.pool_x = np.zeros((pool, s, s, 3), np.uint8)
        self.pool_y = np.zeros(pool, np.int64)
        self.pool_n = 0
        self.pool_next = 0
        self.seen = 0
        self.sgd_steps = 0
        self.before: float | None = None
        self._epoch_right = 0
        self._epoch_n = 0

    @property
    def lr(self) -> float:
        """The current learning rate."""
        return float(self.opt.param_groups[0]["lr"])

    def observe(self, frames: np.ndarray, labels: np.ndarray) -> None:
        """Take a batch of labelled frames (ambiguous ones, label -1, are dropped): score the
        current detector on them, then put every 4th into the hold-out set until it is full and
        the rest into the training pool."""
        frames = frames.reshape(-1, *frames.shape[-3:])
        labels = labels.reshape(-1)
        keep = labels >= 0
        frames, labels = frames[keep], labels[keep]
        if len(labels) == 0:
            return
        pred = predict(self.model, frames)
        self._epoch_right += int(np.sum(pred == labels))
        self._epoch_n += len(labels)
        idx = np.arange(self.seen, self.seen + len(labels))
        self.seen += len(labels)
        to_hold = (idx % 4 == 0) & (len(self.hold_y) + np.cumsum(idx % 4 == 0) <= self.holdout_size)
        if to_hold.any():
            self.hold_x = np.concatenate([self.hold_x, frames[to_hold]])
            self.hold_y = np.concatenate([self.hold_y, labels[to_hold]])
        for x, y in zip(frames[~to_hold], labels[~to_hold], strict=True):
            self.pool_x[self.pool_next], self.pool_y[self.pool_next] = x, y
            self.pool_next = (self.pool_next + 1) % self.pool_size
            self.pool_n = min(self.pool_n + 1, self.pool_size)

    def train(self) -> float | None:
        """``steps`` SGD steps on class-balanced batches from the pool; returns the mean loss."""
        if not self.online or self.pool_n < self.batch:
            return None
        y = self.pool_y[:self.pool_n]
        counts = np.bincount(y, minlength=2).astype(np.float64)
        p = np.where(counts[y] > 0, 1.0 / np.maximum(counts[y], 1), 0.0)
        p /= p.sum()
        self.model.train()
        losses = []
        for _ in range(self.steps):
            idx = self.rng.choice(self.pool_n, size=self.batch, p=p)
            logits = self.model(to_input(torch.from_numpy(self.pool_x[idx])))
            loss = nn.functional.cross_entropy(logits, torch.from_numpy(self.pool_y[idx]))
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            self.opt.step()
            self.sched.step()
            self.sgd_steps += 1
            losses.append(loss.item())
        self.model.eval()
        return float(np.mean(losses))

    def accuracy(self, model: nn.Module | None = None) -> float | None:
        """Accuracy on the hold-out set (None while it is empty)."""
        if len(self.hold_y) == 0:
            return None
        return float(np.mean(predict(model or self.model, self.hold_x) == self.hold_y))

    def log_row(self) -> dict[str, float]:
        """``vision/`` figures for this epoch (NaN until known; every row has every key, as the
        CSV needs) and reset the per-epoch stream score."""
        nan = float("nan")
        if len(self.hold_y) >= self.holdout_size and self.before is None:
            self.before = self.accuracy(self.initial)
        acc = self.accuracy()
        row = {"vision/frames": float(self.seen), "vision/holdout": float(len(self.hold_y)),
               "vision/lr": self.lr, "vision/sgd_steps": float(self.sgd_steps),
               "vision/stream_acc": self._epoch_right / self._epoch_n if self._epoch_n else nan,
               "vision/handle_acc": nan if acc is None else acc,
               "vision/handle_acc_before": nan if self.before is None else self.before,
               "vision/holdout_handle_frac": float(np.mean(self.hold_y)) if len(self.hold_y) else nan}
        self._epoch_right = self._epoch_n = 0
        return row

    def save(self, run_dir: Path) -> None:
        """``RUN_DIR/handle_detector.pt`` (a model file ``--gate`` and ``load_cnn`` read) and the
        fine-tuning state for resume (optimizer, step, hold-out set; the pool refills)."""
        payload = {**{k: v for k, v in self.meta.items() if k != "state_dict"},
                   "state_dict": self.model.state_dict(), "fine_tuned_from": str(self.path),
                   "sgd_steps": self.sgd_steps, "online_frames": self.seen}
        atomic_torch_save(payload, Path(run_dir) / DETECTOR_FILE)
        (Path(run_dir) / "checkpoints").mkdir(parents=True, exist_ok=True)
        atomic_torch_save({"format": 1, "model": self.model.state_dict(), "opt": self.opt.state_dict(),
                           "sched": self.sched.state_dict(), "sgd_steps": self.sgd_steps,
                           "seen": self.seen, "before": self.before,
                           "hold_x": torch.from_numpy(self.hold_x), "hold_y": torch.from_numpy(self.hold_y), "rng": self.rng.bit_generator.state},
                          Path(run_dir) / "checkpoints" / DETECTOR_STATE)

    def restore(self, run_dir: Path) -> None:
        """Load the state :meth:`save` wrote (no-op when there is none)."""
        path = Path(run_dir) / "checkpoints" / DETECTOR_STATE
        if not path.exists():
            return
        st = safe_load(path)
        try:
            self.model.load_state_dict(st["model"])
            self.opt.load_state_dict(st["opt"])
            self.sched.load_state_dict(st["sched"])
            self.sgd_steps, self.seen, self.before = int(st["sgd_steps"]), int(st["seen"]), st["before"]
            self.hold_x, self.hold_y = st["hold_x"].numpy(), st["hold_y"].numpy()
            self.rng.bit_generator.state = st["rng"]
        except (KeyError, RuntimeError, ValueError) as exc:
            raise UsageError(f"{path} does not match this detector: {type(exc).__name__}: {exc}") from None
        self.model.eval()
