"""The ER-CNN as a ranker: render each finished episode's end and classify it into groups 0-4."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from herrank.core.episode import Episodes
from herrank.envs.state import SIM_STATE_KEY
from herrank.errors import UsageError
from herrank.ranking.fetch import fetch_task
from herrank.vision.dataset import parse_crop, resize
from herrank.vision.fit import load_cnn
from herrank.vision.model import for_inference, to_input

if TYPE_CHECKING:
    from herrank.vision.render import SceneRenderer


def _family(env_id: str | None) -> str | None:
    if env_id is None:
        return None
    return fetch_task(env_id) or env_id.split("-v")[0]


class CNNRanker:
    """Ranks episodes from a rendered image of their final state with a fitted ER-CNN.

    The trainer collects each episode's sim state (``needs_sim_state``); the ranker restores it
    into a private env, renders the scene camera at the data set's resolution and render
    quality, resizes to the model's input exactly as the data set loader does, and takes the
    arg-max class.

    Args:
        path: ``model.pt`` written by ``herrank fit-cnn --task rank``.
        env_id: the env being trained; must be the env (family) the model was fitted on.
        batch: images per forward pass.
    """

    name = "cnn"
    needs_sim_state = True

    def __init__(self, path: str | Path, env_id: str, batch: int = 32) -> None:
        self.model, meta = load_cnn(path, task="rank")
        #: What ranks: ``model`` with its BatchNorms folded into the convs, channels-last.
        self.fast_model = for_inference(self.model)
        fitted_on = meta.get("env_id")
        if fitted_on is not None and _family(fitted_on) != _family(env_id):
            raise UsageError(f"CNN ranker {path} was fitted on {fitted_on}, not {env_id}")
        self.input_size = int(meta["input_size"])
        self.image_size = int(meta.get("image_size", self.input_size))
        #: How its data set was rendered (models fitted before the option: ``full``).
        self.quality = str(meta.get("render_quality", "full"))
        #: The cameras of its data set (models fitted before the option: ``scene``).
        self.view = str(meta.get("view", "scene"))
        self.crop = parse_crop(str(meta.get("fit", {}).get("crop", "")))
        self.env_id = env_id
        self.batch = int(batch)
        self._renderer: SceneRenderer | None = None

    def images(self, episodes: Episodes) -> np.ndarray:
        """``(n, S, S, 3)`` uint8 model inputs of ``episodes``' final states."""
        if SIM_STATE_KEY not in episodes.final_info:
            raise KeyError("CNNRanker needs final_info['sim_state'] (collect with SimStateInfo)")
        if self._renderer is None:
            from herrank.vision.render import SceneRenderer

            self._renderer = SceneRenderer(self.env_id, self.image_size, self.quality, self.view)
        states = np.asarray(episodes.final_info[SIM_STATE_KEY])
        return np.stack([resize(self._renderer.render(s), self.input_size, self.crop) for s in states])

    def rank(self, episodes: Episodes) -> np.ndarray:
        """An ``int64`` group per episode."""
        return self.classify(self.images(episodes))

    def classify(self, images: np.ndarray) -> np.ndarray:
        """An ``int64`` group per ``(n, S, S, 3)`` uint8 model input (:meth:`images`), from
        :attr:`fast_model` in batches of :attr:`batch`."""
        with torch.inference_mode():
            out = [self.fast_model(to_input(torch.from_numpy(images[i:i + self.batch]))
                                   .contiguous(memory_format=torch.channels_last)).argmax(-1).numpy()
                   for i in range(0, len(images), self.batch)]
        return np.concatenate(out).astype(np.int64) if out else np.zeros(0, np.int64)

    def close(self) -> None:
        """Free the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
