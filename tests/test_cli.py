"""The `sprayer` command finds every subcommand module and refuses a bare call."""
import pkgutil

import pytest

from sprayer import cli, commands


def test_every_command_module_registers_a_subcommand():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    modules = {m.name for m in pkgutil.iter_modules(commands.__path__)}
    for name in modules:
        assert any(choice.startswith(name) or name.startswith(choice) for choice in sub.choices), name


def test_bare_call_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main([])
    assert exc.value.code == 2
    assert "COMMAND" in capsys.readouterr().err
