"""NumericFunction: the same values as calling the CasADi function, in every thread."""

import threading

import casadi as ca
import numpy as np
import pytest

from secmpc_casadi.exceptions import InvalidInputError
from secmpc_casadi.nlp import GeneratedFunction, deferred_builds, register_build
from secmpc_casadi.numeric import NumericFunction


def _function() -> ca.Function:
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 2)
    return ca.Function("f", [x, p], [ca.vertcat(ca.sin(x) * p[0], p[1] * ca.dot(x, x)), x[0]])


def test_values_equal_the_casadi_call():
    function, rng = _function(), np.random.default_rng(0)
    numeric = NumericFunction(function)
    for _ in range(5):
        x, p = rng.normal(size=3), rng.normal(size=2)
        rows, first = numeric(x, p)
        expected = function(x, p)
        np.testing.assert_array_equal(rows, np.asarray(expected[0]).ravel())
        np.testing.assert_array_equal(first, np.asarray(expected[1]).ravel())


def test_outputs_are_copies():
    numeric = NumericFunction(_function())
    first = numeric(np.ones(3), np.ones(2))[0]
    kept = first.copy()
    numeric(np.zeros(3), np.zeros(2))
    np.testing.assert_array_equal(first, kept)


def test_bad_arguments_are_named():
    numeric = NumericFunction(_function())
    with pytest.raises(InvalidInputError, match="argument 1 \\(i1\\) needs 2 values"):
        numeric(np.ones(3), np.ones(4))
    with pytest.raises(InvalidInputError, match="takes 2 arguments"):
        numeric(np.ones(3))


def test_a_sparse_output_is_refused():
    x = ca.SX.sym("x", 2)
    sparse = ca.Function("g", [x], [ca.diag(x)])
    with pytest.raises(InvalidInputError, match="output 0 is sparse"):
        NumericFunction(sparse)


def test_threads_get_buffers_of_their_own():
    function = _function()
    numeric = NumericFunction(function)
    rng = np.random.default_rng(1)
    inputs = [(rng.normal(size=3), rng.normal(size=2)) for _ in range(4)]
    wrong = []

    def work(x, p):
        expected = np.asarray(function(x, p)[0]).ravel()
        for _ in range(300):
            if not np.array_equal(numeric(x, p)[0], expected):
                wrong.append((x, p))

    threads = [threading.Thread(target=work, args=pair) for pair in inputs]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not wrong


def test_the_compiled_library_gives_the_same_values_in_every_thread():
    function, rng = _function(), np.random.default_rng(2)
    numeric = NumericFunction(function)
    with deferred_builds() as pending:  # joins the solvers' builds, not built yet
        library = GeneratedFunction(function, numeric.use_library)
        register_build(library)
    assert pending == [library] and not library.built and not numeric.compiled
    library.build()
    assert library.built and numeric.compiled
    inputs = [(rng.normal(size=3), rng.normal(size=2)) for _ in range(4)]
    expected = [NumericFunction(function)(x, p) for x, p in inputs]
    results = {}

    def work(index):
        results[index] = numeric(*inputs[index])

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(inputs))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for index, values in enumerate(expected):
        for got, want in zip(results[index], values, strict=True):
            np.testing.assert_array_equal(got, want)
