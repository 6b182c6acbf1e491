"""What the light entry points import: ``import qreason`` and the CLI's parser stay cheap (issue 18).

The heavy libraries (scikit-learn, scipy, matplotlib, CasADi, clingo, gymnasium, numpy) load
when a command runs, not to parse its arguments or print --help; the speed itself is measured
by ``examples/bench_speed.py --startup`` (no timed tests).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("sklearn", "scipy", "matplotlib", "casadi", "clingo", "gymnasium", "numpy", "torch")


def _loaded(code: str) -> list[str]:
    probe = f"import sys\n{code}\nimport json; print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("code", [
    "import qreason",
    "import qreason.cli as c; c.build_parser()",
    "import qreason.cli as c; c.build_parser().format_help()",
    "import qreason.cli as c\nsub = c.build_parser()._subparsers._group_actions[0]\n"
    "for a in sub.choices.values(): a.format_help()",
])
def test_the_package_and_the_parser_import_no_heavy_library(code):
    assert _loaded(code) == []


def test_the_version_is_looked_up_when_asked():
    done = subprocess.run([sys.executable, "-m", "qreason", "--version"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.startswith("qreason ")
    assert _loaded("import qreason; qreason.__version__") == []


def test_the_learner_needs_no_scikit_learn_until_it_induces():
    assert "sklearn" not in _loaded("import qreason.learner")
