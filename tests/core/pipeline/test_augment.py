"""CLIPasso's augmentations: the same random views of sketch and frame."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import SketchAnimation
from dmt_core.errors import ShapeError
from dmt_core.pipeline.optimise.augment import ViewSettings, random_homographies, with_views
from dmt_core.testing import samples


def square(side: int = 64) -> torch.Tensor:
    image = torch.ones(1, 3, side, side)
    image[:, :, 24:40, 24:40] = 0
    return image


def test_views_follow_the_original_and_share_their_transforms() -> None:
    generator = torch.Generator().manual_seed(0)
    matrices = random_homographies(3, (64, 64), ViewSettings(views=3), generator)
    images = torch.cat([square(), 1 - square()])
    out = with_views(images, matrices)
    assert out.shape == (8, 3, 64, 64)
    torch.testing.assert_close(out[:2], images)
    # Image b's views are exactly image a's views of the inverted picture: one transform each.
    inverted = with_views(1 - square(), matrices)
    for view in range(3):
        inside = out[2 + 2 * view + 1] < 1  # where b's view is not the white fill
        torch.testing.assert_close(out[3 + 2 * view][inside], inverted[1 + view][inside])
    assert not torch.allclose(out[2], out[4])  # different random views


def test_dark_ink_moves_but_survives_the_view() -> None:
    generator = torch.Generator().manual_seed(1)
    matrices = random_homographies(4, (64, 64), ViewSettings(views=4), generator)
    views = with_views(square(), matrices)[1:]
    ink = (views < 0.5).float().sum((1, 2, 3)) / 3
    assert (ink > 0.5 * 256).all() and (ink < 3 * 256).all()  # 16 x 16 square, rescaled
    corners = views[:, :, :2, :2]
    assert torch.allclose(corners, torch.ones_like(corners), atol=0.05)


def test_views_are_differentiable_and_checked() -> None:
    matrices = random_homographies(2, (32, 32), ViewSettings(views=2), torch.Generator())
    image = torch.rand(1, 3, 32, 32, requires_grad=True)
    with_views(image, matrices)[1:].sum().backward()
    assert image.grad is not None and image.grad.abs().sum() > 0
    with pytest.raises(ShapeError, match="homographies"):
        with_views(image, torch.eye(3))
    with pytest.raises(ValueError, match="crop area"):
        ViewSettings(views=1, crop_area=0)


def test_run_with_views_is_deterministic_and_resumable(tmp_path: Path) -> None:
    frames, masks = samples.write_demo_clip(tmp_path / "clip", frames=6, size=64)
    common = [
        str(frames),
        "--masks",
        str(masks),
        "--strokes",
        "3",
        "--size",
        "48",
        "-q",
        "--augmentations",
        "2",
        "--checkpoint-every",
        "2",
        # A run of 2 resumed to 3 is one of 3 at a constant step size and one encoder size
        # (the fall and the coarse steps are placed by --iterations).
        "--rate-decay",
        "1",
        "--coarse-size",
        "0",
    ]

    def run(name: str, iterations: int, *extra: str):
        args = ["run", *common, "-o", str(tmp_path / name), "--iterations", str(iterations)]
        return CliRunner().invoke(cli, [*args, *extra])

    assert run("a", 3).exit_code == 0
    assert run("b", 3).exit_code == 0
    assert run("c", 2).exit_code == 0
    resumed = run("c", 3, "--resume")
    assert resumed.exit_code == 0, resumed.output
    plain = run("d", 3, "--augmentations", "0")
    assert plain.exit_code == 0
    coefficients = {
        n: SketchAnimation.load(tmp_path / n / "animation.dmt").coefficients for n in "abcd"
    }
    np.testing.assert_array_equal(coefficients["a"], coefficients["b"])
    np.testing.assert_array_equal(coefficients["a"], coefficients["c"])
    assert not np.array_equal(coefficients["a"], coefficients["d"])
    record = json.loads((tmp_path / "a" / "run.json").read_text())
    assert record["config"]["augmentations"] == 2
