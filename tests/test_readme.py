"""The README's Python API block runs as written (on a shortened scene)."""
import re
from pathlib import Path


def test_readme_python_block_runs():
    text = (Path(__file__).parent.parent / "README.md").read_text()
    block = re.search(r"## Python API\n\n```python\n(.*?)```", text, re.S).group(1)
    assert "js.propagation(alpha=0.05, beta=0.5)" in block
    code = block.replace("js.propagation(alpha=0.05, beta=0.5)", "js.propagation(alpha=0.05, beta=0.5, end_time=0.01)")
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    assert ns["eps"] > 0 and ns["grad"].shape == (2,) and float(ns["res3"].final.p[0]) == float(ns["res"].final.p[0])
