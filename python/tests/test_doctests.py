"""The examples in the docstrings run (as doctests) against the installed package."""

from __future__ import annotations

import doctest
import importlib

import numpy as np
import pytest

import tetray

MODULES = ["tetray", "tetray._mesh", "tetray._camera", "tetray._transfer", "tetray._render", "tetray._animate", "tetray.adapters", "tetray.examples"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    if name == "tetray.adapters":  # its examples convert from meshio and PyVista
        pytest.importorskip("meshio", reason="meshio is not installed (pip install meshio)")
        pytest.importorskip("pyvista", reason="pyvista is not installed (pip install pyvista)")
    module = importlib.import_module(name)
    result = doctest.testmod(
        module, extraglobs={"tetray": tetray, "np": np}, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False
    )
    assert result.failed == 0, f"{result.failed} of {result.attempted} doctest examples failed in {name} (see the output above)"
    assert result.attempted > 0


def test_public_api_is_documented():
    for name in tetray.__all__:
        obj = getattr(tetray, name)
        assert obj.__doc__ and obj.__doc__.strip(), f"tetray.{name} has no docstring"
