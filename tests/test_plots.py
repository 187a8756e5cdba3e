"""``rovtrack plot``: one page of figures per run, from the log alone."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image
from typer.testing import CliRunner

from rovtrack.cli import app

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
runner = CliRunner()


def _page_is_drawn(png: Path) -> None:
    with Image.open(png) as im:
        assert im.size[0] >= 1000 and im.size[1] >= 1000
        a = np.asarray(im.convert("RGB"), dtype=np.int64)
    assert len(np.unique((a[..., 0] << 16) | (a[..., 1] << 8) | a[..., 2])) > 50
    assert np.mean(a.sum(axis=2) < 600) > 0.01  # lines and text, not a blank page


def test_plot_a_run_and_a_diverged_run(tmp_path: Path) -> None:
    for cfg, extra in (("spiral_random_clean.yaml", []), ("spiral_random.yaml", [])):
        out = tmp_path / cfg
        args = ["run", str(CONFIGS / cfg), "--out", str(out), "--quiet",
                "--set", "sim.duration=12", *extra]
        assert runner.invoke(app, args).exit_code == 0
        res = runner.invoke(app, ["plot", str(out)])
        assert res.exit_code == 0, res.output
        _page_is_drawn(out / "run.png")
        assert (out / "run.pdf").stat().st_size > 1000
    # the noisy literal run diverges at ~9 s: it is drawn up to its end, into --out
    res = runner.invoke(app, ["plot", str(tmp_path / "spiral_random.yaml" / "log.h5"),
                              "--out", str(tmp_path / "figs")])
    assert res.exit_code == 0 and (tmp_path / "figs" / "run.png").is_file()


def test_plot_of_a_missing_log_exits_2(tmp_path: Path) -> None:
    res = runner.invoke(app, ["plot", str(tmp_path / "nothing")])
    assert res.exit_code == 2
    assert "not a readable rovtrack log" in res.output
    assert not (tmp_path / "run.png").exists()
