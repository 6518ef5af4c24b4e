"""What a plugin class declares, read from its module's source without importing it.

A lazy registration (``register("module:Class")``) lists a plugin before its module is
imported (``dmt plugins``, ``--help``, choosing it by name), so its ``name`` and ``summary`` are
read from the class body as it is written: string literals assigned to ``name`` and ``summary``
(``name: ClassVar[str] = "svg"``). The class stays the one place they are stated; once it is
imported, the registry checks that the class declares what was listed.
"""

from __future__ import annotations

import ast
import importlib.util
import re
from dataclasses import dataclass
from pathlib import Path

#: The class attributes a lazy registration lists.
LISTED = ("name", "summary")


@dataclass(frozen=True)
class Declared:
    """A class's literal ``name`` and ``summary`` (None where its body assigns no string), or
    why they could not be read (``problem``)."""

    name: str | None = None
    summary: str | None = None
    problem: str = ""


def declared(target: str) -> Declared:
    """The ``name`` and ``summary`` class ``target`` (``"module:Class"``) assigns in its body,
    read from the module's source file; finding the module imports its parent packages only."""
    module_name, _, class_name = target.partition(":")
    try:
        spec = importlib.util.find_spec(module_name)
    except (ImportError, ValueError) as error:
        return Declared(problem=f"cannot find module {module_name!r}: {error}")
    if spec is None:
        return Declared(problem=f"cannot find module {module_name!r}")
    if spec.origin is None or not spec.origin.endswith(".py"):
        return Declared(problem=f"module {module_name!r} has no Python source to read")
    try:
        source = Path(spec.origin).read_text(encoding="utf-8")
        values = _literal_strings(_class_head(source, class_name))
        if set(values) != set(LISTED):  # not all in the head: the whole module says
            cls = _class_in(ast.parse(source), class_name)
            if cls is None:
                return Declared(problem=f"module {module_name!r} defines no class {class_name!r}")
            values = _literal_strings(cls)
    except (OSError, SyntaxError, UnicodeDecodeError) as error:
        return Declared(problem=f"cannot read {spec.origin}: {error}")
    return Declared(values.get("name"), values.get("summary"))


def _class_head(source: str, class_name: str) -> ast.ClassDef | None:
    """The class's statements before its first method, parsed on their own (a module is
    listed in a fraction of the time its whole source takes to parse); None where that
    cannot be told from the text (the caller parses the module)."""
    match = re.search(rf"^class {re.escape(class_name)}\b.*$", source, re.M)
    if match is None:
        return None
    lines = source[match.start() :].splitlines()
    head = [lines[0]]
    for line in lines[1:]:
        if re.match(r"\S", line) or re.match(r" {4}(def |async def |@)", line):
            break  # the next top-level statement, or the class's first method
        head.append(line)
    try:
        tree = ast.parse("\n".join(head) + "\n    pass\n")
    except SyntaxError:
        return None
    return _class_in(tree, class_name)


def _class_in(tree: ast.Module, class_name: str) -> ast.ClassDef | None:
    found = [n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == class_name]
    return found[-1] if found else None


def _literal_strings(cls: ast.ClassDef | None) -> dict[str, str]:
    """Attribute -> value of the class body's assignments of a string literal to a
    :data:`LISTED` name."""
    pairs: dict[str, str] = {}
    for statement in cls.body if cls is not None else []:
        if isinstance(statement, ast.Assign) and len(statement.targets) == 1:
            target, value = statement.targets[0], statement.value
        elif isinstance(statement, ast.AnnAssign) and statement.value is not None:
            target, value = statement.target, statement.value
        else:
            continue
        if not (isinstance(value, ast.Constant) and isinstance(value.value, str)):
            continue
        if isinstance(target, ast.Name) and target.id in LISTED:
            pairs[target.id] = value.value
    return pairs
