"""The contract kit, measured: every plugin with a planted bug fails the check named for it,
and the working plugin it was made from passes that check (tests/support/planted_bugs.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from dmt_core.plugin.interfaces import PLUGIN_TYPES
from tests.support.planted_bugs import PLANTED, Planted, run_check


def _label(planted: Planted) -> str:
    return f"{planted.plugin.__name__}-{planted.check.removeprefix('test_')}"


@pytest.mark.parametrize("planted", PLANTED, ids=_label)
def test_the_planted_bug_fails_its_check(
    planted: Planted, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with pytest.raises(AssertionError, match=planted.says):  # failed for its own reason
        run_check(planted.contract, planted.check, tmp_path, monkeypatch)


@pytest.mark.parametrize(
    ("baseline", "check"),
    sorted({(p.baseline, p.check) for p in PLANTED}, key=lambda pair: (pair[0].__name__, pair[1])),
    ids=lambda value: value if isinstance(value, str) else value.__name__,
)
def test_the_baseline_passes_that_check(
    baseline: type, check: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run_check(baseline, check, tmp_path, monkeypatch)


def test_every_plugin_type_has_at_least_two_planted_bugs() -> None:
    per_type = {kind: set() for kind in PLUGIN_TYPES}
    for planted in PLANTED:
        per_type[planted.baseline.plugin_type].add(planted.plugin)
    assert all(len(plugins) >= 2 for plugins in per_type.values()), per_type
