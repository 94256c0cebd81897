"""CasADi functions as compiled C, evaluated in place on NumPy arrays.

The fast path calls a handful of small CasADi functions every period (the linearisation,
the feedback rollout, the plant). Interpreted, each call costs 100-300 us, most of it in
CasADi's virtual machine and in converting NumPy arrays to and from `DM`; compiled and
called on NumPy buffers, 5-20 us.

- `compiled(f)`: f as C, built once by the system's C compiler and cached on disk by a hash
  of the code, the compiler and CasADi's version; loaded with `casadi.external`. Without a
  compiler (or with RISKMPC_CODEGEN=0) it is f itself, with one warning: the results are the
  same, only slower.
- `NumpyFunction(f)`: f called through `Function.buffer()` on preallocated column-major
  buffers, no `DM` in between.

The code is generated from the same expression graph CasADi evaluates and compiled without
contracting multiplies and adds into FMAs (`-ffp-contract=off`), so a compiled function
returns what the interpreted one does, bit for bit (tests/unit/test_codegen.py).

Environment: RISKMPC_CODEGEN (0: never compile), RISKMPC_CACHE_DIR (default
$XDG_CACHE_HOME/riskmpc or ~/.cache/riskmpc), CC (default cc).
"""

from __future__ import annotations

import hashlib
import os
import shlex
import subprocess
import tempfile
import warnings
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from riskmpc.types import FloatArray

_FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off")
_COMPILE_TIMEOUT_S = 300.0
_CASADI_VERSION = metadata.version("casadi")  # part of the cache key: its code generator

# How this process's model functions ran: "compiled: ..." or "interpreted: <why>", set by
# `compiled`; before any call, `model_code` tells what a call would do.
STATUS = {"model_code": "not used"}


def cache_dir() -> Path:
    """Where compiled functions are kept: RISKMPC_CACHE_DIR, else the XDG cache."""
    if os.environ.get("RISKMPC_CACHE_DIR"):
        return Path(os.environ["RISKMPC_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "riskmpc"


@cache
def _compiler(cc: str) -> tuple[list[str], str] | None:
    """The compiler command and its version line, or None if it does not run."""
    command = shlex.split(cc)
    try:
        done = subprocess.run(
            [*command, "--version"], capture_output=True, text=True, timeout=30, check=True
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return command, (done.stdout.splitlines() or ["unknown"])[0]


def _warn_interpreted(reason: str) -> None:
    if not STATUS["model_code"].startswith("interpreted"):
        warnings.warn(
            f"riskmpc: model functions run interpreted ({reason}); results are the same, "
            "planning is slower",
            RuntimeWarning,
            stacklevel=3,
        )
    STATUS["model_code"] = f"interpreted: {reason}"


def _toolchain() -> tuple[list[str], str] | str:
    """The compiler command and its version line, or why the functions run interpreted."""
    if os.environ.get("RISKMPC_CODEGEN", "1") == "0":
        return "RISKMPC_CODEGEN=0"
    cc = os.environ.get("CC", "cc")
    found = _compiler(cc)
    return found if found is not None else f"no C compiler: {cc!r} does not run"


def _compiled_text(command: list[str], version: str) -> str:
    return f"compiled: {' '.join([*command, *_FLAGS])} ({version})"


def model_code() -> str:
    """How the model functions run (or would run, in a process that built none yet, such as a
    sweep's parent): "compiled: <command> (<compiler>)" or "interpreted: <why>"."""
    if STATUS["model_code"] != "not used":
        return STATUS["model_code"]
    found = _toolchain()
    return f"interpreted: {found}" if isinstance(found, str) else _compiled_text(*found)


def compiled(f: ca.Function) -> ca.Function:
    """f as compiled C (`casadi.external`), or f itself where no compiler is available.

    Raises:
        RuntimeError: The compiler ran and failed on the generated code (a bug: the code is
            CasADi's own, for a function CasADi evaluates).
    """
    found = _toolchain()
    if isinstance(found, str):
        _warn_interpreted(found)
        return f
    command, version = found
    generator = ca.CodeGenerator(f"{f.name()}.c")
    generator.add(f)
    code = generator.dump()
    key = hashlib.sha256(
        "\n".join([code, " ".join([*command, *_FLAGS]), version, _CASADI_VERSION]).encode()
    ).hexdigest()[:16]
    # The symbol carries the key too: two versions of one function never share a name.
    name = f"riskmpc_{f.name()}_{key}"
    library = cache_dir() / f"{name}.so"
    if not library.exists():
        try:
            _build(_renamed(f, name), library, command)
        except OSError as err:  # the cache cannot be written (a read-only home, a full disk)
            _warn_interpreted(f"cannot build in {library.parent}: {err}")
            return f
    STATUS["model_code"] = _compiled_text(command, version)
    return ca.external(name, str(library))


def _symbols(f: ca.Function) -> list[Any]:
    """Symbolic inputs of f's own kind (SX for an SX function, else MX)."""
    return list(f.sx_in() if f.is_a("SXFunction") else f.mx_in())


def _renamed(f: ca.Function, name: str) -> ca.Function:
    inputs = _symbols(f)
    return ca.Function(name, inputs, f.call(inputs), f.name_in(), f.name_out())


def _build(f: ca.Function, library: Path, command: list[str]) -> None:
    """Compile f's code into `library`, atomically: concurrent builders each write their own
    file and the last rename wins, with identical content."""
    library.parent.mkdir(parents=True, exist_ok=True)
    generator = ca.CodeGenerator(f"{f.name()}.c")
    generator.add(f)
    with tempfile.TemporaryDirectory(dir=library.parent) as scratch:
        source = Path(scratch) / f"{f.name()}.c"
        source.write_text(generator.dump())
        built = Path(scratch) / library.name
        done = subprocess.run(
            [*command, *_FLAGS, "-o", str(built), str(source)],
            capture_output=True,
            text=True,
            timeout=_COMPILE_TIMEOUT_S,
        )
        if done.returncode != 0:
            raise RuntimeError(
                f"compiling {f.name()} failed ({' '.join(command)}): {done.stderr.strip()}"
            )
        os.replace(built, library)


class NumpyFunction:
    """A CasADi function called on NumPy arrays through its in-place buffer.

    Inputs are dense; outputs are densified. A call copies each argument into its
    column-major buffer (a 1-D argument fills a column vector or a matrix's buffer in
    column-major order) and returns fresh 2-D arrays shaped like the outputs, as
    `np.asarray(f(...))` would.
    """

    def __init__(self, f: ca.Function) -> None:
        for i in range(f.n_in()):
            if not f.sparsity_in(i).is_dense():
                raise ValueError(f"f: input {f.name_in(i)!r} of {f.name()!r} is not dense")
        if not all(f.sparsity_out(i).is_dense() for i in range(f.n_out())):
            inputs = _symbols(f)
            outputs: list[Any] = [ca.densify(o) for o in f.call(inputs)]
            f = ca.Function(f.name(), inputs, outputs)
        self.function = f
        self._buffer, self._eval = f.buffer()
        self._in = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self._out = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        # Column-major views of the buffers, made once: a call only copies into and out of them.
        self._in_views = [
            array.reshape(f.size_in(i), order="F") for i, array in enumerate(self._in)
        ]
        self._out_views = [
            array.reshape(f.size_out(i), order="F") for i, array in enumerate(self._out)
        ]
        # CasADi's stubs ask for a size that its binding refuses next to a memoryview.
        for i, array in enumerate(self._in):
            self._buffer.set_arg(i, memoryview(array))  # type: ignore[call-arg, arg-type]
        for i, array in enumerate(self._out):
            self._buffer.set_res(i, memoryview(array))  # type: ignore[call-arg, arg-type]

    def __call__(self, *args: np.ndarray) -> tuple[FloatArray, ...]:
        if len(args) != len(self._in):
            raise ValueError(f"{self.function.name()}: expected {len(self._in)} arguments")
        for buffer, view, arg in zip(self._in, self._in_views, args, strict=True):
            if np.ndim(arg) <= 1:
                buffer[:] = arg
            else:
                view[...] = arg
        self._eval()
        if self._buffer.ret() != 0:
            raise RuntimeError(f"{self.function.name()}: evaluation failed")
        return tuple(view.copy() for view in self._out_views)
