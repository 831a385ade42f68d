"""The CLI's one error contract, walked over every option of every subcommand:
a bad value exits 2 with one line on stderr, nothing on stdout, and no file
written; unstable runs are a status (exit 3), never a number; an unexpected
error is logged, exit 1."""
import csv
import json
import os

import pytest

from jaxsph.cli import main, make_parser

SCENE_BAD = {
    "--alpha": ["nan", "-1", "x"], "--beta": ["inf", "-0.5"], "--viscosity": ["strong"],
    "--courant": ["0", "-1", "x"], "--dx": ["0", "100", "x"], "--h": ["0", "0.01", "x"], "--kernel": ["box"],
    "--integrator": ["euler"], "--source-drive": ["x"], "--dt-scale": ["c"], "--end-time": ["0", "-1", "100"],
    "--sensors": ["1,a", "500"], "--sensor-stride": ["0", "x"], "--snapshots": ["0.5", "x"],
    "--walls": ["rigid", "wall,open", "rigid,open;rigid,open"], "--kernel-correction": ["cspx"],
    "--jitter": ["-0.1", "0.6", "x"], "--absorber": ["1", "2.4,8,2.5", "x", "-1,8", "2.4,8,7"],
}
#: the gas tubes' options: refused for an acoustic scene (any value), and bad values for a tube
GAS_OPTS = ["--particles", "--eta", "--smoothing", "--density", "--energy", "--alpha-min", "--alpha-max", "--ell",
            "--alpha-u", "--t-end", "--window", "--near", "--far-capacity", "--amplitude", "--sigma", "--eos", "--form"]
GAS_FOREIGN = {o: ["1"] for o in GAS_OPTS}
GAS_BAD = [
    ["run", "sod", "--particles", "0"], ["run", "sod", "--particles", "x"], ["run", "sod", "--eta", "0"],
    ["run", "sod", "--eta", "x"], ["run", "sod", "--smoothing", "smooth"], ["run", "sod", "--density", "x"],
    ["run", "sod", "--energy", "x"], ["run", "sod", "--alpha-min", "-1"], ["run", "sod", "--alpha-max", "0"],
    ["run", "sod", "--alpha-min", "2", "--alpha-max", "1"], ["run", "sod", "--ell", "0"],
    ["run", "sod", "--alpha-u", "-1"], ["run", "noh", "--alpha-u", "nan"], ["run", "sod", "--t-end", "0"],
    ["run", "sod", "--window", "0"], ["run", "sod", "--near", "0"], ["run", "sod", "--far-capacity", "0"],
    ["run", "sod", "--near", "x"], ["run", "sod", "--courant", "0"], ["run", "sod", "--kernel", "box"],
    ["run", "sod", "--integrator", "euler"], ["run", "sod", "--alpha", "-1"], ["run", "sod", "--alpha", "law"],
    ["run", "sod", "--beta", "inf"], ["run", "sod", "--dx", "0.01"], ["run", "sod", "--walls", "rigid,rigid"],
    ["run", "strong_tube", "--fixed"], ["run", "sod", "--plot", "out.txt"], ["run", "sod", "--save", "DIR"],
    ["calibrate", "sod", "--free", "gamma"], ["calibrate", "sod", "--free", "alpha_u"],
    ["calibrate", "sod", "--free", "ell"], ["calibrate", "sod", "--switch", "--free", "alpha"],
    ["calibrate", "sod", "--free", "alpha,alpha"], ["calibrate", "sod", "--weight", "-1"],
    ["calibrate", "sod", "--mode", "x"], ["calibrate", "sod", "--iterations", "0"],
    ["calibrate", "sod", "--start", "-1,0"], ["calibrate", "sod", "--start", "1"],
    ["calibrate", "sod", "--history", "h.jsonl"], ["calibrate", "sod", "--target", "x.npz"],
    ["calibrate", "sod", "--plot", "missing/out.png"],
    ["map", "sod", "--particles", "0"], ["map", "sod", "--h-ratio", "0"], ["map", "sod", "--iterations", "0"],
    ["map", "sod", "--dx", "0.1"], ["map", "sod", "--free-beta"], ["map", "sod", "--out", "FILE"],
    ["run", "steepening", "--amplitude", "0"], ["run", "steepening", "--amplitude", "1000"],
    ["run", "steepening", "--sigma", "-1"], ["run", "steepening", "--particles", "5"],
    ["run", "steepening", "--eos", "ideal_gas"], ["run", "steepening", "--form", "x"],
    ["run", "steepening", "--smoothing", "fixed"], ["run", "steepening", "--dx", "0.1"],
    ["run", "steepening", "--alpha", "law"], ["run", "steepening", "--plot", "out.txt"],
    ["run", "sod", "--amplitude", "3"], ["run", "noh", "--sigma", "2"],
    ["calibrate", "steepening", "--free", "gamma"], ["calibrate", "steepening", "--mode", "forward"],
    ["calibrate", "steepening", "--iterations", "0"], ["calibrate", "steepening", "--start", "-1,0"],
    ["cost", "steepening", "--repeats", "0"], ["cost", "steepening", "--out", "FILE"],
    ["map", "steepening", "--amplitude", "0"], ["map", "steepening", "--periods", "0"],
    ["map", "steepening", "--h-ratio", "1"], ["map", "steepening", "--iterations", "0"],
    ["map", "sod", "--amplitude", "1"], ["map", "propagation", "--periods", "2"],
    ["run", "driven", "--amplitude", "0"], ["run", "driven", "--amplitude", "1e6"],
    ["run", "driven", "--source-drive", "p"], ["run", "driven", "--particles", "100"],
    ["run", "driven", "--sigma", "1"], ["run", "driven", "--dx", "-1"], ["run", "driven", "--window", "3"],
    ["run", "driven", "--sensors", "3"], ["run", "driven", "--plot", "out.txt"],
    ["calibrate", "driven"], ["map", "driven"], ["run", "driven", "--switch"], ["run", "driven", "--ell", "0.1"],
    ["run", "steepening", "--alpha-min", "-1"], ["run", "steepening", "--alpha-min", "2", "--alpha-max", "1"],
    ["calibrate", "steepening", "--switch", "--free", "alpha"], ["calibrate", "steepening", "--free", "ell"],
]
#: "/proc/...": a folder root may write by its permission bits but cannot create a file in
OUT_FILE_BAD = ["DIR", "missing/out{suffix}", "out.txt", "/proc/jaxsph-out{suffix}"]
OUT_DIR_BAD = ["FILE", "/proc/jaxsph-out", "/proc/jaxsph-out/deeper"]
#: per subcommand: option -> bad values ("DIR": an existing directory; "FILE": an existing plain
#: file; "BADNPZ": a file that is not an npz; "{suffix}": the option's own suffix).  FLAGS: options
#: without a value, whose only bad use is a combination (listed in COMBOS).
BAD = {
    "run": {**SCENE_BAD, "--plot": [v.format(suffix=".png") for v in OUT_FILE_BAD],
            "--save": [v.format(suffix=".npz") for v in OUT_FILE_BAD] + ["/proc/jaxsph-out.vtu"],
            "--repeats": ["-1", "x"], "--devices": ["0", "x", "64"], **GAS_FOREIGN},
    "calibrate": {**SCENE_BAD, "--free": ["gamma", "alpha,alpha", ","], "--start": ["0.1", "a,b", "-1,0"],
                  "--starts": ["0.1", "0,0.5;a,b", "0,0.5;-1,0", "0,0.5;"],
                  "--optimizer": ["newton"], "--lr": ["-1", "0", "x"], "--iterations": ["0", "x"],
                  "--mode": ["sideways"], "--target": ["/nonexistent.npz", "DIR", "BADNPZ"],
                  "--history": ["DIR", "missing/h.jsonl", "/proc/h.jsonl"], "--plot": [v.format(suffix=".png") for v in OUT_FILE_BAD],
                  "--landscape-grid": ["9", "axb", "1x1"], "--also": ["tsunami", "missing.toml"],
                  "--omegas": ["0,50", "x", "50"], "--robust": ["median"], **GAS_FOREIGN, "--weight": ["1"]},
    "sweep": {"--courant": ["0.02,-0.04", "x"], "--alpha": ["0,-1"], "--beta": ["0,nan"], "--dx": ["0.04,0"],
              "--kernel": ["box"], "--integrator": ["euler"], "--h": ["0", "x"], "--end-time": ["100"],
              "--strategy": ["threads"], "--out": OUT_DIR_BAD, "--cluster": ["localhost:8786", "x"]},
    "study": {"--out": OUT_DIR_BAD},
    "cost": {"--repeats": ["0", "x"], "--out": OUT_DIR_BAD},
    "advise": {"--rms": ["0", "-1", "x"], "--eps-pre": ["x", "1e-3"], "--end-time": ["0", "100"],
               "--kernels": ["box"], "--integrators": ["euler"], "--motion": ["floating"], "--precisions": ["float16"],
               "--dx-factors": ["0", "1,-2", "x", "2000"], "--ratios": ["0.5", "x"], "--courant-fractions": ["1.2", "0"],
               "--verify": ["0", "x"], "--max-verify": ["0"], "--calibration-runs": ["0"], "--repeats": ["0"],
               "--plot": [v.format(suffix=".png") for v in OUT_FILE_BAD], "--alpha": ["0.1", "x"]},
    "map": {"--dx": ["0.04,0", "x"], "--h-ratio": ["0.5", "x"], "--kernel": ["box"], "--courant": ["-0.1", "x"],
            "--integrator": ["euler"], "--motion": ["sideways"], "--jitter": ["-0.1", "0.9"], "--omega": ["0", "x"],
            "--beta": ["-1", "x"], "--end-time": ["100", "0"], "--out": OUT_DIR_BAD,
            "--cluster": ["localhost:8786", "x"], "--dim": ["4", "0", "x", "1.5"], "--particles": ["1", "x"],
            "--iterations": ["1", "x"], "--amplitude": ["1", "x"], "--periods": ["2", "x"]},
}
FLAGS = {"--quiet", "--debug", "--json", "--float32", "--fixed", "--moving", "--resume", "--overwrite", "--extrapolate", "--quick", "--force-free", "--free-beta", "--switch",
         "-h", "--help"}
COMBOS = [["run", "propagation", "--fixed", "--moving"], ["calibrate", "propagation", "--resume"],
          ["calibrate", "propagation", "--overwrite"],
          ["run", "propagation", "--walls", "open,absorbing"], ["run", "propagation", "--absorber", "2.4,8"],
          ["calibrate", "propagation", "--starts", "0,0.5;0.1,1", "--start", "0,0.5"],
          ["calibrate", "propagation", "--starts", "0,0.5;0.1,1", "--history", "h.jsonl"],
          ["sweep", "propagation", "--fixed", "--moving"], ["map", "propagation", "--resume"],
          ["map", "pulse", "--omega", "50"], ["map", "pulse2d", "--dim", "3"], ["map", "rigid_end", "--dim", "2"],
          ["calibrate", "propagation", "--also", "interference", "--starts", "0,0.5;0.1,1"],
          ["calibrate", "propagation", "--also", "interference", "--history", "h.jsonl"],
          ["calibrate", "pulse", "--omegas", "40,50"], ["run", "propagation", "--switch"],
          ["calibrate", "propagation", "--switch"]]
POSITIONAL_BAD = [["run", "tsunami"], ["run", "missing.toml"], ["calibrate", "tsunami"], ["sweep", "tsunami"],
                  ["cost", "tsunami"], ["advise", "tsunami", "--rms", "1"], ["advise", "propagation"],
                  ["advise", "absorber", "--rms", "1"], ["map", "tsunami"], ["fly"], ["run"]]
SCENE_ARG = {"run": ["propagation"], "calibrate": ["propagation"], "sweep": ["propagation"], "study": [], "cost": [],
             "advise": ["propagation", "--rms", "0.5"], "map": ["propagation"]}


def _subparsers():
    p = make_parser()
    action = next(a for a in p._actions if a.__class__.__name__ == "_SubParsersAction")
    return action.choices


def test_the_table_covers_every_option_of_every_subcommand():
    for name, sp in _subparsers().items():
        opts = {o for a in sp._actions for o in a.option_strings}
        missing = opts - set(BAD[name]) - FLAGS
        assert not missing, f"{name}: options without bad values in this test: {sorted(missing)}"


def _cases():
    for sub, table in BAD.items():
        for opt, vals in table.items():
            for v in vals:
                yield [sub, *SCENE_ARG[sub], opt, v]
    yield from COMBOS
    yield from POSITIONAL_BAD
    yield from GAS_BAD


def _materialise(argv, tmp_path):
    out = []
    for a in argv:
        if a == "DIR":
            (tmp_path / "adir").mkdir(exist_ok=True)
            a = str(tmp_path / "adir")
        elif a == "FILE":
            a = str(tmp_path / "afile")
            open(a, "w").write("x")
        elif a == "BADNPZ":
            a = str(tmp_path / "bad.npz")
            open(a, "w").write("not an npz")
        out.append(a)
    return out


@pytest.mark.parametrize("argv", list(_cases()), ids=lambda a: " ".join(a))
def test_bad_input_exits_2_with_one_line_and_writes_nothing(argv, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    argv = _materialise(argv, tmp_path)
    if "--landscape-grid" in argv:
        argv += ["--plot", "ok.png"]
    before = set(os.listdir(tmp_path))
    try:
        rc = main(argv)
    except SystemExit as e:
        rc = e.code
    out, err = capsys.readouterr()
    assert rc == 2, (rc, err)
    assert out == ""
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("jaxsph: warning")]
    assert len(lines) == 1 and "error" in lines[0] and "Traceback" not in err, err
    assert set(os.listdir(tmp_path)) == before


def test_a_sweep_with_one_unstable_courant_lane_writes_every_row_and_exits_3(tmp_path, capsys):
    # symplectic is stable below C* = 1.925 (cubic, h/dx = 3.25): 1.0 is ok, 2.5 blows up
    rc = main(["sweep", "pulse", "--end-time", "0.02", "--fixed", "--integrator", "symplectic",
               "--courant", "1.0,2.5", "--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 3 and "1 of 2 variants" in err and "C=2.5" in err and "unstable at step" in err
    rows = list(csv.DictReader(open(tmp_path / "sweep.csv")))
    assert [r["status"] for r in rows] == ["ok", "unstable"]
    assert float(rows[0]["eps_pre"]) > 0 and rows[1]["eps_pre"] == "" and rows[1]["rms"] == ""
    assert "step" in rows[1]["problem"]
    js_rows = json.loads((tmp_path / "sweep.json").read_text())
    assert js_rows[1]["eps_pre"] is None


def test_a_calibration_that_walks_into_instability_stops_with_its_history_intact(tmp_path, capsys):
    # Adam's first step moves alpha by lr * 0.01 = 100 against the gradient, past where the
    # explicit viscous term is stable at C = 0.04 (measured: alpha = 20 runs, alpha = 100 blows
    # up at step 9 of 1308)
    hist = tmp_path / "h.jsonl"
    argv = ["calibrate", "propagation", "--end-time", "0.02", "--fixed", "--free", "alpha", "--start", "0,0.5",
            "--lr", "10000", "--iterations", "4", "--history", str(hist), "--quiet"]
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 3 and "iteration 1" in err and "alpha=100" in err and "unstable at step" in err, err
    lines = [json.loads(x) for x in hist.read_text().splitlines()]
    assert "header" in lines[0] and [x["iteration"] for x in lines[1:]] == [0]
    # --resume continues from the last good iteration: the same iteration walks in again
    rc = main(argv + ["--resume"])
    err = capsys.readouterr().err
    assert rc == 3 and "iteration 1" in err and "iterations 1-0" not in err
    assert [json.loads(x).get("iteration") for x in hist.read_text().splitlines()[1:]] == [0]


def test_a_moving_run_that_leaves_its_pairs_exits_3(tmp_path, capsys):
    toml = tmp_path / "loud.toml"
    toml.write_text('preset = "propagation"\nend_time = 0.15\n[[sources]]\nlo = -10.0\nhi = 0.0\n'
                    'amplitude = 100.0\nomega = 10.0\ndirection = 1\n')
    rc = main(["run", str(toml), "--quiet", "--json", "--save", str(tmp_path / "x.npz")])
    out, err = capsys.readouterr()
    assert rc == 3 and out == "" and "left the validity of their fixed pairs" in err
    assert not (tmp_path / "x.npz").exists()


def test_an_unexpected_error_is_logged_and_exits_1(monkeypatch, capsys):
    import jaxsph.cli as cli

    def boom(args):
        raise RuntimeError("something the code did not expect")

    monkeypatch.setattr(cli, "cmd_study", boom)
    rc = main(["study", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 1 and "internal error: RuntimeError" in err and "Traceback" not in err
    path = err.split("the traceback is in ")[1].split(";")[0]
    assert "Traceback" in open(path).read() and "something the code did not expect" in open(path).read()
    os.unlink(path)
    with pytest.raises(RuntimeError):
        main(["study", "--quiet", "--debug"])


def test_outputs_get_the_umasks_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        assert main(["run", "pulse", "--end-time", "0.002", "--quiet", "--save", str(tmp_path / "f.npz"),
                     "--plot", str(tmp_path / "f.png")]) == 0
    finally:
        os.umask(old)
    for f in ("f.npz", "f.png"):
        assert (os.stat(tmp_path / f).st_mode & 0o777) == 0o644


#: the values each option's help offers (every one must be in its help text and be accepted)
HELP_CHOICES = {
    ("run", "--kernel"): ["cubic", "quintic", "gaussian"], ("run", "--integrator"): ["liu", "symplectic"],
    ("run", "--source-drive"): ["pu", "p"], ("run", "--dt-scale"): ["h", "dx"],
    ("run", "--viscosity"): ["off", "monaghan"], ("run", "--kernel-correction"): ["off", "cspm"],
    ("run", "--walls"): ["open", "rigid", "soft", "absorbing"], ("run", "--alpha"): ["law"],
    ("calibrate", "--free"): ["alpha", "beta"], ("calibrate", "--mode"): ["forward", "reverse"],
    ("calibrate", "--robust"): ["mean", "worst"],
    ("calibrate", "--optimizer"): ["adam", "sgd", "adabelief", "rmsprop", "lion"],
    ("sweep", "--strategy"): ["auto", "sequential", "parallel", "vmap"],
    ("advise", "--motion"): ["fixed", "moving", "both"],
    ("advise", "--precisions"): ["float64", "float32", "both"],
    ("advise", "--kernels"): ["cubic", "quintic", "gaussian"], ("advise", "--integrators"): ["symplectic", "liu"],
}


def _help_of(sub, opt):
    sp = _subparsers()[sub]
    return next(a.help for a in sp._actions if opt in a.option_strings).replace("\n", " ")


def _accepts(sub, opt, value):
    """Build what the option feeds (scene, space, optimiser...) without running anything."""
    from jaxsph import cli
    from jaxsph.cli import advise as cli_advise
    from jaxsph.calibration import _check_free, _check_mode, _optimizer
    from jaxsph.solver.lanes import STRATEGIES

    if sub == "run":
        extra = {"--walls": [f"{value},{value}", *(["--absorber", "2.4,8"] if value == "absorbing" else [])]}.get(
            opt, [value])
        scene = {"open": "pulse", "absorbing": "absorber"}.get(value, "pipe") if opt == "--walls" else "propagation"
        cli.build_scene(make_parser().parse_args(["run", scene, opt, *extra]))
    elif (sub, opt) == ("calibrate", "--free"):
        _check_free((value,))
    elif (sub, opt) == ("calibrate", "--mode"):
        _check_mode(value)
    elif (sub, opt) == ("calibrate", "--robust"):
        from jaxsph.calibration import OBJECTIVES
        assert value in OBJECTIVES
    elif (sub, opt) == ("calibrate", "--optimizer"):
        _optimizer(value, 1.0, 1)
    elif sub == "sweep":
        assert value in STRATEGIES
    else:
        args = make_parser().parse_args(["advise", "propagation", "--rms", "1", opt, value])
        cli_advise._space_from_args(args, 1)


def test_every_choice_a_help_offers_is_accepted():
    for (sub, opt), values in HELP_CHOICES.items():
        text = _help_of(sub, opt)
        for v in values:
            assert v in text, (sub, opt, v, text)
            _accepts(sub, opt, v)


def test_every_subcommand_offers_the_presets_it_takes_and_only_those():
    """run, calibrate, sweep and map take every preset; cost offers those whose variants are all valid
    scenes (checked before any work: the table against cost.check_preset on every preset); advise
    those it can advise on (advise.refusal)."""
    from jaxsph import cli
    from jaxsph.advise import refusal
    from jaxsph.cost import COST_PRESETS, check_preset
    from jaxsph.scene import PRESETS

    offers = {"cost": set(COST_PRESETS), "advise": {p for p, f in PRESETS.items() if refusal(f()) is None}}
    assert "absorber" not in offers["advise"] and "pipe" not in offers["cost"]
    for name, sp in _subparsers().items():
        if name == "study":
            continue  # the study's scenes are its own
        text = " ".join(sp.format_help().split()).replace(",", " ").replace(")", " ").replace("(", " ").split()
        want = offers.get(name, set(PRESETS))
        assert want <= set(text), f"{name} --help does not name {want - set(text)}"
        assert not (set(PRESETS) - want) & set(text), f"{name} --help offers {(set(PRESETS) - want) & set(text)}"
    for p in PRESETS:
        cli.build_scene(make_parser().parse_args(["run", p]))
        for quick in (False, True):
            works = COST_PRESETS.get(p) == "full" or (quick and COST_PRESETS.get(p) == "quick")
            if works:
                check_preset(p, quick)
            else:
                with pytest.raises(ValueError, match="not a valid scene"):
                    check_preset(p, quick)


def test_cost_refuses_a_preset_before_any_work(tmp_path, capsys, monkeypatch):
    import jaxsph.cost as cost

    monkeypatch.setattr(cost, "calibrated_alpha", lambda *a, **k: pytest.fail("calibrated before the check"))
    assert main(["cost", "pulse2d", "--repeats", "1", "--quiet", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert "pulse2d" in err and "not a valid scene" in err and not (tmp_path / "c").exists()


def test_a_map_with_an_unstable_point_writes_its_row_and_exits_3(tmp_path, capsys):
    out = tmp_path / "m"
    assert main(["map", "pulse", "--end-time", "0.01", "--dx", "0.08", "--courant", "4", "--quiet",
                 "--out", str(out)]) == 3
    rows = list(csv.DictReader(open(out / "map.csv")))
    assert len(rows) == 1 and rows[0]["status"].startswith("unstable") and "step 3" in rows[0]["status"]
    assert "1 of 1 map points cannot be trusted" in capsys.readouterr().err


def test_one_meaning_for_one_option(capsys):
    """beta_Pi defaults to 0.5 wherever a subcommand turns the viscosity on; --dx keeps h/dx in every
    subcommand (unless --h); --moving/--fixed read the same in run and map; --sensors takes 2D points."""
    from jaxsph.cli import build_scene

    def scene(*argv, viscous=False):
        return build_scene(make_parser().parse_args(list(argv)), viscous=viscous)

    sc = scene("run", "propagation", "--alpha", "0.05")
    assert sc.viscosity == "monaghan" and sc.beta == 0.5
    assert scene("run", "propagation", "--alpha", "0.05", "--beta", "0").beta == 0.0
    assert scene("calibrate", "propagation", viscous=True).beta == 0.5
    assert scene("run", "propagation").viscosity == "off"
    wide = scene("run", "propagation", "--dx", "0.32")  # exited 2 while --dx kept h = 0.13
    assert wide.h == pytest.approx(3.25 * 0.32, rel=1e-12)
    assert scene("run", "propagation", "--dx", "0.08", "--h", "0.2").h == 0.2
    for sub in ("run", "sweep", "map", "calibrate"):
        text = " ".join(_subparsers()[sub].format_help().split())
        assert "h/dx" in text, sub
    assert main(["sweep", "propagation", "--end-time", "0.004", "--dx", "0.16,0.32", "--alpha", "0,0.05",
                 "--strategy", "sequential", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["beta"] for r in rows} == {0.5} and [r["h"] / r["dx"] for r in rows] == pytest.approx([3.25] * len(rows))
    assert main(["sweep", "propagation", "--end-time", "0.004", "--alpha", "0.05", "--json"]) == 0
    assert "beta" in capsys.readouterr().out
    # --moving / --fixed are flags in map as in run; the axis is --motion
    p = make_parser()
    assert p.parse_args(["map", "pulse", "--moving"]).m_moving == (True,)
    assert p.parse_args(["map", "pulse", "--fixed"]).m_moving == (False,)
    assert p.parse_args(["map", "pulse", "--motion", "moving,fixed"]).m_moving == (True, False)
    assert p.parse_args(["run", "pulse", "--moving"]).moving is True
    # 2D sensors as X:Y points
    s2 = scene("run", "pulse2d", "--sensors", "1:2,0:-1.5")
    assert s2.sensors == ((1.0, 2.0), (0.0, -1.5))
    assert scene("run", "propagation", "--sensors", "5,10").sensors == (5.0, 10.0)
    with pytest.raises(SystemExit) as e:
        main(["run", "pulse2d", "--sensors", "1:2:3:4"])
    assert e.value.code == 2


def test_cost_exits_3_when_a_setting_went_unstable_and_still_writes_its_files(tmp_path, monkeypatch, capsys):
    """The exit path alone (cost's own ranges keep every variant stable): its measurement replaced by
    two rows, one of them unstable; the files are written, the exit is 3 and names the setting."""
    import sys
    import types

    import jaxsph.cost as cost

    advise = sys.modules["jaxsph.advise"]  # the package (jaxsph.advise the attribute is its function)

    def row(label, factor, rms, stable):
        return dict(preset="propagation", factor=factor, label=label, n_particles=10, n_steps=10, rms=rms,
                    eps_pre=rms / 100, run_s=0.1, compile_s=0.1, stable=stable, pareto=stable, calibration_s=None,
                    gradient_s=None)

    monkeypatch.setattr(cost, "accuracy_cost", lambda *a, **k: [row("study", "study settings", 0.4, True),
                                                               row("liu C=9", "courant, liu", float("nan"), False)])
    monkeypatch.setattr(cost, "fdtd_front", lambda *a, **k: [])
    monkeypatch.setattr(cost, "plot_dispersion", lambda path: open(path, "wb").close())
    monkeypatch.setattr(advise, "advised", lambda *a, **k: types.SimpleNamespace(winner=None))
    out = tmp_path / "c"
    assert main(["cost", "propagation", "--quick", "--repeats", "1", "--quiet", "--out", str(out)]) == 3
    assert "1 of 2 settings went unstable" in capsys.readouterr().err and "liu C=9" in (out / "cost.csv").read_text()
    assert (out / "cost.md").exists()
