"""The ``arcus`` command itself: version, help, usage errors, exit codes, help on every argument, --json output."""

from __future__ import annotations

import argparse
import importlib
import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from arcus.runtime.cli.main import COMMAND_MODULES, COMMANDS, build_parser, main


def _arguments(parser: argparse.ArgumentParser, name: str) -> Iterator[tuple[str, argparse.Action]]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield name, action
            for sub_name, sub in action.choices.items():
                yield from _arguments(sub, f"{name} {sub_name}")
        else:
            yield name, action


class TestTopLevel:
    def test_version(self, capsys: pytest.CaptureFixture[str]) -> None:
        """``arcus --version`` prints the installed version and exits 0."""
        with pytest.raises(SystemExit) as stop:
            main(["--version"])
        assert stop.value.code == 0
        assert capsys.readouterr().out.startswith("arcus 0.")

    def test_bare_arcus_prints_help_with_exit_codes(self, capsys: pytest.CaptureFixture[str]) -> None:
        """Without a command, arcus prints its help (commands and the exit-code table) and exits 0."""
        assert main([]) == 0
        out = capsys.readouterr().out
        assert "usage: arcus" in out
        assert "run " in out
        assert "exit codes:" in out
        assert "3    arcus regress, rerun" in out
        assert "4    info, replay, regress, rerun" in out

    def test_unknown_flag_prints_the_subcommand_usage(self, capsys: pytest.CaptureFixture[str]) -> None:
        """``arcus run --frobnicate`` exits 2 with run's usage, not the top-level one."""
        with pytest.raises(SystemExit) as stop:
            main(["run", "--frobnicate"])
        assert stop.value.code == 2
        err = capsys.readouterr().err
        assert err.startswith("usage: arcus run")
        assert "arcus run: error: unrecognized arguments: --frobnicate" in err

    def test_every_argument_has_help(self) -> None:
        """Each argument of each command (and each nested command group) says what it is for."""
        missing = [
            f"{name} {action.option_strings or action.dest}"
            for name, action in _arguments(build_parser(), "arcus")
            if action.help is None
        ]
        assert missing == []

    def test_config_means_a_settings_file_everywhere(self) -> None:
        """``--config`` is a settings file in every command; plan names its start configuration --start-config."""
        for name, action in _arguments(build_parser(), "arcus"):
            if "--config" in action.option_strings:
                assert "toml" in (action.help or ""), name


class TestOneCommandRegistered:
    def test_the_table_names_each_commands_module(self) -> None:
        """COMMANDS maps every command to the module that registers it, and no command to any other."""
        registered = {}
        for name in COMMAND_MODULES:
            sub = argparse.ArgumentParser().add_subparsers()
            importlib.import_module(name).register(sub)
            registered.update(dict.fromkeys(sub.choices, name))
        assert registered == COMMANDS

    def test_a_named_command_gets_only_its_own_module(self) -> None:
        """``arcus learn ...`` registers the learning commands alone; a bare ``arcus`` or a typo gets all."""
        sub_choices = {
            tuple(argv): set(
                next(a for a in build_parser(argv)._actions if isinstance(a, argparse._SubParsersAction)).choices
            )
            for argv in (["-v", "learn", "--budget", "5"], [], ["lern"])
        }
        assert sub_choices[("-v", "learn", "--budget", "5")] == {"learn", "pareto", "predict", "models"}
        assert sub_choices[()] == set(COMMANDS) == sub_choices[("lern",)]

    def test_commands_reach_their_handlers_without_their_heavy_modules(self) -> None:
        """Parsing ``arcus harness report``, ``arcus info`` or ``arcus run`` in a fresh interpreter loads neither the
        harness's result models (pydantic), nor the campaign, nor asyncio: their handlers import them."""
        import subprocess
        import sys

        for argv in (["harness", "report", "results"], ["info", "x.mcap"], ["run"], ["cat", "x.mcap"]):
            code = (
                "import sys\n"
                "from arcus.runtime.cli.main import build_parser\n"
                f"args = build_parser({argv!r}).parse_args({argv!r})\n"
                "assert callable(args.handler)\n"
                "heavy = ('pydantic', 'asyncio', 'arcus.runtime.evaluation.campaign',"
                " 'arcus.runtime.evaluation.results', 'structlog')\n"
                "print(sorted(m for m in heavy if m in sys.modules))"
            )
            out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
            assert out.stdout.strip() == "[]", (argv, out.stdout)


class TestJson:
    def test_pareto_and_predict(self, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
        """pareto --json prints the front as one object; predict --json one object per configuration."""
        front = tmp_path / "front.json"
        assert main(["pareto", "--power-model", "0", "--json", "-o", str(front)]) == 0
        body = json.loads(capsys.readouterr().out)
        assert body["enumerated"] == 2**20
        assert body["configurations"] == json.loads(front.read_text())["configurations"]
        configs = tmp_path / "configs.csv"
        configs.write_text("config\n0\n5\n")
        model = tmp_path / "power.txt"
        model.write_text("1.5 + 2.0 * o0")
        assert main(["predict", str(model), str(configs), "--json"]) == 0
        rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
        assert [row["config"] for row in rows] == [0, 5]
        assert set(rows[0]) == {"config", "value"}


class TestTerminalHabits:
    def test_quiet_and_verbose_reach_nested_commands(self) -> None:
        """-q, -v and --color/--no-color are taken after any command, nested ones too (arcus harness report -q)."""
        args = build_parser(["harness", "report", "results", "-q", "--no-color"]).parse_args(
            ["harness", "report", "results", "-q", "--no-color"]
        )
        assert (args.quiet, args.color) == (1, False)
        args = build_parser(["info", "x.mcap"]).parse_args(["-v", "info", "x.mcap"])
        assert (args.verbose, args.color) == (1, None)

    def test_no_color_is_honoured_unless_a_flag_says_otherwise(self, monkeypatch: pytest.MonkeyPatch) -> None:
        """NO_COLOR (set, not empty) turns colour off on a terminal; --color and --no-color win over it."""
        import io

        from arcus.runtime.verbosity import set_color, use_color

        class Terminal(io.StringIO):
            def isatty(self) -> bool:
                return True

        try:
            set_color(None)
            monkeypatch.setenv("NO_COLOR", "1")
            assert use_color(Terminal()) is False
            monkeypatch.setenv("NO_COLOR", "")
            assert use_color(Terminal()) is True
            assert use_color(io.StringIO()) is False
            monkeypatch.setenv("NO_COLOR", "1")
            set_color(True)
            assert use_color(Terminal()) is True
            set_color(False)
            monkeypatch.delenv("NO_COLOR")
            assert use_color(Terminal()) is False
        finally:
            set_color(None)

    def test_the_log_console_follows_the_colour_setting(self, monkeypatch: pytest.MonkeyPatch) -> None:
        """configure_logging builds the terminal's renderer without colours under NO_COLOR."""
        from arcus.runtime import logs
        from arcus.runtime.verbosity import set_color

        set_color(None)
        monkeypatch.setenv("NO_COLOR", "1")
        logs.configure_logging()
        rendered = logs._console(None, "info", {"event": "symptom_detected", "level": "info"})
        assert "\x1b[" not in rendered


def test_the_readme_lists_every_command() -> None:
    """Every subcommand (and every harness subcommand) appears in the README's command list as `arcus NAME`."""
    from arcus.runtime.evaluation.commands import SUBCOMMANDS

    readme = (Path(__file__).parents[3] / "README.md").read_text()
    missing = [name for name in COMMANDS if f"arcus {name}" not in readme]
    missing += [f"harness {name}" for name in SUBCOMMANDS if f"arcus harness {name}" not in readme]
    assert missing == []
