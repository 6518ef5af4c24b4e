"""What the tests share besides fixtures: tiny real models, hostile files, reference plugins,
planted bugs, and where the repository's own files are."""

from pathlib import Path

#: The tests folder, and the checkout it is in (docs/, tools/ are read by some tests).
TESTS = Path(__file__).resolve().parents[1]
REPO = TESTS.parent
#: The browser tests' node tools (``make web-tools`` installs them) and the tests' data files.
WEB = TESTS / "web"
DATA = TESTS / "data"
#: How long a test waits for a child to reach a state before giving up: a guard against a
#: hang only, never a timing the test depends on (beside a busy job, 120 s was not enough).
HANG_GUARD_S = 900
