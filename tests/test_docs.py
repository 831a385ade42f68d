"""Every Python and shell example in README.md and docs/*.md runs, as written
or shortened where the page says so in a comment before the block::

    <!-- shortened in tests: "end_time=0.25" -> "end_time=0.02"; "--iterations 30" -> "--iterations 2" -->

Python blocks of one page run in order in one namespace (an example may build
on the one before).  Shell blocks run each command that is jaxsph's own
(``jaxsph ...`` in process through the CLI's ``main``; ``python scripts/...``
as a subprocess, marked slow); the set-up commands around them (venv, pip)
are what CI itself runs.  Each command must exit 0.
"""
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import without_suite_flag

ROOT = Path(__file__).parent.parent
PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))
BLOCK = re.compile(r"(?:<!-- shortened in tests: (?P<subs>.*?) -->\s*\n)?```(?P<lang>python|bash)\n(?P<body>.*?)```", re.S)


def _blocks(page):
    out = []
    for m in BLOCK.finditer(page.read_text()):
        body = m.group("body")
        for a, b in re.findall(r'"(.*?)" -> "(.*?)"', m.group("subs") or ""):
            assert a in body, f"{page.name}: shortening {a!r} does not occur in its block"
            body = body.replace(a, b)
        out.append((m.group("lang"), body))
    return out


def _commands(body):
    for line in body.replace("\\\n", " ").splitlines():
        line = line.split(" #", 1)[0].strip()
        for part in line.split("&&"):
            part = part.strip()
            if part.startswith(".venv/bin/"):
                part = part[len(".venv/bin/"):]
            if part.startswith("jaxsph ") or part.startswith("python scripts/"):
                yield part


# a Python block that tabulates the cost, reruns the study, advises, calibrates (from several starts
# too) or maps the viscosity runs with the slow tests, as those commands' shell examples do (each has
# its own tests: test_lanes.py, test_viscosity_map.py); the page's other blocks run in the default
# suite without it, and the whole page, in order, with the slow tests (the default suite measured
# 9:33 in CI with calibration.md's lanes and map blocks in it, 45-51 s of one worker)
HEAVY = ("accuracy_cost(", "run_study(", "advise(", "calibrate(", "calibrate_starts(", "viscosity_map(")


def _heavy(body):
    return any(h in body for h in HEAVY)


def _cases(kind):
    for page in PAGES:
        blocks = _blocks(page)
        if kind == "python" and any(lang == "python" for lang, _ in blocks):
            heavy = any(lang == "python" and _heavy(body) for lang, body in blocks)
            yield pytest.param(page, False, id=page.name)
            if heavy:
                yield pytest.param(page, True, id=f"{page.name}:whole", marks=[pytest.mark.slow])
        if kind != "python":
            for k, (lang, body) in enumerate(blocks):
                if lang != "bash":
                    continue
                for cmd in _commands(body):
                    if (kind == "script") == cmd.startswith("python scripts/"):
                        # scripts, and the study, cost and advise commands (each has its own test in
                        # the default suite: test_study.py, test_cost.py, test_advise.py), run with the slow tests
                        # (and calibrate and map: test_calibrate.py, test_viscosity_map.py, test_cli_gas.py)
                        slow = kind == "script" or cmd.startswith(("jaxsph study", "jaxsph cost", "jaxsph advise",
                                                                   "jaxsph calibrate", "jaxsph map"))
                        marks = [pytest.mark.slow] if slow else []
                        yield pytest.param(cmd, id=f"{page.name}:{cmd[:60]}", marks=marks)


def test_every_page_has_its_examples_found():
    assert any(True for _ in _cases("python")) and any(True for _ in _cases("cli"))


@pytest.mark.parametrize("page,whole", list(_cases("python")))
def test_python_examples_run(page, whole, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ns: dict = {"__name__": "__docs__"}
    for lang, body in _blocks(page):
        if lang == "python" and (whole or not _heavy(body)):
            exec(compile(body, str(page), "exec"), ns)


@pytest.mark.parametrize("cmd", list(_cases("cli")))
def test_cli_examples_run(cmd, tmp_path, monkeypatch):
    from jaxsph.cli import main

    monkeypatch.chdir(tmp_path)
    argv = shlex.split(cmd)[1:]
    if "--target" in argv:  # an example that fits a saved run: make that run first
        t = argv[argv.index("--target") + 1]
        assert main(["run", argv[1], "--end-time", "0.004", "--save", t, "--quiet"]) == 0
    assert main(argv) == 0, cmd


# scripts that check a model fitted to XLA's default pipeline run with it, not with the suite's
# loop emitters (conftest.SUITE_XLA_FLAG): those take 45% less memory for a 2D pulse, so the
# memory estimate's check would measure another program than a user's
DEFAULT_PIPELINE = ("scripts/memory.py",)


@pytest.mark.parametrize("cmd", list(_cases("script")))
def test_script_examples_run(cmd, tmp_path):
    argv = [str(ROOT / a) if (ROOT / a).exists() and not a.startswith("-") else a for a in shlex.split(cmd)]
    env = dict(os.environ, MPLBACKEND="Agg")
    if any(a.endswith(DEFAULT_PIPELINE) for a in argv):
        env["XLA_FLAGS"] = without_suite_flag(env.get("XLA_FLAGS", ""))
    out = subprocess.run([sys.executable] + argv[1:], cwd=tmp_path, capture_output=True, text=True, env=env,
                         timeout=1800)
    assert out.returncode == 0, out.stderr[-3000:]
