"""C code generation for compiled functions, cached on disk by content hash.

The generated library holds CasADi's code for the function plus a small driver:
``kv_eval`` / ``kv_eval_batch`` (called through ctypes, with caller-provided work memory)
and, where the Python headers are available, a CPython entry point ``call(x, shape)``
that reads the argument vector straight from a float64 buffer and returns a new numpy
array — a call from Python then costs about as much as a call into Pinocchio.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.machinery
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["build_library", "cache_dir", "load_library"]

FLAGS = ["-O2", "-shared", "-fPIC"]


def cache_dir() -> Path:
    """Where compiled libraries are cached: ``$KINEVERSE_CACHE_DIR`` or ``~/.cache/kineverse``."""
    root = os.environ.get("KINEVERSE_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "kineverse"
    )
    return Path(root) / "codegen"


_DRIVER = """
/* kineverse driver: single and batched evaluation with caller-provided work memory */
int kv_eval(const casadi_real* x, casadi_real* y, casadi_real* w) {
  const casadi_real* arg[%(sz_arg)d]; casadi_real* res[%(sz_res)d];
  casadi_int iw[%(sz_iw)d + 1];
  arg[0] = x; res[0] = y;
  return %(fname)s(arg, res, iw, w, 0);
}
int kv_eval_batch(const casadi_real* x, casadi_real* y, long n, casadi_real* w) {
  const casadi_real* arg[%(sz_arg)d]; casadi_real* res[%(sz_res)d];
  casadi_int iw[%(sz_iw)d + 1];
  long i; int flag = 0;
  for (i = 0; i < n; ++i) {
    arg[0] = x + i * %(n_in)d; res[0] = y + i * %(n_out)d;
    flag |= %(fname)s(arg, res, iw, w, 0);
  }
  return flag;
}
"""

_PYTHON = """
#ifdef KV_PYTHON
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <string.h>
static PyObject* kv_empty = NULL;     /* numpy.empty */
static casadi_real kv_w[%(sz_w)d + 1];  /* work memory; calls hold the GIL */

static int kv_is_doubles(Py_buffer* b, Py_ssize_t n) {
  return b->len == n * (Py_ssize_t)sizeof(double) && b->itemsize == sizeof(double)
      && b->format != NULL && strcmp(b->format, "d") == 0;
}

static PyObject* kv_call(PyObject* self, PyObject* const* args, Py_ssize_t nargs) {
  Py_buffer in, res;
  PyObject* out;
  if (nargs != 2 || kv_empty == NULL) {
    PyErr_SetString(PyExc_TypeError, "call(x, shape) after setup(numpy.empty)");
    return NULL;
  }
  if (PyObject_GetBuffer(args[0], &in, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return NULL;
  if (!kv_is_doubles(&in, %(n_in)d)) {
    PyBuffer_Release(&in);
    PyErr_SetString(PyExc_TypeError, "expected %(n_in)d contiguous float64 values");
    return NULL;
  }
  out = PyObject_CallOneArg(kv_empty, args[1]);
  if (out == NULL) { PyBuffer_Release(&in); return NULL; }
  if (PyObject_GetBuffer(out, &res, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE | PyBUF_FORMAT) < 0) {
    PyBuffer_Release(&in); Py_DECREF(out); return NULL;
  }
  if (!kv_is_doubles(&res, %(n_out)d)) {
    PyBuffer_Release(&in); PyBuffer_Release(&res); Py_DECREF(out);
    PyErr_SetString(PyExc_TypeError, "shape does not hold %(n_out)d values");
    return NULL;
  }
  kv_eval((const casadi_real*)in.buf, (casadi_real*)res.buf, kv_w);
  PyBuffer_Release(&in);
  PyBuffer_Release(&res);
  return out;
}

static PyObject* kv_setup(PyObject* self, PyObject* empty) {
  Py_XDECREF(kv_empty);
  Py_INCREF(empty);
  kv_empty = empty;
  Py_RETURN_NONE;
}

static PyMethodDef kv_methods[] = {
  {"call", (PyCFunction)(void(*)(void))kv_call, METH_FASTCALL, "call(x, shape) -> ndarray"},
  {"setup", kv_setup, METH_O, "setup(numpy.empty)"},
  {NULL, NULL, 0, NULL}
};
static struct PyModuleDef kv_module = {PyModuleDef_HEAD_INIT, "%(module)s", NULL, -1,
                                       kv_methods};
PyMODINIT_FUNC PyInit_%(module)s(void) { return PyModule_Create(&kv_module); }
#endif
"""


def _python_include() -> str | None:
    include = sysconfig.get_paths().get("include")
    return include if include and os.path.isfile(os.path.join(include, "Python.h")) else None


def build_library(function: ca.Function) -> Path | None:
    """Generate C for ``function``, compile it (cached by source hash) and return the .so.

    Returns None (after a RuntimeWarning) when no compiler works.
    """
    compiler = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        warnings.warn(
            "no C compiler found (set CC); using the interpreted backend",
            RuntimeWarning,
            stacklevel=3,
        )
        return None
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator("kv_gen.c", {"with_header": False, "prefix": "kvgen_"})
        gen.add(function)
        gen.generate(tmp + os.sep)
        source = Path(tmp, "kv_gen.c").read_text()
    sizes = {
        "fname": function.name(),
        "sz_arg": max(1, function.sz_arg()),
        "sz_res": max(1, function.sz_res()),
        "sz_iw": function.sz_iw(),
        "sz_w": function.sz_w(),
        "n_in": function.nnz_in(0),
        "n_out": function.nnz_out(0),
    }
    source += _DRIVER % sizes
    include = _python_include()
    key = "\n".join(
        [source, *FLAGS, ca.CasadiMeta.version(), sys.implementation.cache_tag, str(include)]
    )
    digest = hashlib.sha256(key.encode()).hexdigest()[:32]
    module = f"kv_{digest}"
    source += _PYTHON % {**sizes, "module": module}
    target_dir = cache_dir()
    target = target_dir / f"{module}.so"
    if target.exists():
        return target
    attempts = [["-DKV_PYTHON", f"-I{include}"]] if include else []
    attempts.append([])  # without the Python entry point: ctypes only
    errors = []
    target_dir.mkdir(parents=True, exist_ok=True)
    for extra in attempts:
        try:
            with tempfile.TemporaryDirectory(dir=target_dir) as tmp:
                src = Path(tmp, "f.c")
                src.write_text(source)
                lib = Path(tmp, "f.so")
                subprocess.run(
                    [compiler, *FLAGS, *extra, "-o", str(lib), str(src), "-lm"],
                    check=True,
                    capture_output=True,
                    text=True,
                )
                os.replace(lib, target)  # atomic: concurrent builders never see a partial file
            return target
        except (OSError, subprocess.CalledProcessError) as exc:
            errors.append(getattr(exc, "stderr", "") or str(exc))
    warnings.warn(
        f"C compilation failed, using the interpreted backend: {errors[-1][:500]}",
        RuntimeWarning,
        stacklevel=3,
    )
    return None


_modules: dict[Path, ModuleType | None] = {}


def load_library(path: Path) -> tuple[ctypes.CDLL, Callable[..., Any] | None]:
    """The library for ctypes, and its Python ``call(x, shape)`` entry point if it has one."""
    lib = ctypes.CDLL(str(path))
    vp = ctypes.c_void_p
    lib.kv_eval.argtypes = [vp, vp, vp]
    lib.kv_eval_batch.argtypes = [vp, vp, ctypes.c_long, vp]
    lib.kv_eval.restype = lib.kv_eval_batch.restype = ctypes.c_int
    if path not in _modules:
        _modules[path] = None
        if hasattr(lib, "PyInit_" + path.stem):
            loader = importlib.machinery.ExtensionFileLoader(path.stem, str(path))
            spec = importlib.util.spec_from_file_location(path.stem, path, loader=loader)
            if spec is not None:
                module = importlib.util.module_from_spec(spec)
                loader.exec_module(module)
                module.setup(np.empty)
                _modules[path] = module
    entry = _modules[path]
    return lib, (entry.call if entry is not None else None)
