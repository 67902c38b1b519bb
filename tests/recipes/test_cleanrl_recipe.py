"""The CleanRL-style recipe of ``docs/recipes/cleanrl.md``, run as the page shows it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from file_modules import load_code, markdown_blocks

PAGE = Path(__file__).resolve().parents[2] / "docs" / "recipes" / "cleanrl.md"


@pytest.mark.slow
def test_the_cleanrl_recipe_trains_sac_on_a_flat_id_and_reads_the_final_infos(
    one_torch_thread: None,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
) -> None:
    threads: list[int] = []
    monkeypatch.setattr(torch, "set_num_threads", threads.append)  # recorded; the fixture set one
    [code] = markdown_blocks(PAGE)
    namespace = vars(load_code(code, tmp_path, "cleanrl_recipe"))

    assert threads == [1]
    episodes = len(namespace["episode_returns"])
    assert episodes >= 10 and len(namespace["successes"]) == episodes
    # Every episode runs its budget of 150 low-level steps: counted from final_info where it ended.
    assert namespace["low_level_steps"] >= 150 * episodes
    buffer = namespace["rb"]
    assert buffer.pos == namespace["total_timesteps"] and buffer.observations.shape[1:] == (2, 53)
    for loss in ("qf_loss", "actor_loss", "alpha_loss"):
        assert np.isfinite(namespace[loss].item()), loss
    assert f"{episodes} episodes, " in capsys.readouterr().out
