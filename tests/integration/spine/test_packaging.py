"""The distribution is one import package, ``arcus``: what the wheel holds, and that it runs on its own.

The wheel is built once for the file (``pip wheel --no-build-isolation``: no index is asked) from a copy of what it
is built from, so the checkout is left as it was.
"""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
#: The folders at the top of the repository that the wheel maps under ``arcus`` (pyproject.toml's package-dir).
FOLDERS = ("runtime", "probes", "gauges", "analyzers", "tactics", "robot_sim", "recordings")
#: What the build reads besides the folders.
BUILD_FILES = ("pyproject.toml", "README.md")


def _sources() -> set[str]:
    """Every file the wheel should carry, as its path in the wheel: the folders' modules and data under arcus/."""
    out = {f"arcus/{p.name}" for p in (ROOT / "arcus").iterdir() if p.is_file()}
    for folder in FOLDERS:
        for path in (ROOT / folder).rglob("*"):
            if path.is_file() and "__pycache__" not in path.parts:
                out.add(f"arcus/{path.relative_to(ROOT).as_posix()}")
    return out


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel ``pip wheel`` builds from a copy of the checkout's sources."""
    src = tmp_path_factory.mktemp("src")
    for name in BUILD_FILES:
        shutil.copy2(ROOT / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__")
    for name in ("arcus", *FOLDERS):
        shutil.copytree(ROOT / name, src / name, symlinks=True, ignore=ignore)
    out = tmp_path_factory.mktemp("wheel")
    command = [sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "--no-build-isolation", "-w", str(out)]
    subprocess.run(command, capture_output=True, text=True, check=True, timeout=300)
    (built,) = out.glob("arcus-*.whl")
    return built


def _names(wheel: Path) -> list[str]:
    with zipfile.ZipFile(wheel) as archive:
        return archive.namelist()


class TestWheel:
    def test_the_only_top_level_package_is_arcus(self, wheel: Path) -> None:
        """Nothing but arcus/ and its dist-info sits at the top of the wheel, and top_level.txt names arcus alone."""
        tops = {name.split("/", 1)[0] for name in _names(wheel)}
        assert {t for t in tops if not t.endswith(".dist-info")} == {"arcus"}
        with zipfile.ZipFile(wheel) as archive:
            (top_level,) = [n for n in archive.namelist() if n.endswith(".dist-info/top_level.txt")]
            assert archive.read(top_level).decode().split() == ["arcus"]

    def test_it_carries_every_module_and_data_file(self, wheel: Path) -> None:
        """Every file of the folders (modules, runtime/data, the Foxglove layout) and arcus/py.typed is in the wheel,
        under arcus/: a package missing from pyproject.toml's list would leave its modules out."""
        names = {n for n in _names(wheel) if not n.split("/", 1)[0].endswith(".dist-info")}
        assert names == _sources()
        assert {"arcus/py.typed", "arcus/runtime/data/foxglove-layout.json"} <= names

    def test_the_console_script_is_arcus(self, wheel: Path) -> None:
        """The wheel's entry point ``arcus`` calls the CLI's main under its arcus name."""
        with zipfile.ZipFile(wheel) as archive:
            (entry,) = [n for n in archive.namelist() if n.endswith(".dist-info/entry_points.txt")]
            text = archive.read(entry).decode()
        assert "arcus = arcus.runtime.cli.main:main" in text


def _old_name_imports(path: Path) -> Iterator[str]:
    """``import X`` / ``from X import`` of a folder's bare name (not under arcus) in one Python file."""
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        names = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        for name in names:
            if name.split(".", 1)[0] in FOLDERS:
                yield f"{path.relative_to(ROOT)}:{node.lineno}: {name}"


class TestOneName:
    def test_no_code_imports_a_folder_by_its_bare_name(self) -> None:
        """Code, tests, benchmarks and scripts import ``arcus.runtime...``, never ``runtime...``."""
        files = [p for d in (*FOLDERS, "arcus", "tests", "benchmarks", "scripts") for p in (ROOT / d).rglob("*.py")]
        assert [hit for path in sorted(files) for hit in _old_name_imports(path)] == []

    def test_the_bare_names_do_not_import_in_the_dev_install(self, tmp_path: Path) -> None:
        """The editable install maps ``arcus`` alone: ``import runtime`` (or any other folder's name) fails, so a
        stray old import fails loudly instead of loading a module twice under two names."""
        code = (
            "import importlib.util, arcus.runtime\n"
            f"print([n for n in {FOLDERS!r} if importlib.util.find_spec(n) is not None])"
        )
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, check=True)
        assert done.stdout.strip() == "[]"


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh virtual environment with the wheel installed, its dependencies borrowed from this one's site-packages
    (a plain path in a .pth file: the editable install's own .pth files there are not read). Returns its bin/."""
    venv = tmp_path_factory.mktemp("venv")
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    install = [sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps", str(wheel)]
    subprocess.run(install, capture_output=True, text=True, check=True, timeout=300)
    site = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    Path(site, "borrowed.pth").write_text(sysconfig.get_path("purelib") + "\n")
    return venv / "bin"


@pytest.mark.integration
class TestInstalled:
    def test_the_bare_names_do_not_import(self, installed: Path, tmp_path: Path) -> None:
        """Installed from the wheel, ``arcus`` imports from site-packages and no folder's bare name imports at all."""
        code = (
            "import importlib.util, arcus.runtime\n"
            "print(arcus.runtime.__file__)\n"
            f"print([n for n in {FOLDERS!r} if importlib.util.find_spec(n) is not None])"
        )
        done = subprocess.run(
            [str(installed / "python"), "-c", code], capture_output=True, text=True, cwd=tmp_path, check=True
        )
        where, bare = done.stdout.splitlines()
        assert "site-packages" in where
        assert not where.startswith(str(ROOT))
        assert bare == "[]"

    @pytest.mark.timeout(300)
    def test_arcus_run_works_from_an_empty_folder(self, installed: Path, tmp_path: Path) -> None:
        """``arcus run`` with no arguments, in an empty folder outside the checkout, runs CP1's sample mission from
        the wheel's own data (its robot process too) and leaves the recording in ./runs."""
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
        env["PATH"] = f"{installed}{os.pathsep}{env.get('PATH', '')}"
        done = subprocess.run(
            [str(installed / "arcus"), "run", "--json"],
            capture_output=True,
            text=True,
            cwd=tmp_path,
            env=env,
            timeout=280,
            check=False,
        )
        assert done.returncode == 0, done.stderr[-2000:]
        summary = json.loads(done.stdout)
        assert summary["outcome"] == "at-goal"
        assert (tmp_path / summary["recording"]).resolve().parent == (tmp_path / "runs").resolve()
        assert list((tmp_path / "runs").glob("*.mcap"))
