"""Checks the tensor plugin contracts share: the same output twice, and outputs that follow
their inputs' dtype and device."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

#: The device every machine has besides the CPU: tensors with shapes and dtypes, no data.
#: A plugin that builds its tensors on the CPU whatever its input's device fails on it as it
#: would on CUDA.
OTHER_DEVICE = "meta"


def assert_same_twice(first: Any, second: Any, what: str, exact: bool = True) -> None:
    """``first`` and ``second`` (tensors or numbers) are finite and equal (exactly, or within
    torch's default float tolerances); a non-finite value is reported as such, not as
    non-determinism (NaN never equals itself)."""
    import torch

    first, second = torch.as_tensor(first), torch.as_tensor(second)
    for name, value in (("first", first), ("second", second)):
        assert torch.isfinite(value).all(), f"{what}: the {name} result is not finite ({value})"
    tolerances: dict[str, Any] = {"atol": 0, "rtol": 0} if exact else {}
    message = f"{what} differs between two runs of the same input"
    torch.testing.assert_close(first, second, **tolerances, msg=message)


def assert_follows_the_device(run: Callable[[str], Any], what: str) -> None:
    """``run(device)`` (the plugin on inputs made on ``device``) gives its output on
    :data:`OTHER_DEVICE`. A plugin that cannot run on it for another reason (an operator with
    no meta kernel, ``.item()``) is skipped: the check needs an operation-complete device.
    """
    try:
        output = run(OTHER_DEVICE)
    except (NotImplementedError, RuntimeError) as error:
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        assert not _mixes_devices(message), (
            f"{what} builds tensors on another device than its inputs' ({message}): create "
            "them with device= (and dtype=) of an input, or it fails on CUDA the same way"
        )
        pytest.skip(f"{what} does not run on {OTHER_DEVICE} tensors ({message})")
    device = getattr(output, "device", None)
    assert device is not None and device.type == OTHER_DEVICE, (
        f"{what} returned its output on {device}, its inputs on {OTHER_DEVICE}: outputs follow "
        "the inputs' device"
    )


def _mixes_devices(message: str) -> bool:
    lowered = message.lower()
    return "device" in lowered and ("expected" in lowered or "same device" in lowered)
