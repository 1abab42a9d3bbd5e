"""Runs drawn plants through a campaign library: numpy and ctypes only, so that a Dask worker needs
neither CasADi nor a build, only the library's bytes and the rows.

    out = run_rows(lib_path, rows, steps, tail_from)           # (count, RESULT_WIDTH)
    out = run_batch(lib_bytes, rows, steps, tail_from)         # on a worker: the library as bytes
    res, tr = trace_row(lib_path, row, steps, tail_from)       # one run and its (steps, 4) trajectory

A library is loaded once per process (keyed by its path or by its bytes' hash). The C is
reentrant, and ctypes releases the GIL during the call, so threads run rows in parallel.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import tempfile
import threading

import numpy as np

_loaded: dict[str, ctypes.CDLL] = {}
_lock = threading.Lock()
_DP = ctypes.POINTER(ctypes.c_double)


def _load(path: str) -> ctypes.CDLL:
    with _lock:
        lib = _loaded.get(path)
        if lib is None:
            lib = ctypes.CDLL(path)
            lib.cfgen_campaign_run.argtypes = [_DP, ctypes.c_long, ctypes.c_long, ctypes.c_long, _DP]
            lib.cfgen_campaign_run.restype = ctypes.c_int
            lib.cfgen_campaign_trace.argtypes = [_DP, ctypes.c_long, ctypes.c_long, _DP, _DP]
            lib.cfgen_campaign_trace.restype = ctypes.c_int
            lib.cfgen_campaign_widths.argtypes = [ctypes.POINTER(ctypes.c_long)] * 2
            _loaded[path] = lib
        return lib


def widths(lib: ctypes.CDLL) -> tuple[int, int]:
    row, result = ctypes.c_long(), ctypes.c_long()
    lib.cfgen_campaign_widths(ctypes.byref(row), ctypes.byref(result))
    return row.value, result.value


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_DP)


def run_rows(path: str, rows: np.ndarray, steps: int, tail_from: int) -> np.ndarray:
    lib = _load(str(path))
    rw, res_w = widths(lib)
    rows = np.ascontiguousarray(rows, dtype=np.float64).reshape(-1, rw)
    out = np.zeros((rows.shape[0], res_w))
    if lib.cfgen_campaign_run(_ptr(rows), rows.shape[0], int(steps), int(tail_from), _ptr(out)) != 0:
        raise ValueError("a row's delay is outside 0..MAX_DELAY")
    return out


def run_batch(lib_bytes: bytes, rows: np.ndarray, steps: int, tail_from: int) -> np.ndarray:
    """run_rows on a machine that has only the library's bytes (written once per process)."""
    digest = hashlib.sha256(lib_bytes).hexdigest()[:20]
    path = os.path.join(tempfile.gettempdir(), f"cfgen-campaign-{os.getuid()}-{digest}.so")
    with _lock:
        if not os.path.exists(path):
            tmp = f"{path}.{os.getpid()}.{threading.get_ident()}.tmp"
            with open(tmp, "wb") as fh:
                fh.write(lib_bytes)
            os.replace(tmp, path)
    return run_rows(path, rows, steps, tail_from)


def trace_row(path: str, row: np.ndarray, steps: int, tail_from: int) -> tuple[np.ndarray, np.ndarray]:
    lib = _load(str(path))
    _, res_w = widths(lib)
    row = np.ascontiguousarray(row, dtype=np.float64)
    out, tr = np.zeros(res_w), np.zeros((int(steps), 4))
    if lib.cfgen_campaign_trace(_ptr(row), int(steps), int(tail_from), _ptr(out), _ptr(tr)) != 0:
        raise ValueError("the row's delay is outside 0..MAX_DELAY")
    return out, tr[: int(out[6])]
