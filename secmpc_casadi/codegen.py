"""Generate C code from CasADi functions, compile it, and cache the shared libraries.

A compiled library is cached on disk (:mod:`secmpc_casadi.cache`, which loads only what
it built), keyed by the SHA-256 of the generated C source, the compiler command, its
``--version`` output, the compile flags and the CasADi version, so an unchanged problem
is never recompiled, and a changed one (or a new compiler) can never load a stale
library. The C source is a complete description of the problem (every expression,
sparsity pattern and solver setting), which makes it the safest key.

:func:`compile_sources` compiles many sources in parallel processes (the compiler is an
external process, so one thread per running compiler is enough) and reports each
solver, cached or compiled, on the ``secmpc_casadi.codegen`` logger at ``INFO`` (quiet
unless the application shows it; the ``secmpc`` command does, on stderr).

Compile flags: ``-shared -fPIC``, an optimization level, ``-O2`` unless
``NlpSolverOptions.optimization`` chooses another, and the CPU target, ``-march=native``
unless ``SECMPC_CPU_TARGET=generic``; all of them are part of the cache key.
``-O1`` compiles the pushing task's solvers in about 30 % less compiler CPU time, but
its waypoints and short-path solvers then solve 4–25 % slower (``docs/solvers.md``), so
``-O2`` stays the default. ``-march=native`` lets the compiler use the instructions of
the CPU it runs on (FMA, AVX2): pushing's waypoints solve about a quarter faster per
iteration, the short path about 5 % (its QPs run in the prebuilt DAQP). Such a library
runs only on CPUs with the same instructions, so the cache key of a native build also
holds the CPU's identity (its model and feature flags), and a cache directory shared by
different machines never hands one of them another's library. The C export
(:mod:`secmpc_casadi.export`) builds for the generic target: it is meant to be carried
to another machine.

Set ``SECMPC_CACHE_DIR`` to move the cache (default ``~/.cache/secmpc-casadi``),
``SECMPC_CC`` to choose the compiler (default ``cc``), ``SECMPC_CPU_TARGET`` to
``generic`` for libraries that run on any CPU of the architecture (default ``native``)
and ``SECMPC_COMPILE_JOBS`` to bound the parallel compilers (default: the CPUs this
process may use).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import ctypes
import functools
import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

import secmpc_casadi.cache as cache
from secmpc_casadi.cache import cache_dir
from secmpc_casadi.exceptions import CodegenError, UntrustedLibraryError
from secmpc_casadi.options import OptimizationLevel

logger = logging.getLogger(__name__)

#: Memory slots of a generated function in one loaded library: each solver instance
#: checks out its own (so instances can run in parallel threads); once they are all
#: taken, a private copy of the library is loaded for the next instance.
MAX_NUM_THREADS = 8
#: Flags of every library besides the optimization level.
BASE_FLAGS = ("-shared", "-fPIC", f"-DCASADI_MAX_NUM_THREADS={MAX_NUM_THREADS}")
#: The optimization level of a solver whose options choose none.
DEFAULT_OPTIMIZATION = OptimizationLevel.O2


def compiler() -> str:
    """The C compiler command, from ``SECMPC_CC`` or ``cc``; raises if missing."""
    command = os.environ.get("SECMPC_CC", "cc")
    if shutil.which(command) is None:
        raise CodegenError(
            f"C compiler {command!r} not found; install gcc or set SECMPC_CC, or choose "
            "the in-process backend SolverBackend.SQP"
        )
    return command


@functools.cache
def compiler_version(command: str) -> str:
    """``command --version`` (stdout and stderr), run once per process and command."""
    try:
        result = subprocess.run([command, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as error:
        raise CodegenError(f"`{command} --version` failed: {error}") from None
    return f"{result.returncode}\n{result.stdout}\n{result.stderr}"


#: ``SECMPC_CPU_TARGET`` values and their compiler flags.
CPU_TARGETS = {"native": ("-march=native",), "generic": ()}


def cpu_target() -> str:
    """The CPU target of compiled libraries, from ``SECMPC_CPU_TARGET`` (default
    ``native``); raises naming the bad value."""
    target = os.environ.get("SECMPC_CPU_TARGET", "native").strip().lower() or "native"
    if target not in CPU_TARGETS:
        raise CodegenError(
            f"SECMPC_CPU_TARGET must be one of {', '.join(CPU_TARGETS)}, got {target!r}"
        )
    return target


@functools.cache
def cpu_identity() -> str:
    """What a native build depends on: the CPU's model and instruction-set flags (from
    ``/proc/cpuinfo`` on Linux, else :func:`platform.processor`)."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        lines = []
    wanted = ("model name", "flags", "Features", "CPU implementer", "CPU part")
    fields = {}
    for line in lines:
        key, _, value = line.partition(":")
        key = key.strip()
        if key in wanted and key not in fields:
            fields[key] = (
                " ".join(sorted(value.split())) if key in ("flags", "Features") else value.strip()
            )
    if not fields:
        return f"{platform.machine()} {platform.processor()}"
    return "; ".join(f"{key}: {fields[key]}" for key in wanted if key in fields)


def compile_flags(level: OptimizationLevel) -> tuple[str, ...]:
    """The compiler flags of a library at ``level``, for the CPU target of
    :func:`cpu_target`."""
    return (OptimizationLevel(level).value, *BASE_FLAGS, *CPU_TARGETS[cpu_target()])


def generate_source(function: ca.Function) -> str:
    """C source of ``function`` (and everything it calls), as one string (nothing is
    written to disk, and the working directory is left alone)."""
    generator = ca.CodeGenerator(function.name(), {"with_header": False})
    generator.add(function)
    return generator.dump()


def casadi_library_flags(library: str) -> tuple[str, ...]:
    """Compiler flags that let generated code use a solver library shipped with the
    CasADi wheel (e.g. ``"daqp"``): its headers, and its static archive linked into the
    shared library, so the result depends on nothing at run time."""
    root = Path(ca.__file__).parent
    archive = root / f"lib{library}stat.a"
    if not archive.exists():
        raise CodegenError(
            f"the CasADi wheel has no static {library} library ({archive}); choose "
            "QpSolver.QRQP or the in-process backend SolverBackend.SQP"
        )
    return (f"-I{root / 'include'}", str(archive))


@dataclass(frozen=True)
class LibrarySource:
    """One library to build: C ``source`` under ``name`` (the cache file prefix) at
    optimization ``level``, with ``link_flags`` after the source (include paths and
    static archives, see :func:`casadi_library_flags`)."""

    name: str
    source: str
    level: OptimizationLevel = DEFAULT_OPTIMIZATION
    link_flags: tuple[str, ...] = ()

    @property
    def flags(self) -> tuple[str, ...]:
        """The compile flags (without the compiler, the file names and the link flags)."""
        return compile_flags(self.level)

    @property
    def native(self) -> bool:
        """Whether the flags build for this machine's CPU (:data:`CPU_TARGETS`)."""
        return set(CPU_TARGETS["native"]) <= set(self.flags)

    def library(self) -> Path:
        """The cached library's path, named by the hash of everything that builds it."""
        command = compiler()
        key = "\n".join(
            [
                self.source,
                command,
                compiler_version(command),
                *self.flags,
                *self.link_flags,
                ca.__version__,
                *((cpu_identity(),) if self.native else ()),
            ]
        )
        digest = hashlib.sha256(key.encode()).hexdigest()[:20]
        return cache_dir() / f"{self.name}_{digest}.so"


@dataclass(frozen=True)
class BuildRecord:
    """One library a build asked for (see :func:`observe_builds`).

    Attributes:
        name: the solver's name.
        source_bytes: size of its C source.
        compiled: it was compiled now (``False``: loaded from the cache).
        seconds: wall time of the build (compile, or the cache check).
    """

    name: str
    source_bytes: int
    compiled: bool
    seconds: float


_OBSERVERS: list[Callable[[BuildRecord], None]] = []


@contextlib.contextmanager
def observe_builds() -> Iterator[list[BuildRecord]]:
    """Record every library built (or found cached) in the block, e.g. to measure
    compile times: ``with observe_builds() as records: ...``."""
    records: list[BuildRecord] = []
    _OBSERVERS.append(records.append)
    try:
        yield records
    finally:
        _OBSERVERS.remove(records.append)


def _notify(item: LibrarySource, compiled: bool, seconds: float) -> None:
    for observer in list(_OBSERVERS):
        observer(BuildRecord(item.name, len(item.source.encode()), compiled, seconds))


def compile_source(
    source: str,
    name: str,
    level: OptimizationLevel = DEFAULT_OPTIMIZATION,
    link_flags: tuple[str, ...] = (),
) -> Path:
    """Compile C source into a cached shared library and return its path.

    A cached library is reused only if :func:`secmpc_casadi.cache.verify` trusts it;
    otherwise it is rebuilt, with a warning naming the file and the reason. The build
    is atomic (compile to a temporary file, then rename, then record its hash) and
    locked per library, so concurrent processes building the same solver never load a
    half-written library and only one of them compiles it.

    Args:
        link_flags: extra flags after the source (include paths and static archives,
            see :func:`casadi_library_flags`); part of the cache key.
    """
    item = LibrarySource(name, source, level, tuple(link_flags))
    start = time.perf_counter()
    library, compiled = _build(item)
    _notify(item, compiled, time.perf_counter() - start)
    if compiled:
        logger.info(
            "solver %s: compiled at %s in %.1f s", name, item.flags[0], time.perf_counter() - start
        )
    return library


def _build(item: LibrarySource) -> tuple[Path, bool]:
    """Build ``item`` unless it is cached and trusted; returns (path, compiled)."""
    library = item.library()
    return library, cache.build_once(library, lambda: _compile(item, library), stacklevel=4)


def _compile(item: LibrarySource, library: Path) -> None:
    command = compiler()
    with tempfile.TemporaryDirectory(dir=library.parent) as folder:
        source_path = Path(folder) / f"{item.name}.c"
        source_path.write_text(item.source)
        output = Path(folder) / library.name
        result = subprocess.run(
            [command, *item.flags, str(source_path), "-o", str(output), *item.link_flags, "-lm"],
            capture_output=True,
            text=True,
        )
        if result.returncode != 0:
            raise CodegenError(f"compiling {item.name} failed:\n{result.stderr[-2000:]}")
        details = {
            "compiler": command,
            "compiler_version": compiler_version(command).splitlines()[1:2],
            "flags": list(item.flags),
            "link_flags": list(item.link_flags),
            "casadi": ca.__version__,
        }
        cache.install(output, library, details)


def compile_jobs() -> int:
    """How many compilers run at once: ``SECMPC_COMPILE_JOBS`` or the usable CPUs."""
    named = os.environ.get("SECMPC_COMPILE_JOBS")
    if named:
        try:
            jobs = int(named)
        except ValueError:
            jobs = 0
        if jobs < 1:
            raise CodegenError(f"SECMPC_COMPILE_JOBS must be a positive integer, got {named!r}")
        return jobs
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def compile_sources(items: Sequence[LibrarySource], jobs: int | None = None) -> list[Path]:
    """Build many libraries, the missing ones in parallel compilers; returns their paths
    in the order of ``items``.

    Reports one line per library on the ``secmpc_casadi.codegen`` logger (INFO): which
    solver, n of N, cached or compiled, and the seconds it took. Cached, trusted
    libraries are not rebuilt; untrusted ones are, as in :func:`compile_source`. The
    largest sources start first, so the longest compile does not come last.
    """
    total = len(items)
    paths: list[Path | None] = [None] * total
    done = 0
    missing = []
    for index, item in enumerate(items):
        start = time.perf_counter()
        library = item.library()
        if _trusted(library):
            paths[index] = library
            done += 1
            _notify(item, False, time.perf_counter() - start)
            logger.info(
                "solver %d/%d %s: cached (%.2f s)",
                done,
                total,
                item.name,
                time.perf_counter() - start,
            )
        else:
            missing.append(index)
    if not missing:
        return paths
    workers = min(jobs or compile_jobs(), len(missing))
    logger.info("compiling %d solvers in %d parallel jobs", len(missing), workers)
    missing.sort(key=lambda index: -len(items[index].source))
    started = time.perf_counter()

    def build(index: int) -> tuple[int, bool, float]:
        start = time.perf_counter()
        paths[index], compiled = _build(items[index])
        return index, compiled, time.perf_counter() - start

    with concurrent.futures.ThreadPoolExecutor(workers, "secmpc-cc") as pool:
        futures = [pool.submit(build, index) for index in missing]
        for future in concurrent.futures.as_completed(futures):
            index, compiled, seconds = future.result()
            done += 1
            item = items[index]
            _notify(item, compiled, seconds)
            how = f"compiled at {item.flags[0]}" if compiled else "built by another process"
            logger.info("solver %d/%d %s: %s in %.1f s", done, total, item.name, how, seconds)
    logger.info(
        "%d solvers ready (%d compiled) in %.1f s",
        total,
        len(missing),
        time.perf_counter() - started,
    )
    return paths


def _trusted(library: Path) -> bool:
    try:
        cache.verify(library)
    except UntrustedLibraryError:
        return False
    return True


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
        digest = cache.verify(self.library_path)  # raises rather than load an untrusted file
        self._lib = ctypes.CDLL(str(library))
        self._memory = self._checkout()
        if self._memory < 0:  # every slot taken: a private copy has slots of its own
            self._private_copy = _private_copy(self.library_path, digest)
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
        # Kept rather than read per call: each ``ndarray.ctypes`` builds a helper object
        # (two per call, a few microseconds, on every solve and row evaluation).
        self._iw_address = self._iw.ctypes.data
        self._w_address = self._w.ctypes.data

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
            self._arg_address, self._res_address, self._iw_address, self._w_address, self._memory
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


def _private_copy(library: Path, digest: str) -> Path:
    """A copy of ``library`` (whose SHA-256 is ``digest``) under a name of its own, which
    ``dlopen`` loads anew; the copy is checked against ``digest`` before it is used."""
    handle, name = tempfile.mkstemp(prefix=library.stem + "_", suffix=".so", dir=library.parent)
    os.close(handle)  # mkstemp's file is 0600: the user's alone
    copy = Path(name)
    shutil.copyfile(library, copy)
    if cache.file_digest(copy) != digest:
        copy.unlink(missing_ok=True)
        raise UntrustedLibraryError(f"{library}: changed while it was being copied")
    return copy
