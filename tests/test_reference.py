"""Numbers do not move: every preset variant's eps_pre, RMS and field checksums
and the forward- and reverse-mode gradients equal those of the commit before
the solver's redesign (stored in tests/data) to 1e-10 relative."""
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent
sys.path.insert(0, str(ROOT / "scripts"))
from reference_numbers import compare, measure  # noqa: E402


# The short presets' check is docs/verification.md's example
# (`python scripts/reference_numbers.py --check tests/data/reference_short.json`),
# which tests/test_docs.py runs with the slow tests: the same comparison, once.


@pytest.mark.slow
def test_full_presets_equal_the_reference():
    ref = json.loads((ROOT / "tests/data/reference_full.json").read_text())
    bad = compare(measure(full=True), ref)
    assert not bad, "\n".join(bad)
