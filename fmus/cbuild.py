"""Compile C sources into a cached shared library (DESIGN.md §5: built from source, no binary
committed).

:func:`compile_shared` runs ``gcc -O2 -fPIC -shared -std=c99 -Wall -Wextra -Werror`` on the
sources (linking libm) into a cache directory: ``$TELEWALK_BUILD_DIR`` or, when unset,
``~/.cache/telewalk/build``. The library's file name carries a SHA-256 digest of everything
that determines the binary: the compiler and its version, the flags, the defines, the
include directories, the contents of every source and of every header in the include
directories and next to the sources. An unchanged build is therefore a lookup, and a changed
source a new file.

A build writes to a temporary file in the cache directory and renames it into place
(``os.replace`` is atomic on POSIX), so a reader never sees a half-written library and two
processes building the same library at once both succeed (the last rename wins with an
identical file).
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import subprocess
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from fmus.exceptions import BuildError

COMPILER_ENV = "TELEWALK_CC"
"""The environment variable naming the C compiler (looked up at each build)."""

DEFAULT_COMPILER = "gcc"
"""The C compiler when :data:`COMPILER_ENV` is unset."""


def compiler() -> str:
    """The C compiler of the next build: ``$TELEWALK_CC``, else :data:`DEFAULT_COMPILER`."""
    return os.environ.get(COMPILER_ENV) or DEFAULT_COMPILER


CFLAGS: tuple[str, ...] = ("-O2", "-fPIC", "-shared", "-std=c99", "-Wall", "-Wextra", "-Werror")
"""Compiler flags of every build."""

LIBS: tuple[str, ...] = ("-lm",)
"""Libraries linked into every build."""

BUILD_DIR_ENV: str = "TELEWALK_BUILD_DIR"
"""Environment variable naming the cache directory."""

DEFAULT_BUILD_DIR: Path = Path("~/.cache/telewalk/build")
"""Cache directory when ``$TELEWALK_BUILD_DIR`` is unset (``~`` expanded at use)."""

HEADER_SUFFIXES: tuple[str, ...] = (".h",)
"""Files hashed from the include directories (and the sources' directories)."""

DIGEST_CHARS: int = 16
"""Hex characters of the SHA-256 digest kept in the library's file name."""

NAME_PATTERN: re.Pattern[str] = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
"""What a library name may be (it becomes part of a file name)."""

DEFINE_PATTERN: re.Pattern[str] = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
"""What a preprocessor macro name may be."""

COMPILE_TIMEOUT_S: float = 300.0
"""Longest a compilation may take before it counts as failed."""


def build_dir() -> Path:
    """The cache directory: ``$TELEWALK_BUILD_DIR`` or ``~/.cache/telewalk/build``."""
    configured = os.environ.get(BUILD_DIR_ENV)
    return Path(configured).expanduser() if configured else DEFAULT_BUILD_DIR.expanduser()


def library_suffix() -> str:
    """File suffix of a shared library on this platform."""
    if sys.platform == "darwin":
        return ".dylib"
    if sys.platform == "win32":
        return ".dll"
    return ".so"


@functools.cache
def _compiler_version(compiler: str) -> str:
    """``compiler --version`` output (part of the cache key); raises BuildError if missing."""
    command = [compiler, "--version"]
    try:
        done = subprocess.run(
            command, capture_output=True, text=True, check=False, timeout=COMPILE_TIMEOUT_S
        )
    except FileNotFoundError:
        raise BuildError(f"the C compiler {compiler!r} was not found", command) from None
    except OSError as exc:
        raise BuildError(f"the C compiler {compiler!r} could not be run: {exc}", command) from None
    if done.returncode != 0:
        raise BuildError(f"{compiler} --version failed", command, done.stderr)
    return done.stdout


def _read(path: Path) -> bytes:
    """The bytes of ``path``; BuildError when it cannot be read."""
    try:
        return path.read_bytes()
    except OSError as exc:
        raise BuildError(f"cannot read the source {path}: {exc}") from None


def _headers(dirs: Sequence[Path]) -> list[Path]:
    """Every header directly inside ``dirs``, sorted, without duplicates."""
    found: set[Path] = set()
    for d in dirs:
        if d.is_dir():
            found.update(
                p.resolve() for p in d.iterdir() if p.suffix in HEADER_SUFFIXES and p.is_file()
            )
    return sorted(found)


def _digest(
    compiler: str,
    sources: Sequence[Path],
    include_dirs: Sequence[Path],
    defines: Mapping[str, str],
) -> str:
    """SHA-256 over the compiler, flags, defines, include dirs, sources and headers."""
    h = hashlib.sha256()

    def part(label: str, data: bytes) -> None:
        h.update(f"{label}:{len(data)}:".encode())
        h.update(data)

    part("compiler", compiler.encode())
    part("version", _compiler_version(compiler).encode())
    part("flags", "\0".join((*CFLAGS, *LIBS)).encode())
    part("platform", sys.platform.encode())
    for key in sorted(defines):
        part("define", f"{key}={defines[key]}".encode())
    for d in include_dirs:
        part("include", str(d).encode())
    for src in sources:
        part("source", src.name.encode())
        part("content", _read(src))
    for header in _headers([*include_dirs, *(s.parent for s in sources)]):
        part("header", header.name.encode())
        part("content", _read(header))
    return h.hexdigest()


def compile_shared(
    name: str,
    sources: Sequence[Path],
    include_dirs: Sequence[Path] = (),
    defines: Mapping[str, str] | None = None,
) -> Path:
    """Compile ``sources`` into the shared library ``lib<name>-<digest><suffix>``, cached.

    Args:
        name: library name (letters, digits, underscores).
        sources: the C files to compile and link together.
        include_dirs: directories passed as ``-I``.
        defines: preprocessor macros passed as ``-DNAME=VALUE``.

    Returns:
        The path of the library in the cache directory (built now or found there).

    Raises:
        BuildError: when a source cannot be read, the compiler is missing, or it fails
            (the message carries its stderr).
        ValueError: when ``name`` or a define's name is not an identifier.
    """
    if not NAME_PATTERN.fullmatch(name):
        raise ValueError(f"compile_shared: name must be an identifier, got {name!r}")
    defines = dict(defines or {})
    for key in defines:
        if not DEFINE_PATTERN.fullmatch(key):
            raise ValueError(f"compile_shared: define name must be an identifier, got {key!r}")
    if not sources:
        raise BuildError(f"compile_shared({name!r}): no sources")
    srcs = [Path(s).resolve() for s in sources]
    incs = [Path(d).resolve() for d in include_dirs]
    cc = compiler()

    out_dir = build_dir()
    target = out_dir / f"lib{name}-{_digest(cc, srcs, incs, defines)[:DIGEST_CHARS]}"
    target = target.with_name(target.name + library_suffix())
    if target.is_file():
        return target

    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(dir=out_dir, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as exc:
        raise BuildError(f"cannot write to the build directory {out_dir}: {exc}") from None
    os.close(fd)
    tmp = Path(tmp_name)
    command = [
        cc,
        *CFLAGS,
        *(f"-I{d}" for d in incs),
        *(f"-D{k}={v}" for k, v in sorted(defines.items())),
        *(str(s) for s in srcs),
        "-o",
        str(tmp),
        *LIBS,
    ]
    try:
        try:
            done = subprocess.run(
                command, capture_output=True, text=True, check=False, timeout=COMPILE_TIMEOUT_S
            )
        except FileNotFoundError:
            raise BuildError(f"the C compiler {compiler!r} was not found", command) from None
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise BuildError(f"running {compiler!r} failed: {exc}", command) from None
        if done.returncode != 0:
            raise BuildError(
                f"compiling lib{name} failed ({compiler} exited with {done.returncode})",
                command,
                done.stderr,
            )
        os.replace(tmp, target)  # atomic: readers see no library or a whole one
    finally:
        tmp.unlink(missing_ok=True)
    return target
