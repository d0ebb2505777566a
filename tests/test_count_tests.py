"""tests/count_tests.py: an exact reference needs a named reference in the test's code (or a
``Kind:`` line), never a docstring alone."""

import ast
import importlib.util
import os

HERE = os.path.dirname(os.path.abspath(__file__))


def _kinds(source):
    spec = importlib.util.spec_from_file_location("count_tests", os.path.join(HERE,
                                                                            "count_tests.py"))
    ct = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ct)
    tree = ast.parse(source)
    return {n.name: ct.classify("test_x.py", n, source) for n in tree.body
            if isinstance(n, ast.FunctionDef)}


SOURCE = '''
import mpmath as mp
import numpy as np
from superstat.theory import scaling_pdf


def exact_mean(x):
    return x


def test_says_exactly():
    """Equals the exact closed form, exactly (scipy reference)."""
    np.testing.assert_allclose(np.ones(3).sum(), 3.0)


def test_against_mpmath():
    np.testing.assert_allclose(float(mp.log(2)), np.log(2.0))


def test_against_the_theory():
    assert abs(scaling_pdf(0.0) - 2 / np.pi) < 1e-12


def test_against_own_reference():
    np.testing.assert_allclose(exact_mean(1.0), 1.0)


def test_tagged():
    """The value of Eq. (2) at 0.

    Kind: exact reference
    """
    assert 1 + 1 == 2


def test_name_says_exact_reference():
    assert len([1, 2]) == 2
'''


def test_a_docstring_alone_is_no_exact_reference():
    """The kinds of the tests of SOURCE: a docstring or a test name that says "exact" or
    "reference" counts as ``other``; a comparison that calls mpmath, a closed form of
    superstat.theory or the file's own reference function, or a ``Kind:`` line, counts
    as an exact reference. Exact: a fixed classification."""
    assert _kinds(SOURCE) == {
        "exact_mean": "other",
        "test_says_exactly": "other",
        "test_against_mpmath": "exact reference",
        "test_against_the_theory": "exact reference",
        "test_against_own_reference": "exact reference",
        "test_tagged": "exact reference",
        "test_name_says_exact_reference": "other",
    }
