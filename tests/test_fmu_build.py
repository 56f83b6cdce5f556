"""The admittance and person FMUs: valid, exact, refusing bad parameters, rebuildable.

Every FMU is built once per session (FMI 2.0 and 3.0) by :func:`fmus.build.build_fmu`;
the admittances are checked against the exact solution of their linear ODE with the
input held over each step, computed independently here with ``scipy.linalg.expm``.
"""

from __future__ import annotations

import os
import shutil
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import scipy.stats
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from fmus.build import FmuRequest, build_fmu, build_fmus
from fmus.exceptions import BuildError, FmuError
from fmus.models import MODELS
from fmus.models.channel import SPEC as CHANNEL
from fmus.models.master_admittance import SPEC as MASTER
from fmus.models.slave_admittance import SPEC as SLAVE
from fmus.stepper import FmuStepper

VERSIONS = (2, 3)
#: Relative accuracy required against the exact solution (of the response's peak).
EXACT_RTOL = 1e-6


@pytest.fixture(scope="session")
def built(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, int], Path]:
    out = tmp_path_factory.mktemp("fmus")
    keys = [(name, v) for name in MODELS for v in VERSIONS]
    requests = [FmuRequest(MODELS[name], v, out / f"fmi{v}") for name, v in keys]  # type: ignore[arg-type]
    return dict(zip(keys, build_fmus(requests), strict=True))


def _zoh_step(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretization of x' = A x + B u with u held over h: (Φ, Γ)."""
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a
    aug[:n, n:] = b
    e = scipy.linalg.expm(aug * h)
    return e[:n, :n], e[:n, n:]


def _exact(a: np.ndarray, b: np.ndarray, h: float, forces: np.ndarray) -> np.ndarray:
    phi, gamma = _zoh_step(a, b, h)
    x = np.zeros(a.shape[0])
    out = []
    for u in forces:
        x = phi @ x + gamma @ np.atleast_1d(u)
        out.append(x.copy())
    return np.asarray(out)


def _forces(kind: str, h: float, duration_s: float, amplitude: float) -> np.ndarray:
    t = np.arange(round(duration_s / h)) * h
    return np.full_like(t, amplitude) if kind == "step" else amplitude * np.sin(2 * np.pi * t)


# -- validity ---------------------------------------------------------------------------------


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", sorted(MODELS))
def test_fmpy_validate_finds_no_problem(built: dict, name: str, version: int) -> None:
    assert validate_fmu(str(built[name, version])) == []


@pytest.mark.parametrize("version", VERSIONS)
def test_model_description_units_and_sources(built: dict, version: int) -> None:
    md = read_model_description(str(built["SlaveAdmittance", version]))
    units = {u.name for u in md.unitDefinitions}
    assert {"kg", "kg.m", "kg.m2", "N", "N.m", "N.s/m"} <= units
    lam = next(v for v in md.modelVariables if v.name == "Lambda_14")
    assert lam.unit == "kg.m" and "eq. (7)" in lam.description
    with zipfile.ZipFile(built["SlaveAdmittance", version]) as zf:
        names = set(zf.namelist())
    assert {
        "sources/tw_fmu.c",
        "sources/slave_admittance.c",
        "sources/tw_slave_dynamics.c",
    } <= names
    if version == 3:
        assert "sources/buildDescription.xml" in names


def test_build_is_deterministic(built: dict, tmp_path: Path) -> None:
    """Built alone, an FMU is byte for byte the one built beside the others in parallel."""
    again = build_fmu(MASTER, 2, tmp_path)
    assert again.read_bytes() == built["MasterAdmittance", 2].read_bytes()


def test_a_missing_source_fails_the_build_naming_it_and_writes_no_fmu(tmp_path: Path) -> None:
    broken = CHANNEL.model_copy(update={"sources": ("models/no_such_model.c",)})
    requests = [FmuRequest(MASTER, 2, tmp_path / "ok"), FmuRequest(broken, 2, tmp_path / "bad")]
    with pytest.raises(BuildError, match=r"no_such_model\.c"):
        build_fmus(requests)
    assert not list(tmp_path.rglob("*.fmu"))


# -- exactness --------------------------------------------------------------------------------


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("kind", ["step", "sine"])
@pytest.mark.parametrize("h", [MASTER.default_step_s, MASTER.default_step_s / 10])
@pytest.mark.parametrize(("m", "b", "k"), [(5.0, 80.0, 150.0), (1.0, 2.0, 400.0), (2.0, 80.0, 0.0)])
def test_master_admittance_is_exact(
    built: dict, version: int, kind: str, h: float, m: float, b: float, k: float
) -> None:
    """Eq. (8) on axis x: under-damped, lightly damped, and K = 0 (velocity → f/B)."""
    forces = _forces(kind, h, duration_s=1.0, amplitude=10.0)
    a = np.array([[0.0, 1.0], [-k / m, -b / m]])
    exact = _exact(a, np.array([[0.0], [1.0 / m]]), h, forces)
    params = {"M_x": m, "B_x": b, "K_x": k}
    with FmuStepper(
        MASTER, step_s=h, parameters=params, fmi=version, fmu=built["MasterAdmittance", version]
    ) as fmu:
        outs = [fmu.step({"f_x": f}) for f in forces]
    got = np.array([[o["x_delta_x"], o["v_delta_x"]] for o in outs])
    peak = np.max(np.abs(exact), axis=0)
    assert np.all(np.abs(got - exact) <= EXACT_RTOL * peak)
    if k == 0.0 and kind == "step":
        assert got[-1, 1] == pytest.approx(10.0 / b, rel=1e-3)


@pytest.mark.parametrize("version", VERSIONS)
def test_step_vector_calls_the_fmu_directly_with_the_wrappers_results(
    built: dict, version: int
) -> None:
    """The direct C calls of step_vector give what fmpy's wrappers read, in a new array."""
    fmu_file = built["MasterAdmittance", version]
    params = {"M_x": 2.0, "B_x": 50.0, "K_x": 100.0}
    with FmuStepper(MASTER, step_s=1e-3, parameters=params, fmi=version, fmu=fmu_file) as fmu:
        outputs = [fmu.step_vector([10.0, 0, 0, 0, 0, 0.3, 0, 0, 0]) for _ in range(50)]
        assert fmu.time_s == pytest.approx(50e-3)
        assert outputs[-1] is not outputs[-2] and outputs[-1][0] != outputs[-2][0]
        read = fmu._fmu.getReal if version == 2 else fmu._fmu.getFloat64
        np.testing.assert_array_equal(read(list(fmu._out_vr)), outputs[-1])
        with pytest.raises(FmuError, match="inputs expected"):
            fmu.step_vector([1.0])


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("kind", ["step", "sine"])
@pytest.mark.parametrize("h", [SLAVE.default_step_s, SLAVE.default_step_s / 10])
def test_slave_admittance_with_full_inertia_is_exact(
    built: dict, version: int, kind: str, h: float
) -> None:
    """Eq. (4) with a full SPD apparent inertia Λ (eq. 7) as input, on all six axes."""
    rng = np.random.default_rng(7)
    g = rng.normal(size=(6, 6))
    lam = g @ g.T + 2.0 * np.eye(6)
    b = np.array([80.0, 70.0, 60.0, 4.0, 3.0, 2.0])
    direction = rng.normal(size=6)
    forces = _forces(kind, h, duration_s=0.5, amplitude=5.0)
    a = np.zeros((12, 12))
    a[:6, 6:] = np.eye(6)
    a[6:, 6:] = -np.linalg.solve(lam, np.diag(b))
    bu = np.zeros((12, 6))
    bu[6:, :] = np.linalg.inv(lam)
    exact = _exact(a, bu, h, np.outer(forces, direction))
    inputs = {f"Lambda_{i + 1}{j + 1}": lam[i, j] for i in range(6) for j in range(i, 6)}
    params = {"inertia_from_input": True, **{f"B_{ax}": v for ax, v in zip(AX, b, strict=True)}}
    with FmuStepper(
        SLAVE, step_s=h, parameters=params, fmi=version, fmu=built["SlaveAdmittance", version]
    ) as fmu:
        rows = []
        for f in forces:
            # f = f_meas + f_ref (eq. 4): split the wrench between the two inputs
            wrench = f * direction
            step = {
                **inputs,
                **{f"f_meas_{ax}": 0.25 * w for ax, w in zip(AX, wrench, strict=True)},
            }
            step |= {f"f_ref_{ax}": 0.75 * w for ax, w in zip(AX, wrench, strict=True)}
            out = fmu.step(step)
            rows.append([out[f"r_{ax}"] for ax in AX] + [out[f"rdot_{ax}"] for ax in AX])
    got = np.asarray(rows)
    peak = np.max(np.abs(exact), axis=0)
    assert np.all(np.abs(got - exact) <= EXACT_RTOL * peak)


AX = ("x", "y", "z", "rx", "ry", "rz")


@pytest.mark.parametrize("version", VERSIONS)
def test_fmpy_simulate_reaches_the_static_offset(built: dict, version: int) -> None:
    """fmpy's own simulation loop: constant force, K > 0, the offset settles at f/K."""
    result = simulate_fmu(
        str(built["MasterAdmittance", version]),
        stop_time=10.0,
        step_size=MASTER.default_step_s,
        start_values={"K_x": 150.0, "f_x": 15.0},
        output=["x_delta_x"],
    )
    assert result["x_delta_x"][-1] == pytest.approx(15.0 / 150.0, rel=1e-4)


def test_person_force_follows_its_path(built: dict) -> None:
    from fmus.models.person import SPEC as PERSON

    params = {"K_x": 100.0, "D_x": 10.0, "v_path_x": 0.5, "a_y": 0.1, "freq_hz": 1.0}
    with FmuStepper(PERSON, step_s=0.01, parameters=params, fmu=built["Person", 2]) as fmu:
        out = fmu.step({"p_x": 0.2, "v_x": 0.1})
    t = 0.01
    assert out["f_x"] == pytest.approx(100.0 * (0.5 * t - 0.2) + 10.0 * (0.5 - 0.1))
    assert out["f_y"] == pytest.approx(
        200.0 * 0.1 * np.sin(2 * np.pi * t) + 20.0 * 0.1 * 2 * np.pi * np.cos(2 * np.pi * t)
    )


# -- bad parameters ---------------------------------------------------------------------------


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize(
    ("spec", "params", "named"),
    [
        (MASTER, {"M_x": -1.0}, "M_x"),
        (MASTER, {"M_rz": 0.0}, "M_rz"),
        (MASTER, {"B_y": 0.0, "K_y": 0.0}, "B_y and K_y"),
        (MASTER, {"K_z": -3.0}, "K_z"),
        (SLAVE, {"M_x": 0.0}, "M_x"),
        (SLAVE, {"B_ry": 0.0}, "B_ry"),
    ],
)
def test_bad_parameters_refused_at_initialization(
    built: dict, version: int, spec: object, params: dict, named: str
) -> None:
    fmu = built[spec.identifier, version]  # type: ignore[attr-defined]
    with pytest.raises(FmuError, match=named):
        FmuStepper(spec, step_s=0.001, parameters=params, fmi=version, fmu=fmu)  # type: ignore[arg-type]


@pytest.mark.parametrize("version", VERSIONS)
def test_bad_parameter_refused_when_set_and_old_value_kept(built: dict, version: int) -> None:
    with FmuStepper(
        MASTER, step_s=0.001, fmi=version, fmu=built["MasterAdmittance", version]
    ) as fmu:
        fmu.step({"f_x": 1.0})
        with pytest.raises(FmuError, match="M_x must be > 0"):
            fmu.set_parameters({"M_x": 0.0})
        before = fmu.step({"f_x": 1.0})["v_delta_x"]
        assert 0.0 < before < 1.0  # still the default inertia: the step went on
        with pytest.raises(FmuError, match="not finite"):
            fmu.step({"f_x": float("nan")})


@pytest.mark.parametrize("version", VERSIONS)
def test_inertia_not_positive_definite_fails_the_step(built: dict, version: int) -> None:
    with (
        FmuStepper(
            SLAVE,
            step_s=0.005,
            parameters={"inertia_from_input": True},
            fmi=version,
            fmu=built["SlaveAdmittance", version],
        ) as fmu,
        pytest.raises(FmuError, match="not positive definite"),
    ):
        fmu.step({"Lambda_12": 100.0})


# -- rebuilding from the FMU's own sources ----------------------------------------------------


@pytest.mark.parametrize("version", VERSIONS)
def test_rebuilt_from_its_sources_simulates_identically(
    built: dict, version: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # fmpy runs `cmake` from PATH; the dev extras install one next to this interpreter.
    monkeypatch.setenv("PATH", f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    if shutil.which("cmake") is None:
        pytest.fail("cmake is needed by fmpy to rebuild an FMU from its sources")
    from fmpy.build import build_platform_binary

    original = built["SlaveAdmittance", version]
    unzipped = tmp_path / "unzipped"
    with zipfile.ZipFile(original) as zf:
        zf.extractall(unzipped)
    shutil.rmtree(unzipped / "binaries")
    build_platform_binary(unzipped)
    rebuilt = tmp_path / "rebuilt.fmu"
    shutil.make_archive(str(rebuilt.with_suffix("")), "zip", unzipped)
    rebuilt.with_suffix(".zip").rename(rebuilt)
    runs = []
    for fmu in (original, rebuilt):
        runs.append(
            simulate_fmu(
                str(fmu),
                stop_time=1.0,
                step_size=SLAVE.default_step_s,
                start_values={"f_ref_x": 3.0, "f_meas_rz": 0.2},
                output=["r_x", "rdot_x", "r_rz"],
            )
        )
    for name in ("r_x", "rdot_x", "r_rz"):
        assert np.array_equal(runs[0][name], runs[1][name])
    assert np.abs(runs[0]["r_x"]).max() > 0.0


# -- the Channel (the link model's vector face) -----------------------------------------------


def _run_channel_fmu(fmu: Path, version: int, params: dict, n: int, h: float) -> np.ndarray:

    rows = []
    with FmuStepper(CHANNEL, step_s=h, parameters=params, fmi=version, fmu=fmu) as ch:
        for k in range(n):
            out = ch.step({"u_1": float(k), "u_6": -float(k)})
            rows.append((out["y_1"], out["y_6"], out["valid"], out["age_s"]))
    return np.asarray(rows)


@pytest.mark.parametrize("version", VERSIONS)
def test_channel_fmu_is_the_link_model_the_network_runs(built: dict, version: int) -> None:
    """Same seed, same samples: the FMU's outputs equal the C model's channel face exactly."""
    from fmus.link_model import Channel, ModelParams

    params = {"delay_ms": 140.0, "jitter_ms": 5.0, "loss": 0.05, "burst_length": 4.0, "seed": 11}
    h = 0.005
    got = _run_channel_fmu(built["Channel", version], version, params, 4000, h)
    model = Channel(
        ModelParams(
            rate_hz=50.0, delay_ms=140.0, jitter_ms=5.0, loss=0.05, burst_length=4.0, width=6
        ),
        seed=11,
    )
    want = []
    h_ns = round(h * 1e9)
    for k in range(4000):
        out = model.step(k * h_ns, h_ns, [float(k), 0, 0, 0, 0, -float(k)])
        want.append((out.y[0], out.y[5], float(out.valid), out.age_s))
    assert np.array_equal(got, np.asarray(want))
    assert got[:, 2].min() == 0.0 and got[-1, 2] == 1.0  # invalid before the first delivery


@pytest.mark.parametrize("version", VERSIONS)
def test_channel_fmu_delivers_the_configured_delay_and_repeats(built: dict, version: int) -> None:
    """10,000 samples at 50 Hz, stepped at 1 ms: delay and jitter within 4σ; bit-for-bit repeat.

    Each tick sends the input of its step, which carries its send time; when it arrives,
    the age is its delay rounded up to the 1 ms step (a bias in [0, 1) ms).
    """
    from fmus.models.channel import SPEC as CHANNEL

    delay_ms, jitter_ms, h, n_samples = 140.0, 5.0, 0.001, 10_000
    params = {"rate_hz": 50.0, "delay_ms": delay_ms, "jitter_ms": jitter_ms, "seed": 5}
    n_steps = int(n_samples / 50.0 / h) + 200

    def run() -> np.ndarray:
        with FmuStepper(
            CHANNEL, step_s=h, parameters=params, fmi=version, fmu=built["Channel", version]
        ) as ch:
            return np.array([ch.step_vector([k * h, 0, 0, 0, 0, 0]) for k in range(n_steps)])

    first, second = run(), run()
    assert np.array_equal(first, second)
    floats = [v.name for v in CHANNEL.by_causality("output") if v.type == "Float64"]
    y, age_s = first[:, floats.index("y_1")], first[:, floats.index("age_s")]
    fresh = np.flatnonzero(np.diff(y) > 0) + 1
    ages_ms = age_s[fresh] * 1e3 - 0.5  # centre of the rounding to the step
    assert len(fresh) >= 0.99 * n_samples  # a few are stale behind a faster successor
    # The rounding up to the step adds a uniform [0, 1) ms: mean 0.5, variance 1/12 ms².
    # The jitter is a normal truncated at ±3σ: its std is 0.987 σ.
    jitter_std_ms = jitter_ms * scipy.stats.truncnorm(-3.0, 3.0).std()
    spread_ms = np.sqrt(jitter_std_ms**2 + (h * 1e3) ** 2 / 12)
    n = len(fresh)
    assert abs(ages_ms.mean() - delay_ms) < 4 * spread_ms / np.sqrt(n)
    assert abs(ages_ms.std() - spread_ms) < 4 * spread_ms / np.sqrt(2 * n)
    assert ages_ms.max() <= delay_ms + 3 * jitter_ms + 0.5


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize(
    ("params", "named"),
    [
        ({"delay_ms": -1.0}, "delay_ms"),
        ({"loss": 1.0}, "loss"),
        ({"burst_length": 0.5}, "burst_length"),
        ({"rate_hz": 5000.0, "delay_ms": 400.0}, "beyond the buffer"),
    ],
)
def test_channel_fmu_refuses_bad_link_parameters(
    built: dict, version: int, params: dict, named: str
) -> None:
    from fmus.models.channel import SPEC as CHANNEL

    with pytest.raises(FmuError, match=named):
        FmuStepper(
            CHANNEL, step_s=0.001, parameters=params, fmi=version, fmu=built["Channel", version]
        )


@pytest.mark.parametrize("version", VERSIONS)
def test_channel_fmu_loses_the_configured_share(built: dict, version: int) -> None:
    """10,000 samples, 5 % loss in bursts of mean length 4: the share that never arrives.

    Bursts make the losses correlated: the variance of the measured share is about
    (2L − 1) times the independent one (a Gilbert–Elliott chain with mean burst L).
    """
    from fmus.models.channel import SPEC as CHANNEL

    loss, burst, n_samples, h = 0.05, 4.0, 10_000, 0.001
    params = {
        "rate_hz": 50.0,
        "delay_ms": 140.0,
        "jitter_ms": 0.0,
        "loss": loss,
        "burst_length": burst,
        "seed": 9,
    }
    n_steps = int(n_samples / 50.0 / h)
    with FmuStepper(
        CHANNEL, step_s=h, parameters=params, fmi=version, fmu=built["Channel", version]
    ) as ch:
        y = np.array([ch.step_vector([k + 1.0, 0, 0, 0, 0, 0])[0] for k in range(n_steps)])
    arrived = len(np.unique(y[y > 0]))  # each sent sample carries its own step number
    sent = n_samples - round(0.140 * 50)  # the last 7 are still in flight at the end
    measured = 1.0 - arrived / sent
    sigma = np.sqrt(loss * (1 - loss) * (2 * burst - 1) / sent)
    assert abs(measured - loss) < 4 * sigma
