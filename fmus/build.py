"""Building telewalk's FMUs from source: ``telewalk fmu build``, and on first use.

An FMU is assembled in a temporary directory and zipped:

    modelDescription.xml               from the model's ModelSpec (fmus/description.py)
    sources/                           everything needed to rebuild it elsewhere:
        fmi2_cs.c | fmi3_cs.c          the FMI glue (fmus/c/fmi)
        tw_fmu.c, tw_fmu.h             the common instance logic
        <model>.c                      the model (fmus/c/models)
        tw_<model>_dynamics.c/.h       CasADi-generated dynamics (fmus/dynamics), or
        tw_link.c/.h                   the link model (fmus/c/link)
        tw_vars.c/.h                   the variable table, generated from the ModelSpec
        fmi2*.h | fmi3*.h              the standard's headers (BSD-2, fmus/c/include)
        buildDescription.xml           (FMI 3.0) how to compile the sources
    binaries/linux64/<id>.so           (FMI 2.0) or binaries/x86_64-linux/<id>.so (FMI 3.0)

built with gcc from those same ``sources/``, so a rebuild from the FMU gives
the same binary. The zip is deterministic (fixed timestamps, sorted entries).
FMUs with the scenario-free default start values are cached under the build
directory (``$TELEWALK_BUILD_DIR`` or ``~/.cache/telewalk/build``), keyed by a
digest of everything that goes into them; nothing binary is committed.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import functools
import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Literal, NamedTuple

from fmus.description import (
    ModelSpec,
    build_description,
    c_variable_table,
    fmi2_model_description,
    fmi3_model_description,
    source_digest,
)
from fmus.exceptions import BuildError

log = logging.getLogger(__name__)

FmiVersion = Literal[2, 3]
FMI_VERSIONS: tuple[FmiVersion, ...] = (2, 3)

C_DIR = Path(__file__).resolve().parent / "c"
#: The FMI glue and the headers of each version.
GLUE: dict[int, str] = {2: "fmi/fmi2_cs.c", 3: "fmi/fmi3_cs.c"}
FMI_HEADERS: dict[int, tuple[str, ...]] = {
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}
COMMON_SOURCES = ("fmi/tw_fmu.c",)
COMMON_HEADERS = ("fmi/tw_fmu.h", "models/tw_casadi_call.h")
#: Binary folder of each FMI version on this platform (only linux x86_64 is built here).
PLATFORM_DIR: dict[int, str] = {2: "linux64", 3: "x86_64-linux"}
CC = "gcc"
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra")
LIBS = ("-lm",)
#: Timestamp of every zip entry (deterministic archives).
ZIP_DATE = (2020, 1, 1, 0, 0, 0)
BUILD_DIR_ENV = "TELEWALK_BUILD_DIR"


@functools.cache
def _dynamics_code(model: str) -> dict[str, bytes]:
    """The CasADi-generated C of one model's dynamics, generated once per process."""
    from fmus.dynamics.codegen import generate_c

    with tempfile.TemporaryDirectory() as tmp:
        return {p.name: p.read_bytes() for p in generate_c(Path(tmp), model)}


def _dynamics_generator(model: str) -> Callable[[Path], list[Path]]:
    """A generator writing ``tw_<model>_dynamics.c/.h`` (:mod:`fmus.dynamics.codegen`)."""

    def generate(out_dir: Path) -> list[Path]:
        paths = []
        for name, data in _dynamics_code(model).items():
            (out_dir / name).write_bytes(data)
            paths.append(out_dir / name)
        return paths

    return generate


#: Code generators a ModelSpec can name in ``generated``: each model's own dynamics only,
#: so that an FMU compiles just the CasADi code it calls.
GENERATORS: dict[str, Callable[[Path], list[Path]]] = {
    f"{model}_dynamics": _dynamics_generator(model) for model in ("master", "slave", "person")
}


def build_dir() -> Path:
    """Where built FMUs and libraries are cached."""
    env = os.environ.get(BUILD_DIR_ENV)
    return Path(env) if env else Path.home() / ".cache" / "telewalk" / "build"


def generation_tool() -> str:
    """The ``generationTool`` of the model descriptions."""
    try:
        return f"telewalk {version('telewalk')}"
    except PackageNotFoundError:
        return "telewalk"


def _headers_next_to(sources: Sequence[str]) -> list[Path]:
    """Headers in the folders of ``sources`` (a model's C includes them by name)."""
    out: list[Path] = []
    for folder in sorted({(C_DIR / s).parent for s in sources}):
        out += sorted(folder.glob("*.h"))
    return out


def _assemble_sources(spec: ModelSpec, fmi: FmiVersion, dest: Path) -> list[str]:
    """Copy or generate every source of ``spec`` into ``dest``; returns the .c file names."""
    dest.mkdir(parents=True)
    c_files = [GLUE[fmi], *COMMON_SOURCES, *spec.sources]
    headers = [C_DIR / h for h in COMMON_HEADERS] + _headers_next_to(spec.sources)
    headers += [C_DIR / "include" / h for h in FMI_HEADERS[fmi]]
    for source in [*(C_DIR / rel for rel in c_files), *headers]:
        if not source.is_file():
            raise BuildError(f"{spec.identifier}: no source file {source}")
        shutil.copy2(source, dest / source.name)
    names = [Path(rel).name for rel in c_files]
    for name in spec.generated:
        try:
            generator = GENERATORS[name]
        except KeyError:
            raise BuildError(f"{spec.identifier}: no code generator called {name!r}") from None
        names += [p.name for p in generator(dest) if p.suffix == ".c"]
    return names


def _compile(sources_dir: Path, c_files: Sequence[str], output: Path) -> None:
    output.parent.mkdir(parents=True, exist_ok=True)
    cmd = [CC, *CFLAGS, "-I", str(sources_dir), *(str(sources_dir / f) for f in c_files)]
    cmd += ["-o", str(output), *LIBS]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    except FileNotFoundError:
        raise BuildError(f"the C compiler {CC!r} is not installed") from None
    if done.returncode != 0:
        raise BuildError(f"compiling {output.name} failed:\n{done.stderr.strip()}")
    if done.stderr.strip():
        log.debug("compiler warnings for %s:\n%s", output.name, done.stderr.strip())


def _zip(folder: Path, fmu: Path) -> None:
    fmu.parent.mkdir(parents=True, exist_ok=True)
    tmp = fmu.with_suffix(f".{os.getpid()}.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(p for p in folder.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(path.relative_to(folder).as_posix(), date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, path.read_bytes())
    tmp.replace(fmu)  # atomic: a reader never sees half an FMU


@dataclass(frozen=True)
class FmuRequest:
    """One FMU to build: ``spec`` for FMI ``fmi`` into ``out_dir/<identifier>.fmu``, with
    ``starts`` (by name) replacing the default start values."""

    spec: ModelSpec
    fmi: FmiVersion
    out_dir: Path
    starts: Mapping[str, float | int | bool] | None = None


def build_fmu(
    spec: ModelSpec,
    fmi: FmiVersion,
    out_dir: Path,
    starts: Mapping[str, float | int | bool] | None = None,
) -> Path:
    """Build one FMU of ``spec`` for FMI version ``fmi`` into ``out_dir/<identifier>.fmu``.

    Args:
        spec: the model.
        fmi: 2 or 3.
        out_dir: folder of the FMU file.
        starts: start values replacing the defaults (parameters or inputs, by name).

    Raises:
        BuildError: when a source is missing or the compiler fails (its message included).
        FmuError: when ``starts`` names an unknown or non-settable variable.
    """
    return build_fmus([FmuRequest(spec, fmi, out_dir, starts)])[0]


def build_fmus(requests: Sequence[FmuRequest], *, workers: int | None = None) -> list[Path]:
    """Build several FMUs, the compilers running ``workers`` at a time (default: one per CPU).

    The sources of every FMU are assembled first, one after the other (code generation is
    Python and holds the interpreter); only the compilers, separate processes, run side by
    side. Each FMU is the one :func:`build_fmu` makes alone, byte for byte.

    Returns:
        The FMU files, in the order of ``requests``.

    Raises:
        BuildError: when a source is missing or a compiler fails (the first failure, by the
            order of ``requests``; no FMU of a failed build is written).
        FmuError: when a request's ``starts`` names an unknown or non-settable variable.
    """
    with contextlib.ExitStack() as stack:
        staged: list[_Staged] = []
        for request in requests:
            spec = request.spec.with_starts(request.starts) if request.starts else request.spec
            tmp = stack.enter_context(tempfile.TemporaryDirectory(prefix=f"{spec.identifier}-"))
            staged.append(_stage(spec, request.fmi, Path(tmp)))
        count = workers if workers is not None else (os.cpu_count() or 1)
        with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, count)) as pool:
            compiled = [pool.submit(_compile, s.sources, s.c_files, s.library) for s in staged]
            for future in compiled:
                future.result()
        fmus = []
        for request, built in zip(requests, staged, strict=True):
            fmu = request.out_dir / f"{built.identifier}.fmu"
            _zip(built.root, fmu)
            log.info("built %s (FMI %d.0)", fmu, request.fmi)
            fmus.append(fmu)
    return fmus


class _Staged(NamedTuple):
    """An FMU's folder, assembled and waiting for its library to be compiled."""

    identifier: str
    root: Path
    sources: Path
    c_files: list[str]
    library: Path


def _stage(spec: ModelSpec, fmi: FmiVersion, root: Path) -> _Staged:
    """Assemble the FMU's folder under ``root``: its sources (copied and generated), the
    variable table and the model description."""
    sources = root / "sources"
    c_files = _assemble_sources(spec, fmi, sources)
    digest = source_digest(p.read_bytes() for p in sorted(sources.iterdir()))
    token = spec.token(digest)
    header, table = c_variable_table(spec, token)
    (sources / "tw_vars.h").write_text(header)
    (sources / "tw_vars.c").write_text(table)
    c_files.append("tw_vars.c")
    tool = generation_tool()
    if fmi == 2:
        xml = fmi2_model_description(spec, token, c_files, tool)
    else:
        xml = fmi3_model_description(spec, token, tool)
        (sources / "buildDescription.xml").write_text(build_description(spec, c_files))
    (root / "modelDescription.xml").write_text(xml)
    library = root / "binaries" / PLATFORM_DIR[fmi] / f"{spec.identifier}.so"
    return _Staged(spec.identifier, root, sources, c_files, library)


def _inputs_digest(spec: ModelSpec) -> str:
    """Digest of everything a default build of ``spec`` depends on (cache key)."""
    import casadi

    h = hashlib.sha256(spec.model_dump_json().encode())
    here = Path(__file__).resolve().parent
    for path in sorted([*C_DIR.rglob("*.[ch]"), *here.rglob("*.py")]):
        h.update(path.relative_to(here).as_posix().encode())
        h.update(path.read_bytes())
    h.update(casadi.CasadiMeta.version().encode())
    h.update(generation_tool().encode())
    return h.hexdigest()[:16]


def ensure_fmu(spec: ModelSpec, fmi: FmiVersion = 2) -> Path:
    """The FMU of ``spec`` with default start values, built on first use and cached."""
    fmu = build_dir() / "fmus" / _inputs_digest(spec) / f"fmi{fmi}" / f"{spec.identifier}.fmu"
    if not fmu.exists():
        build_fmu(spec, fmi, fmu.parent)
    return fmu


def build_all(
    out_dir: Path, specs: Sequence[ModelSpec], versions: Sequence[FmiVersion] = FMI_VERSIONS
) -> list[Path]:
    """Build every model for every version into ``out_dir/fmi2`` and ``out_dir/fmi3``."""
    return build_fmus(
        [FmuRequest(spec, v, out_dir / f"fmi{v}") for v in versions for spec in specs]
    )
