"""The examples in the docstrings run (as doctests) against the installed package."""

from __future__ import annotations

import doctest
import importlib

import numpy as np
import pytest

import tetray

MODULES = ["tetray", "tetray._mesh", "tetray._camera", "tetray._transfer", "tetray._render", "tetray.adapters", "tetray.examples"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(
        module, extraglobs={"tetray": tetray, "np": np}, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False
    )
    assert result.failed == 0, f"{result.failed} of {result.attempted} doctest examples failed in {name} (see the output above)"
    if name != "tetray.adapters":  # its examples need meshio/pyvista and are marked +SKIP
        assert result.attempted > 0


def test_public_api_is_documented():
    for name in tetray.__all__:
        obj = getattr(tetray, name)
        assert obj.__doc__ and obj.__doc__.strip(), f"tetray.{name} has no docstring"
