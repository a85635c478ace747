"""The examples in the first-party modules' docstrings run and give what they show."""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"


def modules_with_examples() -> list[str]:
    """Dotted names of the first-party modules (src/<package>/<package>/...) whose text has a
    ``>>>`` example."""
    out = []
    for pkg_dir in sorted(SRC.iterdir()):
        inner = pkg_dir / pkg_dir.name
        if not inner.is_dir():
            continue
        for f in sorted(inner.rglob("*.py")):
            if ">>> " in f.read_text(encoding="utf-8"):
                rel = f.relative_to(pkg_dir).with_suffix("")
                out.append(".".join(rel.parts).removesuffix(".__init__"))
    return out


MODULES = modules_with_examples()


def test_some_modules_have_examples():
    assert "ftc_common.senders" in MODULES and "ftc_common.lockstep" in MODULES


@pytest.mark.parametrize("name", MODULES)
def test_the_examples_of_a_module_hold(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0, f"{name}: no example ran"
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"
