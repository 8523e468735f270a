"""Dependencies point inwards: the pure core loads none of zenoh, pybullet or mcap, and the import rules hold.

The rules are read off the source with ``ast``: every ``import`` counts, at module level or inside a function (a
handler's lazy import is still an arrow), and an arrow to a module is one to each package above it too, since
importing ``arcus.robot_sim.engine`` runs ``arcus/robot_sim/__init__.py`` first.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Iterator
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
#: The repository's folders and their names under arcus (pyproject.toml's package-dir).
FOLDERS = ("runtime", "probes", "gauges", "analyzers", "tactics", "robot_sim", "recordings")

PURE = [
    "arcus.runtime.domain.cp1",
    "arcus.runtime.domain.power",
    "arcus.runtime.messages",
    "arcus.runtime.model.knowledge",
    "arcus.runtime.planning.instructions",
    "arcus.probes.battery",
    "arcus.probes.location",
    "arcus.probes.ig",
    "arcus.gauges.battery",
    "arcus.gauges.location",
    "arcus.gauges.ig",
    "arcus.tactics.mission",
    "arcus.robot_sim.engine",
    "arcus.robot_sim.kinematic_world",
    "arcus.runtime.loop.stage",
    "arcus.runtime.loop.dataflow",
]

#: The loop and its components: what runs inside the daemon (and in regress, from a recording) on any Bus and Clock.
#: None of it may reach the robot process's code; the robot is on the other side of the bus.
LOOP = (
    "arcus.runtime.loop.dataflow",
    "arcus.runtime.loop.flow",
    "arcus.runtime.loop.stage",
    "arcus.runtime.ports",
    "arcus.runtime.clock",
    "arcus.runtime.settings",
    "arcus.runtime.messages",
    "arcus.runtime.domain",
    "arcus.runtime.model",
    "arcus.runtime.planning",
    "arcus.runtime.learning",
    "arcus.probes",
    "arcus.gauges",
    "arcus.analyzers",
    "arcus.tactics",
)

#: The modules at the top of runtime/ that every folder shares: the ports, the clock, errors, settings, logging.
SHARED = tuple(f"arcus.runtime.{m}" for m in ("ports", "clock", "errors", "settings", "logs", "verbosity", "progress"))
MESSAGES, DOMAIN, MODEL = "arcus.runtime.messages", "arcus.runtime.domain", "arcus.runtime.model"
PLANNING, LEARNING, FLOW = "arcus.runtime.planning", "arcus.runtime.learning", "arcus.runtime.loop.flow"
RECEIVE = ("arcus.runtime.bus.receive", "arcus.runtime.bus.ratelimit")  # a subscription's helpers, not an adapter

#: What each folder may import directly, besides itself (the folders' ``__init__`` docstrings say the same). A
#: command module (``cli.py``, ``commands.py``, ``report_cli.py``: one that registers ``arcus`` subcommands) and
#: ``robot_sim/__main__.py`` are entry points: they may also import the command line and the bus.
MAY_IMPORT: dict[str, tuple[str, ...]] = {
    MESSAGES: ("arcus.runtime.errors",),
    DOMAIN: ("arcus.runtime.errors",),
    "arcus.runtime": (*SHARED, MESSAGES),  # the shared modules themselves
    MODEL: (*SHARED, MESSAGES, DOMAIN),
    LEARNING: (*SHARED, DOMAIN),
    PLANNING: (*SHARED, MESSAGES, DOMAIN, MODEL, LEARNING, FLOW),
    "arcus.runtime.bus": (*SHARED, MESSAGES),
    "arcus.probes": (*SHARED, MESSAGES, DOMAIN),
    "arcus.gauges": (*SHARED, MESSAGES, DOMAIN),
    "arcus.analyzers": (*SHARED, MESSAGES, DOMAIN, MODEL, PLANNING, FLOW),
    "arcus.tactics": (*SHARED, MESSAGES, DOMAIN, MODEL, PLANNING, FLOW),
    "arcus.runtime.loop": (
        *SHARED,
        *RECEIVE,
        MESSAGES,
        DOMAIN,
        MODEL,
        PLANNING,
        "arcus.probes",
        "arcus.gauges",
        "arcus.analyzers",
        "arcus.tactics",
    ),
    "arcus.runtime.harness": (*SHARED, MESSAGES, DOMAIN, MODEL, PLANNING, LEARNING, "arcus.runtime.bus"),
    "arcus.recordings": (*SHARED, *RECEIVE, MESSAGES, DOMAIN, "arcus.runtime.loop"),
    "arcus.robot_sim": (
        *SHARED,
        *RECEIVE,
        MESSAGES,
        DOMAIN,
        "arcus.runtime.planning.instructions",
        "arcus.runtime.bus.security",
    ),
    "arcus.runtime.cp1ta": (
        *SHARED,
        MESSAGES,
        DOMAIN,
        MODEL,
        "arcus.runtime.harness",
        "arcus.runtime.bus",
        "arcus.runtime.cli",
    ),
    # The outer layers: the command line with the composition root, and the evaluation harness, import anything.
    "arcus.runtime.cli": ("arcus",),
    "arcus.runtime.evaluation": ("arcus",),
    "arcus": ("arcus",),  # arcus/__init__.py and __main__.py
}
ENTRY = ("arcus.runtime.cli", "arcus.runtime.bus")
#: Packages every import of a module below them runs, which hold nothing but a docstring: no arrow of their own.
PACKAGES_ABOVE = frozenset({"arcus", "arcus.runtime"})


def _folder(name: str) -> str:
    """The key of MAY_IMPORT that ``name`` belongs to: the longest that contains it (``arcus.runtime`` holds only the
    modules directly in runtime/, ``arcus`` only arcus/'s own). A module of a new folder belongs to none: the test
    fails until the folder has its line in the table."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        key = ".".join(parts[:n])
        if key in MAY_IMPORT and len(parts) <= {"arcus": 2, "arcus.runtime": 3}.get(key, len(parts)):
            return key
    raise AssertionError(f"{name} is in no folder of MAY_IMPORT")


def _is_entry(name: str) -> bool:
    return name.rsplit(".", 1)[-1] in ("cli", "commands", "report_cli") or name == "arcus.robot_sim.__main__"


#: (what, may never reach, why): each a package or module with everything below it.
RULES = [
    (LOOP, ("arcus.robot_sim",), "the loop and its components never import the robot process"),
    (("arcus.analyzers",), ("arcus.tactics",), "Analyze never depends on Execute"),
    (LOOP, ("arcus.runtime.cli.app",), "the loop and its components never reach the composition root"),
    (
        ("arcus.recordings.regress", "arcus.recordings.replay", "arcus.recordings.record"),
        ("arcus.runtime.cli.app",),
        "regress and replay drive the loop, never the composition root that imports them",
    ),
]


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(["arcus", *parts])


@cache
def _files() -> dict[str, Path]:
    """Every module of the package, by its import name."""
    files = {"arcus": ROOT / "arcus" / "__init__.py", "arcus.__main__": ROOT / "arcus" / "__main__.py"}
    for folder in FOLDERS:
        files.update((_module_name(p), p) for p in (ROOT / folder).rglob("*.py"))
    return files


def _imported(node: ast.AST) -> list[str]:
    """The modules an import statement names, each with the packages above it (and ``from M import N``'s ``M.N``,
    which is a module when N is a submodule)."""
    if isinstance(node, ast.Import):
        names = [alias.name for alias in node.names]
    elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
        names = [node.module, *(f"{node.module}.{alias.name}" for alias in node.names)]
    else:
        return []
    return [".".join(name.split(".")[:n]) for name in names for n in range(1, name.count(".") + 2)]


@cache
def _graph() -> dict[str, frozenset[str]]:
    """Each of our modules → the modules of ours it imports anywhere in its source."""
    files = _files()
    graph = {}
    for name, path in files.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        graph[name] = frozenset(m for node in ast.walk(tree) for m in _imported(node) if m in files and m != name)
    return graph


def _under(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def _above(name: str, prefixes: tuple[str, ...]) -> bool:
    """``name`` is a package above one of ``prefixes`` (importing that one runs its ``__init__``)."""
    return any(p.startswith(name + ".") for p in prefixes)


def _reaches(start: str, targets: tuple[str, ...]) -> list[str] | None:
    """The first import chain from ``start`` to a module under ``targets``, or None."""
    graph = _graph()
    came: dict[str, str] = {start: ""}
    todo = [start]
    while todo:
        here = todo.pop(0)
        for there in sorted(graph[here]):
            if there in came:
                continue
            came[there] = here
            if _under(there, targets):
                chain = [there]
                while came[chain[-1]]:
                    chain.append(came[chain[-1]])
                return chain[::-1]
            todo.append(there)
    return None


def test_pure_core_imports_no_adapter_library() -> None:
    """Importing the core and the loop in a fresh interpreter never loads zenoh, pybullet or mcap."""
    code = (
        "import sys\n"
        + "".join(f"import {m}\n" for m in PURE)
        + "print(sorted(m for m in ('zenoh', 'pybullet', 'mcap') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


class TestImportRules:
    def test_every_module_is_in_the_graph(self) -> None:
        """The rules see every module of the folders (a sanity check of the walk, not a rule)."""
        assert {"arcus.runtime.loop.dataflow", "arcus.robot_sim.engine", "arcus.tactics.executor"} <= set(_graph())

    @pytest.mark.parametrize(("sources", "forbidden", "why"), RULES, ids=[why for _, _, why in RULES])
    def test_rule(self, sources: tuple[str, ...], forbidden: tuple[str, ...], why: str) -> None:
        """No module under ``sources`` imports, directly or through others, a module under ``forbidden``."""
        chains = {
            name: chain
            for name in sorted(_graph())
            if _under(name, sources) and (chain := _reaches(name, forbidden)) is not None
        }
        assert {name: " -> ".join(chain) for name, chain in chains.items()} == {}, why

    def test_each_folder_imports_only_what_it_may(self) -> None:
        """Every import of ours goes to the module's own folder, or to one its folder may import (MAY_IMPORT)."""
        wrong = []
        for name, imported in sorted(_graph().items()):
            folder = _folder(name)
            allowed = (folder, *MAY_IMPORT[folder], *(ENTRY if _is_entry(name) else ()))
            wrong += [
                f"{name} -> {m}"
                for m in sorted(imported - PACKAGES_ABOVE)
                if _folder(m) != folder and not _under(m, allowed) and not _above(m, allowed)
            ]
        assert wrong == []

    def test_the_loop_loads_no_robot_code(self) -> None:
        """The same at run time: importing the loop's modules in a fresh interpreter loads nothing of robot_sim."""
        modules = sorted(name for name in _graph() if _under(name, LOOP))
        code = (
            "import importlib, sys\n"
            f"for m in {modules!r}:\n"
            "    importlib.import_module(m)\n"
            "print(sorted(m for m in sys.modules if m.startswith('arcus.robot_sim')))"
        )
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        assert out.stdout.strip() == "[]"


def _private_imports(name: str, path: Path) -> Iterator[str]:
    """Where ``name``'s source takes a private name (``_x``, not a dunder) from another module of ours: ``from M
    import _x``, or ``m._x`` on a module of ours it imported."""
    files = _files()
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    modules: dict[str, str] = {}  # local name -> module of ours it is bound to
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module in files and node.level == 0:
            for alias in node.names:
                if f"{node.module}.{alias.name}" in files:
                    modules[alias.asname or alias.name] = f"{node.module}.{alias.name}"
                elif _private(alias.name) and node.module != name:
                    yield f"{path.relative_to(ROOT)}:{node.lineno}: from {node.module} import {alias.name}"
        elif isinstance(node, ast.Import):
            modules.update((a.asname, a.name) for a in node.names if a.asname and a.name in files)
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and _private(node.attr):
            module = modules.get(node.value.id)
            if module is not None and module != name:
                yield f"{path.relative_to(ROOT)}:{node.lineno}: {node.value.id}.{node.attr} ({module})"


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def test_no_module_takes_a_private_name_from_another() -> None:
    """A leading underscore means "this module's own": no module of the package imports one from another (tests may,
    to test a part on its own). What two modules share gets a public name in the one that owns it."""
    hits = [hit for name, path in sorted(_files().items()) for hit in _private_imports(name, path)]
    assert hits == []


#: The sizes a newcomer can read at one sitting (issue 24): a module, and a function from its ``def`` to its end.
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80


class TestSizes:
    def test_no_module_is_longer_than_a_sitting(self) -> None:
        """No module of the package is over 500 lines: a longer one is split along its seams."""
        long = {
            name: n for name, path in _files().items() if (n := len(path.read_text().splitlines())) > MAX_MODULE_LINES
        }
        assert long == {}

    def test_no_function_is_longer_than_a_screen_or_two(self) -> None:
        """No function or method of the package is over 80 lines, ``def`` (or its first decorator) to its end."""
        long = {}
        for name, path in _files().items():
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    start = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                    if (n := (node.end_lineno or node.lineno) - start + 1) > MAX_FUNCTION_LINES:
                        long[f"{name}.{node.name}"] = n
        assert long == {}
