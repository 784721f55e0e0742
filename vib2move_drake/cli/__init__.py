"""The ``vib2move`` command line: one module per subcommand.

Each subcommand module defines ``HELP`` (one line), ``add_arguments(parser)``
and ``run(args) -> int``.  Bad input raises ValueError (or CliError); it is
printed as ``vib2move <command>: error: ...`` with exit status 2.  So are,
as a last resort, a file that cannot be read or written (OSError, named),
a file that does not parse (a corrupt .npz or YAML, named when the error
names it), running out of memory, and standard output closed early (a
pipe into ``head``): one line, no traceback (:func:`main`).  Anything else
is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from vib2move_drake import __version__

#: Subcommand names, each a module of this package.
COMMANDS = ("predict", "relay", "tracker", "calibrate", "sim", "bench",
            "replay", "run")


class CliError(ValueError):
    """A user error on the command line: printed without a traceback."""


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vib2move",
        description="In-hand reconfiguration by fingertip vibration "
                    "(Vib2Move) in Drake.")
    parser.add_argument("--version", action="version",
                        version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", required=True,
                                     metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f"{__name__}.{name}")
        sub = commands.add_parser(name, help=module.HELP,
                                  description=module.HELP)
        module.add_arguments(sub)
        sub.set_defaults(_run=module.run, _parser=sub)
    return parser


def _attach_negative_values(argv: list[str]) -> list[str]:
    """Lets ``--finger -30,0,0`` mean ``--finger=-30,0,0``.

    argparse takes a token that starts with '-' and is not a plain number for
    an option; poses such as ``-30,0,0`` are values.
    """
    out: list[str] = []
    for token in argv:
        if (out and out[-1].startswith("--") and "=" not in out[-1]
                and re.match(r"^-[\d.]", token)):
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def _one_line(text) -> str:
    return " ".join(str(text).split())


def _file_error(error: OSError) -> str:
    """One line for an OSError, naming its file(s)."""
    what = error.strerror or _one_line(error) or type(error).__name__
    names = [n for n in (error.filename, getattr(error, "filename2", None))
             if n is not None]
    if names:
        return f"{' -> '.join(repr(str(n)) for n in names)}: {what}"
    return f"{type(error).__name__}: {what}"


def _stdout_closed():
    """After a BrokenPipeError: send what is left to /dev/null, so that
    Python's final flush of stdout does not fail again."""
    import os
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def main(argv=None) -> int:
    """Entry point of the ``vib2move`` console script."""
    parser = _build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(_attach_negative_values(argv))
    import zipfile

    def fail(message: str):
        try:
            args._parser.exit(2, f"vib2move {args.command}: error: "
                                 f"{_one_line(message)}\n")
        except BrokenPipeError:      # stderr closed too
            raise SystemExit(2) from None

    try:
        return int(args._run(args) or 0)
    except ValueError as error:     # bad input (UnicodeDecodeError too)
        fail(str(error))
    except BrokenPipeError:
        _stdout_closed()
        fail("standard output was closed before the output was written "
             "(a pipe into `head`?)")
    except OSError as error:
        fail(_file_error(error))
    except (zipfile.BadZipFile, EOFError) as error:
        fail(f"a file does not read as it should (corrupt or truncated): "
             f"{type(error).__name__}: {error}")
    except MemoryError:
        fail("out of memory: an option asks for too much (a count or a "
             "size?)")
    except KeyboardInterrupt:
        try:
            print(f"vib2move {args.command}: interrupted", file=sys.stderr)
        except OSError:
            pass
        return 130
    except Exception as error:
        if type(error).__module__.startswith("yaml"):    # PyYAML's errors
            fail(f"YAML: {error}")
        raise


if __name__ == "__main__":
    sys.exit(main())
