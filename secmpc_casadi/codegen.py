"""Generate C code from CasADi functions, compile it, and cache the shared libraries.

A compiled library is cached on disk under :func:`cache_dir`, keyed by the SHA-256
of the generated C source, the compiler command and the CasADi version, so an
unchanged problem is never recompiled, and a changed one can never load a stale
library. The C source is a complete description of the problem (every expression,
sparsity pattern and solver setting), which makes it the safest key.

Set ``SECMPC_CACHE_DIR`` to move the cache (default ``~/.cache/secmpc-casadi``) and
``SECMPC_CC`` to choose the compiler (default ``cc``).

Each compilation is reported on the logger ``secmpc_casadi.codegen`` at level INFO (the
solver's name and source size before, the time after): the command line shows these
lines; in Python, ``logging.basicConfig(level=logging.INFO)`` does.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np

from secmpc_casadi.exceptions import CodegenError

#: Memory slots of a generated function in one loaded library: each solver instance
#: checks out its own (so instances can run in parallel threads); once they are all
#: taken, a private copy of the library is loaded for the next instance.
MAX_NUM_THREADS = 8
COMPILE_FLAGS = ("-O2", "-shared", "-fPIC", f"-DCASADI_MAX_NUM_THREADS={MAX_NUM_THREADS}")
#: reports every compilation (INFO): a cold start compiles for tens of seconds.
logger = logging.getLogger(__name__)


def cache_dir() -> Path:
    """Folder of compiled solvers (created on first use)."""
    root = os.environ.get("SECMPC_CACHE_DIR") or Path.home() / ".cache" / "secmpc-casadi"
    path = Path(root)
    path.mkdir(parents=True, exist_ok=True)
    return path


def compiler() -> str:
    """The C compiler command, from ``SECMPC_CC`` or ``cc``; raises if missing."""
    command = os.environ.get("SECMPC_CC", "cc")
    if shutil.which(command) is None:
        raise CodegenError(
            f"C compiler {command!r} not found; install gcc or set SECMPC_CC, or choose "
            "the in-process backend SolverBackend.SQP"
        )
    return command


def generate_source(function: ca.Function) -> str:
    """C source of ``function`` (and everything it calls), as one string (nothing is
    written to disk, and the working directory is left alone)."""
    generator = ca.CodeGenerator(function.name(), {"with_header": False})
    generator.add(function)
    return generator.dump()


def compile_source(source: str, name: str) -> Path:
    """Compile C source into a cached shared library and return its path.

    The write is atomic (compile to a temporary file, then rename), so concurrent
    processes building the same solver never load a half-written library.
    """
    command = compiler()
    digest = hashlib.sha256(
        "\n".join([source, command, *COMPILE_FLAGS, ca.__version__]).encode()
    ).hexdigest()[:20]
    library = cache_dir() / f"{name}_{digest}.so"
    if library.exists():
        return library
    logger.info("compiling %s (%d kB of C) ...", name, len(source) // 1024)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(dir=cache_dir()) as folder:
        source_path = Path(folder) / f"{name}.c"
        source_path.write_text(source)
        output = Path(folder) / library.name
        result = subprocess.run(
            [command, *COMPILE_FLAGS, str(source_path), "-o", str(output), "-lm"],
            capture_output=True,
            text=True,
        )
        if result.returncode != 0:
            raise CodegenError(f"compiling {name} failed:\n{result.stderr[-2000:]}")
        os.replace(output, library)
    logger.info(
        "compiled %s in %.1f s (cached in %s)", name, time.perf_counter() - start, library.parent
    )
    return library


class CompiledFunction:
    """A generated CasADi function called through ctypes with preallocated buffers.

    Calling a generated library through ``casadi.external`` costs about 0.1 ms of
    Python-side conversion per call, as much as a warm timing solve itself. This
    class checks out its own working memory slot in the library and writes inputs into
    persistent numpy buffers, so a call costs a few microseconds of overhead. When every
    slot of the library is taken (:data:`MAX_NUM_THREADS` instances), the instance loads
    a private copy of the library, so the number of instances is unlimited.

    Args:
        library: path of the shared library.
        function: the CasADi function it was generated from (for names and shapes).
    """

    def __init__(self, library: Path, function: ca.Function):
        self.name = function.name()
        self.library_path = Path(library)
        self._private_copy: Path | None = None
        self._lib = ctypes.CDLL(str(library))
        self._memory = self._checkout()
        if self._memory < 0:  # every slot taken: a private copy has slots of its own
            self._private_copy = _private_copy(self.library_path)
            self._lib = ctypes.CDLL(str(self._private_copy))
            self._memory = self._checkout()
            if self._memory < 0:
                raise CodegenError(f"no free memory slot in {self._private_copy}")
        entry = getattr(self._lib, self.name)
        entry.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        entry.restype = ctypes.c_int
        self._entry = entry
        sizes = [ctypes.c_longlong() for _ in range(4)]
        work = getattr(self._lib, f"{self.name}_work")
        work.argtypes = [ctypes.c_void_p] * 4
        if work(*(ctypes.addressof(s) for s in sizes)) != 0:
            raise CodegenError(f"{self.name}_work failed in {library}")
        n_arg, n_res, n_iw, n_w = (s.value for s in sizes)
        self._release = getattr(self._lib, f"{self.name}_release")
        self._iw = np.zeros(max(n_iw, 1), dtype=np.int64)
        self._w = np.zeros(max(n_w, 1), dtype=np.float64)
        self.input_names = function.name_in()
        self.output_names = function.name_out()
        self.inputs = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self.outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        pointer_array = ctypes.c_void_p * max(n_arg, len(self.inputs))
        self._arg = pointer_array(*(a.ctypes.data if a.size else None for a in self.inputs))
        result_array = ctypes.c_void_p * max(n_res, len(self.outputs))
        self._res = result_array(*(r.ctypes.data if r.size else None for r in self.outputs))
        self._arg_address = ctypes.addressof(self._arg)
        self._res_address = ctypes.addressof(self._res)

    def _checkout(self) -> int:
        # The reference taken here is never given back: when the generated code's count
        # drops to zero it resets its slot counter but not its stack of released slots,
        # and a later instance would then share a slot with another one.
        getattr(self._lib, f"{self.name}_incref")()
        return getattr(self._lib, f"{self.name}_checkout")()

    @property
    def memory(self) -> int:
        """The memory slot this instance checked out."""
        return self._memory

    def __call__(self) -> int:
        """Evaluate on the current :attr:`inputs`, writing :attr:`outputs`; returns the C status."""
        return self._entry(
            self._arg_address,
            self._res_address,
            self._iw.ctypes.data,
            self._w.ctypes.data,
            self._memory,
        )

    def symbol(self, suffix: str) -> Callable:
        """Another exported symbol of the library, ``<name>_<suffix>``."""
        return getattr(self._lib, f"{self.name}_{suffix}")

    def __del__(self) -> None:
        try:
            self._release(self._memory)  # the slot is free for the next instance
        except Exception:  # interpreter shutdown: the library may be gone already
            pass
        if self._private_copy is not None:
            self._private_copy.unlink(missing_ok=True)


def _private_copy(library: Path) -> Path:
    """A copy of ``library`` under a name of its own, which ``dlopen`` loads anew."""
    handle, name = tempfile.mkstemp(prefix=library.stem + "_", suffix=".so", dir=library.parent)
    os.close(handle)
    shutil.copyfile(library, name)
    return Path(name)
