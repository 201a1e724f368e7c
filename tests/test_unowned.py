"""Views whose references are not counted (scara_pin.jit.unowned), as the compiled loop uses."""

from __future__ import annotations

import numpy as np
import pytest

numba = pytest.importorskip("numba")

from numba.core import cgutils, types  # noqa: E402
from numba.extending import intrinsic  # noqa: E402

from scara_pin.jit import unowned  # noqa: E402


@intrinsic
def _meminfo_address(typingctx, arr):
    """The address of an array's memory owner (numba's meminfo), 0 for none."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, value=args[0])
        return builder.ptrtoint(ary.meminfo, cgutils.intp_t)

    return types.intp(arr), codegen


@numba.njit
def _owners(a):
    v = unowned(a)
    row = v[1]  # a view of the view: no owner either
    return _meminfo_address(a), _meminfo_address(v), _meminfo_address(row)


@numba.njit
def _write_through(a, b, x):
    v = unowned(a)
    w = unowned(b)
    for i in range(v.shape[0]):
        for j in range(v.shape[1]):
            v[i, j] = x * (i + 1) + j
    w[1:] = v[0, 1:]  # an array assigned onto a view of a view
    return v.sum() + unowned(x)  # a number goes through as it is


def test_in_python_it_is_the_array_itself():
    a = np.arange(3.0)
    assert unowned(a) is a
    assert unowned(2.5) == 2.5


def test_compiled_it_is_a_view_without_an_owner():
    a = np.arange(12.0).reshape(4, 3)
    own, view, row = _owners(a)
    assert own != 0  # a numpy array handed to numba has an owner ...
    assert view == 0 and row == 0  # ... its unowned view and the views of it none


def test_the_view_reads_and_writes_the_arrays_memory():
    a = np.zeros((3, 4))
    b = np.full(4, -1.0)
    total = _write_through(a, b, 10.0)
    expected = np.array([[10.0 * (i + 1) + j for j in range(4)] for i in range(3)])
    np.testing.assert_array_equal(a, expected)
    np.testing.assert_array_equal(b, [-1.0, 11.0, 12.0, 13.0])
    assert total == expected.sum() + 10.0


@pytest.mark.parametrize("make", [
    lambda: np.arange(10.0)[::2],  # strided
    lambda: np.asfortranarray(np.arange(12.0).reshape(3, 4)),
    lambda: np.arange(6, dtype=np.int64),
    lambda: np.array([True, False, True]),
])
def test_any_layout_and_dtype_keeps_its_type_and_values(make):
    a = make()

    @numba.njit
    def copy_out(x, out):
        v = unowned(x)
        flat = out.reshape(-1)
        k = 0
        for idx in np.ndindex(v.shape):
            flat[k] = v[idx]
            k += 1

    out = np.empty(a.shape, dtype=a.dtype)
    copy_out(a, out)
    np.testing.assert_array_equal(out, a)
    assert numba.typeof(a) == copy_out.signatures[0][0]


def test_a_read_only_array_stays_read_only():
    a = np.arange(3.0)
    a.setflags(write=False)

    @numba.njit
    def first(x):
        return unowned(x)[0]

    assert first(a) == 0.0
    assert not numba.typeof(a).mutable
