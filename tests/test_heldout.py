"""Folder names of the held-out ER-CNN experiments: each committed result folder maps to one
setting, so a new setting must not land in an old setting's folder."""

from __future__ import annotations

from experiments.heldout import rank_tags, without_crop


def test_rank_tags_name_the_committed_result_folders() -> None:
    assert rank_tags() == ("", "")
    assert rank_tags("lean", input_size=64) == ("-lean", "-lean-64")
    assert rank_tags("focus", "side+top", "keypoint", more=True) == ("-focus-sidetop-keypoint-more",) * 2
    assert rank_tags("focus", "side+top+near", "keypoint", True, epochs=150) == (
        "-focus-sidetopnear-keypoint-more", "-focus-sidetopnear-keypoint-more-150ep")


def test_paper_preset_reads_the_cpu_data_set_and_fits_into_its_own_folder() -> None:
    data, fit = rank_tags(preset="paper", epochs=40)
    assert data == rank_tags()[0]  # the same scene-camera data set as the cpu preset
    assert fit == "-paper-40ep" and fit != rank_tags(epochs=40)[1]
    assert rank_tags(preset="paper")[1] == "-paper"


def test_without_crop_drops_the_flag_and_its_value() -> None:
    assert without_crop(("--preset", "cpu", "--crop", "32,32,216", "--epochs", "30")) == [
        "--preset", "cpu", "--epochs", "30"]
