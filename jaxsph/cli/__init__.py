"""Command line: ``jaxsph {run,calibrate,sweep,study,cost,advise,map} ...``.

One contract for every subcommand:

- every user error (a bad value, a bad combination, a path that cannot be
  written or read) is found before anything is compiled and gives one line on
  stderr (what, which value, what would be valid) and exit 2, no traceback,
  nothing on stdout, no output file;
- a run that goes unstable or whose moving particles leave their pairs is a
  status, never a number: exit 3, saying which;
- anything unexpected is caught here: its traceback goes to a log file whose
  path the message names, exit 1 (``--debug`` shows it instead).

Progress goes to stderr (off with ``--quiet``): on a terminal one line updated
in place; otherwise at most a line every few seconds; nothing for work that
ends within two seconds.
"""
from __future__ import annotations

import os
import sys
import tempfile
import traceback

from . import (advise as _advise, calibrate as _calibrate, cost as _cost, map as _map, run as _run, study as _study,
               sweep as _sweep)
from .advise import cmd_advise
from .calibrate import cmd_calibrate
from .common import (EXIT_INTERNAL, EXIT_OK, EXIT_UNSTABLE, EXIT_USAGE, Progress, Unstable, _Parser, build_scene,
                     check_input_file, check_output_dir, check_output_file)
from .cost import cmd_cost
from .map import cmd_map
from .run import cmd_run
from .study import cmd_study
from .sweep import cmd_sweep

__all__ = ["main", "make_parser", "build_scene", "Progress", "check_output_file", "check_output_dir",
           "check_input_file", "EXIT_OK", "EXIT_INTERNAL", "EXIT_USAGE", "EXIT_UNSTABLE"]


def make_parser():
    """The parser: one module per subcommand adds its own; the commands are
    looked up here when the parser is made."""
    p = _Parser(prog="jaxsph", description="Differentiable SPH for sound waves")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    for mod, fn in ((_run, cmd_run), (_calibrate, cmd_calibrate), (_sweep, cmd_sweep), (_study, cmd_study),
                    (_cost, cmd_cost), (_advise, cmd_advise), (_map, cmd_map)):
        mod.add_parser(sub).set_defaults(func=fn)
    return p


def _log_internal_error(argv) -> str:
    fd, path = tempfile.mkstemp(prefix="jaxsph-error-", suffix=".log")
    with os.fdopen(fd, "w") as f:
        f.write(f"jaxsph {' '.join(argv)}\n\n")
        traceback.print_exc(file=f)
    return path


def main(argv=None) -> int:
    import warnings

    argv = sys.argv[1:] if argv is None else list(argv)
    args = make_parser().parse_args(argv)
    said = set()

    def warn_once(msg, cat, *a, **k):
        text = str(msg)
        if text not in said:
            said.add(text)
            print(f"jaxsph: warning: {text}", file=sys.stderr)

    from ..solver.types import SimulationError

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = warn_once
        try:
            return args.func(args)
        except ValueError as e:
            print(f"jaxsph: error: {e}", file=sys.stderr)
            return EXIT_USAGE
        except (Unstable, SimulationError) as e:
            print(f"jaxsph: {e}", file=sys.stderr)
            return EXIT_UNSTABLE
        except KeyboardInterrupt:
            print("jaxsph: interrupted", file=sys.stderr)
            return 130
        except Exception as e:  # noqa: BLE001 - the top of the program: log it, never a traceback
            if getattr(args, "debug", False):
                raise
            path = _log_internal_error(argv)
            print(f"jaxsph: internal error: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''} "
                  f"(the traceback is in {path}; --debug shows it)", file=sys.stderr)
            return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
