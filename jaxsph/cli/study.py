"""``jaxsph study``: the study rerun."""
from __future__ import annotations


from .common import (EXIT_OK, Progress, _add_common, _x64, check_output_dir)


def cmd_study(args) -> int:
    _x64()
    from ..study import run_study

    check_output_dir("--out", args.out)
    prog = Progress(args.quiet, delay=0.0)
    res = run_study(args.out, quick=args.quick, progress=prog.say)
    print(f"study written to {args.out}: table2.csv, table2.md, report.md, figures")
    for name in ("propagation", "interference"):
        r = res[name]
        print(f"  {name}: best alpha {r['best_alpha']:.2f} (eps_pre {r['best_eps']:.5e}), calibrated "
              f"{r['calibrated_alpha']:.4f}; standard SPH {r['eps_off']:.5e}")
    return EXIT_OK


def add_parser(sub):
    """The subcommand's parser (its ``func`` is set by :func:`jaxsph.cli.make_parser`)."""
    st = sub.add_parser("study", help="rerun the study (docs/physics.md section 7)")
    st.add_argument("--out", default="study", metavar="DIR")
    st.add_argument("--quick", action="store_true", help="end times / 10 and coarse grids")
    _add_common(st)
    return st
