"""Contract tests for dmt plugins, shipped with dmt so that plugin authors can run them.

Install with the ``testing`` extra (``pip install dmt-sketch[testing]``) and write::

    from dmt_core.testing import TrackerContract

    class TestMyTracker(TrackerContract):
        plugin = MyTracker

Each contract is a set of pytest test methods whose fixtures are methods too (``make_video``,
``make_animation``, ...), so overriding one method changes an input without copying fixtures.
"""

import pytest

from dmt_core.plugin.interfaces import KINDS

# Rewrite asserts in the contract modules so failures show values, as in the author's own tests.
# One module per plugin kind, named in dmt_core.plugin.interfaces.KINDS.
pytest.register_assert_rewrite(
    "dmt_core.testing.base",
    "dmt_core.testing.inputs",
    *(kind.contract.partition(":")[0] for kind in KINDS.values()),
)

from dmt_core.testing import samples  # noqa: E402
from dmt_core.testing.base import PluginContract  # noqa: E402
from dmt_core.testing.encoders import EncoderContract  # noqa: E402
from dmt_core.testing.exporters import ExporterContract  # noqa: E402
from dmt_core.testing.losses import LossContract  # noqa: E402
from dmt_core.testing.maskers import MaskerContract  # noqa: E402
from dmt_core.testing.rasterizers import RasterizerContract  # noqa: E402
from dmt_core.testing.readers import ReadBack  # noqa: E402
from dmt_core.testing.trackers import TrackerContract  # noqa: E402

#: 2: checks of meaning (motion followed, objects found, similarity ranked, zero on a match,
#: strokes drawn where they are, outputs read back by the kit's readers); optional checks
#: declared on the test class (``resize_option``, ``finds_objects``, ``zero_at_match``).
#: 3: exporters declare a ``stem`` and need a reader (``test_can_be_read_back``); one validator
#: for names, summaries, options and members (a loss without ``__call__`` is refused); outputs
#: follow their inputs' dtype and device (``meta``); progress never passes its total; a
#: non-finite result is reported as such, not as non-determinism.
CONTRACT_VERSION = 3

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
