"""Contract tests for dmt plugins, shipped with dmt so that plugin authors can run them.

Install with the ``testing`` extra (``pip install dmt-sketch[testing]``) and write::

    from dmt_core.testing import TrackerContract

    class TestMyTracker(TrackerContract):
        plugin = MyTracker

Each contract is a set of pytest test methods whose fixtures are methods too (``make_video``,
``make_animation``, ...), so overriding one method changes an input without copying fixtures.
"""

import pytest

# Rewrite asserts in the contract modules so failures show values, as in the author's own tests.
pytest.register_assert_rewrite("dmt_core.testing.base", "dmt_core.testing.contracts")

from dmt_core import samples  # noqa: E402
from dmt_core.testing.base import PluginContract  # noqa: E402
from dmt_core.testing.contracts import (  # noqa: E402
    EncoderContract,
    ExporterContract,
    LossContract,
    MaskerContract,
    RasterizerContract,
    ReadBack,
    TrackerContract,
)

CONTRACT_VERSION = 1

__all__ = [
    "CONTRACT_VERSION",
    "EncoderContract",
    "ExporterContract",
    "LossContract",
    "MaskerContract",
    "PluginContract",
    "RasterizerContract",
    "ReadBack",
    "TrackerContract",
    "samples",
]
