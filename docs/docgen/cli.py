"""The Command line page: `regdyn --help` and every subcommand's help, from the parser that
`regdyn.cli.main` builds (captured, not copied)."""

from __future__ import annotations

import argparse
import contextlib
import io
from typing import Any


class _CapturedError(Exception):
    def __init__(self, parser: argparse.ArgumentParser) -> None:
        self.parser = parser


def cli_parser() -> argparse.ArgumentParser:
    """The parser ``regdyn.cli.main`` builds, caught where it would parse (nothing runs)."""
    from regdyn import cli

    def capture(self: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> Any:
        raise _CapturedError(self)

    original = argparse.ArgumentParser.parse_args
    argparse.ArgumentParser.parse_args = capture  # type: ignore[method-assign]
    try:
        cli.main([])
    except _CapturedError as c:
        return c.parser
    finally:
        argparse.ArgumentParser.parse_args = original  # type: ignore[method-assign]
    raise RuntimeError("regdyn.cli.main returned without parsing its arguments")


def _help(parser: argparse.ArgumentParser) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        parser.print_help()
    return out.getvalue().rstrip()


def _wide(parser: argparse.ArgumentParser) -> None:
    # help text independent of the terminal that runs `make docs`
    cls = parser.formatter_class
    parser.formatter_class = lambda prog: cls(prog, width=100)  # type: ignore[misc,operator]


def cli_markdown() -> str:
    """The Command line reference page: the top-level help, then one section per subcommand."""
    parser = cli_parser()
    _wide(parser)
    lines = [
        "# Command line",
        "",
        "Generated from the argparse parser of `regdyn.cli` when the site is built, so it is",
        "what `regdyn --help` and `regdyn COMMAND --help` print. Errors are one line,",
        "`regdyn: error: ...`, with exit status 2.",
        "",
        "```text",
        _help(parser),
        "```",
    ]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                _wide(sub)
                lines += ["", f"## regdyn {name}", "", "```text", _help(sub), "```"]
    return "\n".join(lines) + "\n"
