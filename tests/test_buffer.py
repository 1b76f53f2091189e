"""Episode buffer: FIFO storage, metadata, and chunk persistence."""

import numpy as np
import pytest

from herrank.replay.buffer import EpisodeBuffer
from herrank.replay.episode import Episodes

T = 4


def episodes(n: int, start: int) -> Episodes:
    ids = np.arange(start, start + n, dtype=np.float32)
    return Episodes(
        observation=np.broadcast_to(ids[:, None, None], (n, T + 1, 3)).copy(),
        achieved_goal=np.broadcast_to(ids[:, None, None], (n, T + 1, 2)).copy(),
        desired_goal=np.broadcast_to(ids[:, None, None], (n, T, 2)).copy(),
        action=np.broadcast_to(ids[:, None, None], (n, T, 1)).copy(),
        final_info={"is_success": (ids % 2).astype(np.float64)},
    )


def test_store_fifo_and_metadata() -> None:
    buf = EpisodeBuffer(5 * T, T, 3, 2, 1)
    assert buf.capacity == 5
    buf.store(episodes(3, 0), rank=np.array([0, 1, 2]))
    assert buf.size == 3 and buf.n_transitions == 3 * T
    buf.store(episodes(4, 3))  # overwrites the two oldest
    assert buf.size == 5 and buf.total_stored == 7
    ids = sorted(buf.data["observation"][:, 0, 0].tolist())
    assert ids == [2, 3, 4, 5, 6]
    assert buf.rank[2] == 2 and buf.rank[0] == -1  # row 0 now holds episode 5, unranked
    np.testing.assert_array_equal(buf.final_info["is_success"][buf.stored_range(5, 7)], [1, 0])
    with pytest.raises(ValueError, match="overwritten"):
        buf.stored_range(0, 2)


def test_chunk_roundtrip(tmp_path) -> None:
    buf = EpisodeBuffer(10 * T, T, 3, 2, 1)
    buf.store(episodes(3, 0), rank=np.array([4, 0, 1]), priority=np.array([1.0, 2.0, 3.0]))
    buf.store(episodes(2, 3))
    buf.save_chunk(tmp_path / "a.npz", 0, 3)
    buf.save_chunk(tmp_path / "b.npz", 3, 5)
    other = EpisodeBuffer(10 * T, T, 3, 2, 1)
    other.load_chunk(tmp_path / "a.npz")
    other.load_chunk(tmp_path / "b.npz")
    assert other.size == 5
    for name in buf.data:
        np.testing.assert_array_equal(other.data[name][:5], buf.data[name][:5])
    np.testing.assert_array_equal(other.rank[:5], buf.rank[:5])
    np.testing.assert_array_equal(other.priority[:5], buf.priority[:5])
    np.testing.assert_array_equal(other.final_info["is_success"][:5], buf.final_info["is_success"][:5])
    assert not list(tmp_path.glob("*.tmp"))


def test_nbytes_matches_raw_arrays() -> None:
    buf = EpisodeBuffer(1000 * T, T, 3, 2, 1)
    raw = 1000 * ((T + 1) * 3 + (T + 1) * 2 + T * 2 + T * 1) * 4 + 1000 * (1 + 4)
    assert buf.nbytes() == raw


def test_store_keeps_only_the_declared_info_fields(tmp_path) -> None:
    """Handle-detector frames (10 x 128 x 128 x 3 uint8 an episode) and sim states ride on the
    episodes to the rankers and detectors; the buffer keeps none of it, in memory or on disk."""
    buf = EpisodeBuffer(1_000_000, T, 3, 2, 1)  # 250,000 episodes: frames would be 123 GB
    ep = episodes(3, 0)
    ep.final_info["handle_frames"] = np.ones((3, 10, 128, 128, 3), np.uint8)
    ep.final_info["sim_state"] = np.ones((3, 40))
    before = buf.nbytes()
    buf.store(ep)
    assert set(buf.final_info) == {"is_success"}
    assert buf.nbytes() - before == buf.capacity * 8  # one float64 a row: is_success only
    buf.save_chunk(tmp_path / "c.npz", 0, 3)
    with np.load(tmp_path / "c.npz") as z:
        assert {k for k in z.files if k.startswith("info.")} == {"info.is_success"}
    assert set(buf.get(np.arange(3)).final_info) == {"is_success"}
