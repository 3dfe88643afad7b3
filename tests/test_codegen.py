import json
import logging
import os
import subprocess
import sys
import textwrap

import casadi as ca
import numpy as np
import pytest

from secmpc_casadi import cache, codegen
from secmpc_casadi.exceptions import CodegenError, UntrustedLibraryError
from secmpc_casadi.options import OptimizationLevel

# A library whose constructor leaves a mark: it shows whether a file was ever loaded.
MARKER_SOURCE = """
#include <stdio.h>
__attribute__((constructor)) static void mark(void) {
    FILE* file = fopen(MARKER_PATH, "w");
    if (file) { fputs("loaded", file); fclose(file); }
}
"""


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    """A fresh cache per test: no library path is one this process loaded before."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("SECMPC_CACHE_DIR", str(folder))
    return folder


def function(name="square", power=2):
    x = ca.SX.sym("x", 2)
    return ca.Function(name, [x], [x**power], ["x"], ["y"])


def evaluate(library, fun, value=(3.0, -2.0)):
    compiled = codegen.CompiledFunction(library, fun)
    compiled.inputs[0][:] = value
    assert compiled() == 0
    return compiled.outputs[0].copy()


def marker_library(tmp_path):
    """A compiled library that writes ``tmp_path / "marker"`` when it is loaded."""
    marker = tmp_path / "marker"
    source = tmp_path / "marker.c"
    source.write_text(MARKER_SOURCE)
    library = tmp_path / "marker.so"
    define = f'-DMARKER_PATH="{marker}"'
    subprocess.run(["cc", "-shared", "-fPIC", define, str(source), "-o", str(library)], check=True)
    return library, marker


def swap_in(planted, library):
    """Put ``planted``'s bytes where ``library`` is, keeping its record and mode."""
    library.write_bytes(planted.read_bytes())


def swap_in_with_mode_666(planted, library):
    """``planted``'s bytes with a record of their hash, but writable by anyone."""
    library.write_bytes(planted.read_bytes())
    cache.sidecar(library).write_text(f'{{"sha256": "{cache.file_digest(library)}"}}')
    os.chmod(library, 0o666)


def swap_in_with_a_foreign_record(planted, library):
    """``planted``'s bytes, and a record of their hash that is writable by anyone."""
    library.write_bytes(planted.read_bytes())
    record = cache.sidecar(library)
    record.write_text(f'{{"sha256": "{cache.file_digest(library)}"}}')
    os.chmod(record, 0o666)


@pytest.mark.parametrize(
    ("tamper", "reason"),
    [
        (swap_in, "recorded when it was compiled"),
        (swap_in_with_mode_666, r"the library is writable by group or others \(mode 0o666\)"),
        (swap_in_with_a_foreign_record, "record of its SHA-256 is writable by group or others"),
    ],
)
def test_a_tampered_library_is_rebuilt_with_a_warning_and_never_loaded(tmp_path, tamper, reason):
    fun = function()
    source = codegen.generate_source(fun)
    library = codegen.compile_source(source, "square")
    planted, marker = marker_library(tmp_path)
    tamper(planted, library)
    with pytest.warns(UserWarning, match=reason) as warned:
        rebuilt = codegen.compile_source(source, "square")
    assert library.name in str(warned[0].message) and "rebuilding" in str(warned[0].message)
    assert rebuilt == library
    np.testing.assert_allclose(evaluate(rebuilt, fun), [9.0, 4.0])
    assert not marker.exists()  # the planted library never ran
    cache.verify(rebuilt)


def test_an_untrusted_library_is_never_loaded_even_when_asked_directly(tmp_path):
    fun = function()
    library = codegen.compile_source(codegen.generate_source(fun), "square")
    planted, marker = marker_library(tmp_path)
    swap_in(planted, library)
    with pytest.raises(UntrustedLibraryError, match="square"):
        codegen.CompiledFunction(library, fun)
    assert not marker.exists()


def test_the_key_includes_the_compiler_version(monkeypatch):
    item = codegen.LibrarySource("square", codegen.generate_source(function()))
    before = item.library()
    monkeypatch.setattr(codegen, "compiler_version", lambda command: "cc (Other) 99.1")
    assert item.library() != before


def test_the_compiler_version_is_asked_once_per_process():
    codegen.compiler_version.cache_clear()
    command = codegen.compiler()
    first = codegen.compiler_version(command)
    assert codegen.compiler_version(command) is first
    assert codegen.compiler_version.cache_info().misses == 1


def test_the_cpu_target_keys_the_cache_and_a_native_build_holds_the_cpu(monkeypatch):
    source = codegen.generate_source(function())
    monkeypatch.delenv("SECMPC_CPU_TARGET", raising=False)
    native = codegen.LibrarySource("square", source)
    assert "-march=native" in native.flags
    here = native.library()
    monkeypatch.setattr(codegen, "cpu_identity", lambda: "another CPU")
    assert native.library() != here
    monkeypatch.setenv("SECMPC_CPU_TARGET", "generic")
    generic = codegen.LibrarySource("square", source)
    assert not any(flag.startswith("-march") for flag in generic.flags)
    assert generic.library() != here
    library = codegen.compile_source(source, "square")
    assert library == generic.library()
    assert codegen.compile_flags(OptimizationLevel.O2) == ("-O2", *codegen.BASE_FLAGS)


def test_an_unknown_cpu_target_is_named(monkeypatch):
    monkeypatch.setenv("SECMPC_CPU_TARGET", "pentium")
    with pytest.raises(CodegenError, match="SECMPC_CPU_TARGET.*'pentium'"):
        codegen.compile_flags(OptimizationLevel.O2)


def test_the_cpu_identity_names_the_instruction_set():
    identity = codegen.cpu_identity()
    assert identity and identity == codegen.cpu_identity()
    if os.path.exists("/proc/cpuinfo") and "flags" in open("/proc/cpuinfo").read():
        assert "flags:" in identity


def test_the_optimization_level_keys_the_cache():
    source = codegen.generate_source(function())
    default = codegen.LibrarySource("square", source)
    chosen = codegen.LibrarySource("square", source, OptimizationLevel.O1)
    assert default.flags[0] == codegen.DEFAULT_OPTIMIZATION.value == "-O2"
    assert chosen.flags[0] == "-O1" and default.library() != chosen.library()
    library = codegen.compile_source(source, "square", OptimizationLevel.O1)
    assert library == chosen.library()
    assert json.loads(cache.sidecar(library).read_text())["flags"][0] == "-O1"


def test_sources_compile_in_parallel_and_report_their_progress(caplog):
    items = [
        codegen.LibrarySource(f"power{k}", codegen.generate_source(function(f"power{k}", k)))
        for k in (2, 3, 4)
    ]
    with caplog.at_level(logging.INFO, logger="secmpc_casadi.codegen"):
        libraries = codegen.compile_sources(items, jobs=2)
    lines = [record.getMessage() for record in caplog.records]
    assert "compiling 3 solvers in 2 parallel jobs" in lines
    assert sum("compiled at -O2" in line for line in lines) == 3
    assert {line.split(" ")[1] for line in lines if line.startswith("solver")} == {
        "1/3",
        "2/3",
        "3/3",
    }
    for k, item, library in zip((2, 3, 4), items, libraries, strict=True):
        assert library == item.library()
        fun = function(item.name, k)
        np.testing.assert_allclose(evaluate(library, fun), [3.0**k, (-2.0) ** k])
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="secmpc_casadi.codegen"):
        assert codegen.compile_sources(items) == libraries
    assert [r.getMessage().split(":")[1].split()[0] for r in caplog.records] == ["cached"] * 3


BUILD_IN_A_PROCESS = textwrap.dedent(
    """
    import sys
    import casadi as ca
    from secmpc_casadi import codegen
    x = ca.SX.sym("x", 2)
    fun = ca.Function("shared", [x], [ca.sin(x) * x], ["x"], ["y"])
    library = codegen.compile_source(codegen.generate_source(fun), "shared")
    compiled = codegen.CompiledFunction(library, fun)
    compiled.inputs[0][:] = [1.0, 2.0]
    assert compiled() == 0
    print(library, *compiled.outputs[0])
    """
)


def test_two_processes_building_the_same_library_both_load_it(private_cache):
    environment = {**os.environ, "SECMPC_CACHE_DIR": str(private_cache)}
    processes = [
        subprocess.Popen(
            [sys.executable, "-c", BUILD_IN_A_PROCESS],
            env=environment,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(2)
    ]
    outputs = [process.communicate(timeout=120) for process in processes]
    assert [process.returncode for process in processes] == [0, 0], outputs
    assert outputs[0][0] == outputs[1][0]  # the same library, the same values
    assert "Warning" not in outputs[0][1] + outputs[1][1]
    library = outputs[0][0].split()[0]
    cache.verify(library)
    assert [path.name for path in private_cache.glob("*.so")] == [os.path.basename(library)]
