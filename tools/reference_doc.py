"""Fill the generated parts of docs/reference.md, so that they cannot drift from the code:

- ``<!-- generated: example KIND -->``: the plugin and test that ``dmt plugins new KIND
  my-KIND`` writes (tests/cli/test_scaffold.py installs and runs exactly these);
- ``<!-- generated: names -->``: the names dmt and its example plugin already use, per kind.

    python tools/reference_doc.py           # rewrite docs/reference.md in place
    python tools/reference_doc.py --check   # exit 1 if it is not up to date
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "reference.md"
BLOCK = re.compile(r"(<!-- generated: ([^>]+?) -->\n).*?(<!-- /generated -->)", re.S)
#: Whose names the table lists: dmt's own and its example plugin's (others vary by machine).
LISTED = ("dmt-sketch", "dmt-plugin-example")


def render(key: str) -> str:
    """The text a generated block holds."""
    if key == "names":
        return _names()
    if key.startswith("checks "):
        return _checks(key.removeprefix("checks "))
    kind = key.removeprefix("example ")
    from dmt_cli.scaffold import render_files

    files = render_files(kind, f"my-{kind}")
    plugin = next(text for path, text in files.items() if path.endswith("plugin.py"))
    return (
        f"`src/dmt_my_{kind}/plugin.py`:\n\n```python\n{plugin}```\n\n"
        f"`tests/test_plugin.py`:\n\n```python\n{files['tests/test_plugin.py']}```\n"
    )


def _checks(kind: str) -> str:
    """The contract's checks (each one's docstring) and the settings a test class declares
    (each one's ``#:`` comment and default); ``plugin``: the checks every contract shares."""
    import inspect

    from dmt_core.plugin.interfaces import KINDS
    from dmt_core.testing import PluginContract

    contract = KINDS[kind].contract_class() if kind in KINDS else PluginContract
    lines = ["| check | what it asserts |", "|---|---|"]
    for name, member in contract.__dict__.items():
        if name.startswith("test_"):
            lines.append(f"| `{name}` | {_one_paragraph(member.__doc__)} |")
    settings = _settings(inspect.getsource(contract))
    if settings:
        lines += ["", "| setting (class attribute) | default | meaning |", "|---|---|---|"]
        lines += [f"| `{name}` | `{value}` | {comment} |" for name, value, comment in settings]
    return "\n".join(lines) + "\n"


def _one_paragraph(doc: str | None) -> str:
    import inspect

    text = inspect.cleandoc(doc or "").split("\n\n")[0]
    return " ".join(text.split()).replace("|", "\\|")


def _settings(source: str) -> list[tuple[str, str, str]]:
    """(name, default, comment) of each ``#:``-commented class attribute in ``source``."""
    found = []
    pattern = re.compile(r"((?:    #: .*\n)+)    (\w+): [^=]+= (.+)\n")
    for comments, name, value in pattern.findall(source):
        comment = " ".join(line.strip()[3:] for line in comments.splitlines())
        found.append((name, value.strip(), comment.replace("|", "\\|")))
    return found


def _names() -> str:
    from dmt_cli.main import cli
    from dmt_core.plugin.interfaces import COMMAND, REGISTERED_KINDS
    from dmt_core.plugin.registry import Registry

    records = Registry().records()
    lines = ["| kind | taken names |", "|---|---|"]
    for kind in REGISTERED_KINDS:
        names = sorted(
            f"`{r.name}`" + ("" if r.distribution == "dmt-sketch" else f" ({r.distribution})")
            for r in records
            if r.type == kind and r.distribution in LISTED
        )
        if kind == COMMAND:  # dmt's own commands, which always win over a plugin's
            names = sorted([*names, *(f"`{name}`" for name in cli.commands)])
        lines.append(f"| {kind} | {', '.join(names)} |")
    return "\n".join(lines) + "\n"


def updated(text: str) -> str:
    return BLOCK.sub(lambda m: m.group(1) + render(m.group(2)) + m.group(3), text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check that it is current")
    args = parser.parse_args()
    text = DOC.read_text(encoding="utf-8")
    new = updated(text)
    if args.check:
        sys.exit(0 if new == text else 1)
    DOC.write_text(new, encoding="utf-8")


if __name__ == "__main__":
    main()
