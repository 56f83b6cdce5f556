"""Tests of the C link model (fmus/c/link/tw_link.c) through its binding fmus/link_model.py,
and of the build helper fmus/cbuild.py."""

from __future__ import annotations

import ctypes
import itertools
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from fmus import cbuild
from fmus.exceptions import BuildError, FmuError, ParameterError
from fmus.link_model import (
    Channel,
    ModelParams,
    PacketModel,
    Tx,
    capacity,
    check_params,
    max_width,
)
from sides.network.link import HISTOGRAM_BIN_MS, LinkParams, PacketLink, c_seed, link_seed

MS = 1_000_000
S = 1_000_000_000
N_SAMPLES = 10_000
N_SIGMA = 4.0
TRUNC = 3.0
PAPER = {"rate_hz": 50.0, "delay_ms": 140.0, "jitter_ms": 2.0}  # Sec. V-A: ~280 ms round trip


def truncated_moments(sigma: float, a: float = TRUNC) -> tuple[float, float]:
    """Variance and 4th central moment of N(0, sigma²) truncated at ±a·sigma."""
    phi = math.exp(-a * a / 2) / math.sqrt(2 * math.pi)
    z = math.erf(a / math.sqrt(2))
    m2 = 1 - 2 * a * phi / z
    m4 = 3 - (2 * a**3 * phi + 6 * a * phi) / z
    return sigma**2 * m2, sigma**4 * m4


def expected_outputs(
    decisions: list[list[Tx]], t_out_ns: list[int], values: list[float]
) -> tuple[list[float], list[bool], list[int]]:
    """What the channel must output, replayed from its packet-face decisions: deliver every
    non-lost transmission due <= t_out in order of (due, t_send), drop stale ones, hold."""
    flight: list[Tx] = []
    newest: int | None = None
    held, held_t = 0.0, 0
    ys, valids, sample_ts = [], [], []
    for txs, t_out in zip(decisions, t_out_ns, strict=True):
        flight.extend(tx for tx in txs if not tx.lost)
        due = sorted(
            (tx for tx in flight if tx.due_ns <= t_out), key=lambda x: (x.due_ns, x.t_send_ns)
        )
        flight = [tx for tx in flight if tx.due_ns > t_out]
        for tx in due:
            if newest is None or tx.t_sample_ns > newest:
                newest = tx.t_sample_ns
                held, held_t = values[tx.seq], tx.t_sample_ns
        ys.append(held)
        valids.append(newest is not None)
        sample_ts.append(held_t)
    return ys, valids, sample_ts


# --- the channel face: delay, jitter, loss ----------------------------------------------------


def test_channel_delivers_configured_delay_jitter_loss() -> None:
    delay, jitter, loss = 140.0, 2.0, 0.05
    h = MS // 2  # 40 steps per 50 Hz tick
    steps_per_tick = 20 * MS // h
    n_steps = N_SAMPLES * steps_per_tick + 400  # and let the last ones arrive
    ch = Channel(ModelParams(50, delay, jitter, loss, 1.0, width=2), seed=2024)
    t = np.arange(n_steps, dtype=np.int64) * h
    u = np.column_stack([np.arange(1, n_steps + 1, dtype=float), t / S])  # (step + 1, t_s)
    out = ch.run(0, h, u)

    # the first output at which each sample shows up; age there is in [delay, delay + h)
    index = out.y[:, 0]
    first_seen: dict[int, int] = {}
    for k in np.flatnonzero(out.valid & (np.diff(index, prepend=0.0) != 0)):
        first_seen.setdefault(int(index[k]) - 1, int(k))
    seen = [s for s in first_seen if s < N_SAMPLES * steps_per_tick]
    assert all(s % steps_per_tick == 0 for s in seen)  # only the samples at the 50 Hz ticks
    ages_ms = np.array([out.age_s[first_seen[s]] * 1e3 for s in seen])
    est_ms = ages_ms - h / MS / 2  # uniform quantization to the step: mean offset h/2

    var, m4 = truncated_moments(jitter)
    var_q = var + (h / MS) ** 2 / 12  # Sheppard: quantization adds h²/12
    n = len(seen)
    assert abs(est_ms.mean() - delay) < N_SIGMA * math.sqrt(var_q / n)
    se_std = math.sqrt(m4 - var * var) / (2 * math.sqrt(var) * math.sqrt(n))
    assert abs(est_ms.std() - math.sqrt(var_q)) < N_SIGMA * se_std
    assert ages_ms.min() >= delay - 3 * jitter and ages_ms.max() < delay + 3 * jitter + h / MS

    lost_frac = 1 - n / N_SAMPLES
    assert abs(lost_frac - loss) < N_SIGMA * math.sqrt(loss * (1 - loss) / N_SAMPLES)

    st = ch.stats()
    assert st.sent == N_SAMPLES + 400 // steps_per_tick
    # every sample is sent or thinned, but the last one, still waiting for its tick
    assert st.offered == n_steps and st.thinned == n_steps - st.sent - 1
    assert st.stale == 0  # ±6 ms of jitter cannot reorder samples 20 ms apart
    assert st.delay_mean_ms is not None and abs(st.delay_mean_ms - delay) < 0.1
    assert sum(st.histogram) == st.sent and st.hist_bin_ms == HISTOGRAM_BIN_MS


def test_channel_bit_for_bit_repeatable() -> None:
    params = ModelParams(50, 140, 5, 0.2, 4.0, width=3)
    rng = np.random.default_rng(5)
    u = rng.normal(size=(20_000, 3))
    h = 3 * MS  # does not divide the 20 ms tick
    a = Channel(params, seed=77).run(0, h, u)
    b = Channel(params, seed=77).run(0, h, u)
    for x, y in ((a.y, b.y), (a.valid, b.valid), (a.age_s, b.age_s)):
        assert np.array_equal(x, y)
    c = Channel(params, seed=78).run(0, h, u)
    assert not np.array_equal(a.age_s, c.age_s)
    # reset gives the same run again
    ch = Channel(params, seed=1)
    ch.run(0, h, u[:100])
    ch.reset(77)
    again = ch.run(0, h, u)
    assert np.array_equal(again.y, a.y) and np.array_equal(again.age_s, a.age_s)


# --- the two faces decide alike ------------------------------------------------------------


def irregular_times(n: int, seed: int) -> tuple[list[int], list[int]]:
    """Step start times and sizes: 1 to 45 whole ms, so that some steps span two 20 ms ticks
    and end on one (then two samples are sent in one step)."""
    rng = np.random.default_rng(seed)
    hs = [int(x) * MS for x in rng.integers(1, 46, size=n)]
    ts = [0]
    for step in hs[:-1]:
        ts.append(ts[-1] + step)
    return ts, hs


def test_packet_face_and_channel_make_the_same_decisions() -> None:
    first = ModelParams(50, 30, 5, 0.2, 3.0, width=1)
    second = ModelParams(40, 60, 10, 0.05, 1.0, width=1)
    seed = c_seed(link_seed(3, "master_to_slave", "master/out"))
    packet = PacketModel(first, seed)
    site = PacketLink(
        LinkParams(50, 30, 5, 0.2, 3.0), link_seed(3, "master_to_slave", "master/out")
    )
    ch = Channel(first, seed)
    ts, hs = irregular_times(6000, 9)
    values = [float(k) for k in range(len(ts))]
    decisions: list[list[Tx]] = []
    outputs = []
    for k, (t, h) in enumerate(zip(ts, hs, strict=True)):
        if k == 3000:
            packet.set_params(second)
            site.set_params(LinkParams(40, 60, 10, 0.05, 1.0))
            ch.set_params(second)
        packet.offer(k, t)
        expected = packet.advance(t)
        site.offer(k, t)
        via_site = site.advance(t)
        outputs.append(ch.step(t, h, [values[k]]))
        got = ch.last_transmissions()
        assert got == expected, k
        assert [(x.seq, x.t_sample_ns, x.t_send_ns, x.due_ns) for x in got] == [
            (x.seq, x.t_sample_ns, x.t_send_ns, x.due_ns) for x in via_site
        ]
        decisions.append(got)
    n_tx = sum(len(d) for d in decisions)
    assert n_tx > 1000 and any(len(d) == 2 for d in decisions)
    assert any(tx.lost for d in decisions for tx in d)
    ps, cs = packet.stats(), ch.stats()
    for name in ("offered", "sent", "thinned", "late", "lost", "loss_bursts", "histogram"):
        assert getattr(ps, name) == getattr(cs, name), name

    # and the channel's outputs are exactly the decisions delivered in due order
    t_out = [t + h for t, h in zip(ts, hs, strict=True)]
    ys, valids, sample_ts = expected_outputs(decisions, t_out, values)
    assert [o.y[0] for o in outputs] == ys
    assert [o.valid for o in outputs] == valids
    ages = [(to - st) / S if v else 0.0 for to, st, v in zip(t_out, sample_ts, valids, strict=True)]
    assert [o.age_s for o in outputs] == pytest.approx(ages, abs=1e-12)


def test_channel_drops_stale_vectors() -> None:
    # period 5 ms, jitter 3 ms: the ±9 ms spread reorders many packets
    params = ModelParams(200, 20, 3, 0.0, 1.0, width=1)
    ch = Channel(params, seed=61)
    h = 5 * MS
    outputs, decisions = [], []
    for k in range(4000):
        outputs.append(ch.step(k * h, h, [float(k)]))
        decisions.append(ch.last_transmissions())
    st = ch.stats()
    assert st.stale > 0 and st.delivered + st.stale + ch.in_flight == st.sent
    held = [o.y[0] for o in outputs if o.valid]
    assert all(b >= a for a, b in itertools.pairwise(held))  # never goes back in time
    ys, _, _ = expected_outputs(decisions, [(k + 1) * h for k in range(4000)], list(range(4000)))
    assert [o.y[0] for o in outputs] == ys


# --- hold, valid, age ------------------------------------------------------------------------


def test_hold_last_value_valid_flag_and_age() -> None:
    delay_ms, h = 40, 20 * MS
    ch = Channel(ModelParams(50, delay_ms, 0, 0.5, 1.0, width=2), seed=4)
    outs, lost = [], []
    for k in range(400):
        t = k * h
        outs.append(ch.step(t, h, [t / S, -float(k)]))
        (tx,) = ch.last_transmissions()
        lost.append(tx.lost)
    first = lost.index(False)
    # due = t_send + 40 ms: visible from the output at t_send + 40 ms, i.e. step first + 1
    assert all(not o.valid and o.age_s == 0.0 and not o.y.any() for o in outs[: first + 1])
    assert outs[first + 1].valid
    for k in range(first + 1, 400):
        o = outs[k]
        t_out_s = (k + 1) * h / S
        assert o.age_s == pytest.approx(t_out_s - o.y[0], abs=1e-12)  # y[0] is its t_sample
        newest = max(j for j in range(k) if not lost[j] and j + 2 <= k + 1)
        assert o.y[1] == -newest  # the newest delivered value, held through the losses
    ages = [round(o.age_s * 1e3) for o in outs[first + 1 :]]
    assert min(ages) == delay_ms and max(ages) > 3 * delay_ms  # held over bursts of losses


def test_step_in_seconds_equals_step_in_ns() -> None:
    params = ModelParams(50, 140, 2, 0.1, 1.0, width=1)
    a, b = Channel(params, 8), Channel(params, 8)
    for k in range(500):
        x = a.step(k * 10 * MS, 10 * MS, [k])
        y = b.step_s(k * 0.01, 0.01, [k])
        assert (x.y[0], x.valid, x.age_s) == (y.y[0], y.valid, y.age_s)


# --- parameters ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("changes", "field", "words"),
    [
        ({"delay_ms": -1.0}, "delay_ms", "must be >= 0, got -1"),
        ({"loss": 1.0}, "loss", "[0, 1)"),
        ({"loss": -0.01}, "loss", "[0, 1)"),
        ({"jitter_ms": -0.1}, "jitter_ms", ">= 0"),
        ({"jitter_ms": 50.0}, "jitter_ms", "delay_ms - 3*jitter_ms"),
        ({"rate_hz": 0.0}, "rate_hz", "> 0"),
        ({"rate_hz": float("nan")}, "rate_hz", "finite"),
        ({"rate_hz": 3e9}, "rate_hz", ">= 1 ns"),
        ({"burst_length": 0.5}, "burst_length", ">= 1"),
        ({"delay_ms": float("inf")}, "delay_ms", "finite"),
        ({"delay_ms": 1e13}, "delay_ms", "<="),
        ({"rate_hz": 10_000.0}, "delay_ms", "delay beyond the buffer"),  # 1460 in flight
        ({"width": 0}, "width", ">= 1"),
        ({"width": max_width() + 1}, "width", f"<= {max_width()}"),
        ({"width": -1}, "width", "integer"),
    ],
)
def test_bad_parameters_refused_naming_the_field(changes, field, words) -> None:
    base = {**PAPER, "loss": 0.005, "burst_length": 1.0, "width": 4}
    params = ModelParams(**{**base, **changes})
    with pytest.raises(ParameterError, match=field) as info:
        Channel(params, seed=1)
    assert info.value.field == field and words in str(info.value)
    assert isinstance(info.value, ValueError)
    if field != "width" and "buffer" not in words:  # the packet face refuses the same
        with pytest.raises(ParameterError, match=field):
            PacketModel(params, seed=1)
        with pytest.raises(ParameterError, match=field):
            check_params(params)


def test_packet_face_has_no_flight_buffer_limit() -> None:
    # the packet face holds no vectors in flight: a fast rate with a long delay is fine
    check_params(ModelParams(10_000, 140, 2, 0.0))
    PacketModel(ModelParams(10_000, 140, 2, 0.0), seed=1)


def test_refused_set_params_changes_nothing() -> None:
    params = ModelParams(50, 140, 2, 0.0, 1.0, width=1)
    ch = Channel(params, seed=3)
    ref = Channel(params, seed=3)
    for k in range(50):
        ch.step(k * 20 * MS, 20 * MS, [k])
        ref.step(k * 20 * MS, 20 * MS, [k])
    assert ch.in_flight > 0
    with pytest.raises(ParameterError, match="delay_ms: must be >= 0"):
        ch.set_params(ModelParams(50, -5, 0, 0.0, 1.0, width=1))
    with pytest.raises(ParameterError, match="width"):
        ch.set_params(ModelParams(50, 140, 2, 0.0, 1.0, width=2))
    # vectors in flight + what the new parameters can add must fit the buffer
    fast = ModelParams(6_980, 146, 0, 0.0, 1.0, width=1)  # floor(146 ms / P) + 3 = 1022
    check_params(fast)  # alone it fits
    with pytest.raises(ParameterError, match="delay beyond the buffer") as info:
        ch.set_params(fast)
    assert info.value.field == "delay_ms"
    for k in range(50, 100):
        a = ch.step(k * 20 * MS, 20 * MS, [k])
        b = ref.step(k * 20 * MS, 20 * MS, [k])
        assert (a.y[0], a.valid, a.age_s) == (b.y[0], b.valid, b.age_s)


def test_buffer_edge_never_overflows_with_non_decreasing_steps() -> None:
    period_ns = 142_926  # rate 1e9/P Hz: floor(146 ms / P) + 3 = 1024 = the whole buffer
    params = ModelParams(S / period_ns, 146, 0, 0.0, 1.0, width=1)
    check_params(params)
    with pytest.raises(ParameterError, match="buffer"):
        check_params(ModelParams(S / (period_ns - 200), 146, 0, 0.0, 1.0, width=1))
    ch = Channel(params, seed=1)
    rng = np.random.default_rng(2)
    t, most = 0, 0
    for _ in range(1_100):  # a sample on every tick, zero-length steps: the most in flight
        ch.step(t, 0, [t])
        most = max(most, ch.in_flight)
        t += period_ns
    assert most == 146 * MS // period_ns + 1  # every tick of the last 146 ms
    for _ in range(30_000):  # on the ticks, between them, with gaps and long steps
        h = int(rng.choice([0, period_ns // 2, period_ns, 3 * period_ns]))
        ch.step(t, h, [t])  # raises FmuError on TW_LINK_E_OVERFLOW
        most = max(most, ch.in_flight)
        t += int(rng.choice([period_ns, 2 * period_ns, period_ns // 3], p=[0.9, 0.05, 0.05]))


def test_misuse_raises_never_crashes() -> None:
    ch = Channel(ModelParams(50, 140, 2, 0.0, 1.0, width=2), seed=1)
    with pytest.raises(ValueError, match="2 values"):
        ch.step(0, MS, [1.0])
    with pytest.raises(FmuError):
        ch.step(0, -MS, [1.0, 2.0])  # negative step
    with pytest.raises(ValueError, match="seed"):
        Channel(ModelParams(50, 140, 2, 0.0, 1.0, width=2), seed=-1)
    packet = PacketModel(ModelParams(50, 140, 2, 0.0), seed=1)
    with pytest.raises(ValueError, match="lost"):
        packet.accept(1, 0, 0, None)
    # every pending slot taken by samples for distinct future ticks: refused, not overflowed
    for k in range(capacity()):
        packet.offer(k, (k + 1) * 20 * MS)
    assert packet.pending == capacity()
    with pytest.raises(FmuError, match="pending"):
        packet.offer(capacity(), (capacity() + 1) * 20 * MS)
    packet.offer(capacity(), 20 * MS)  # a sample for a tick already waiting is fine (thinned)
    sent = packet.advance((capacity() + 1) * 20 * MS)
    assert [tx.seq for tx in sent] == [capacity(), *range(1, capacity())]
    assert packet.stats().thinned == 1


def test_packet_stats_snapshot() -> None:
    packet = PacketModel(ModelParams(50, 140, 2, 0.05, 4.0), seed=91)
    empty = packet.stats()
    assert empty.delay_mean_ms is None and empty.delay_std_ms is None
    assert empty.mean_burst_length is None and empty.hist_lo_ms == 134.0
    assert len(empty.histogram) == 12 and empty.hist_bin_ms == HISTOGRAM_BIN_MS
    for k in range(2000):
        packet.offer(k, k * 20 * MS)
        packet.advance(k * 20 * MS)
    st = packet.stats()
    assert st.sent == 2000 and sum(st.histogram) == 2000 and st.lost > 0
    assert st.mean_burst_length == pytest.approx(st.lost / st.loss_bursts)
    assert packet.params == ModelParams(50, 140, 2, 0.05, 4.0)


# --- the build helper ------------------------------------------------------------------------


GOOD_C = "int tw_answer(void) { return 42; }\n"


def test_build_error_when_compiler_missing(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv(cbuild.BUILD_DIR_ENV, str(tmp_path / "build"))
    monkeypatch.setenv(cbuild.COMPILER_ENV, "telewalk-no-such-compiler")
    src = tmp_path / "good.c"
    src.write_text(GOOD_C)
    with pytest.raises(BuildError, match="telewalk-no-such-compiler"):
        cbuild.compile_shared("good", [src])


@pytest.mark.parametrize(
    ("source", "words"),
    [
        ("int broken(void) { return undeclared_name; }\n", "undeclared_name"),
        ("int warned(void) { int unused = 1; return 0; }\n", "unused"),  # -Werror
    ],
)
def test_build_error_carries_compiler_stderr(tmp_path: Path, monkeypatch, source, words) -> None:
    monkeypatch.setenv(cbuild.BUILD_DIR_ENV, str(tmp_path / "build"))
    src = tmp_path / "bad.c"
    src.write_text(source)
    with pytest.raises(BuildError) as info:
        cbuild.compile_shared("bad", [src])
    assert words in info.value.stderr and words in str(info.value)
    assert info.value.command[0] == cbuild.compiler()
    assert isinstance(info.value, FmuError)
    assert not list((tmp_path / "build").glob("*.so")) and not list(
        (tmp_path / "build").glob(".*.tmp")
    )  # no library, no temporary left behind


def test_build_is_cached_by_content(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv(cbuild.BUILD_DIR_ENV, str(tmp_path / "build"))
    inc = tmp_path / "inc"
    inc.mkdir()
    (inc / "answer.h").write_text("#define ANSWER 42\n")
    src = tmp_path / "answer.c"
    src.write_text('#include "answer.h"\nint tw_answer(void) { return ANSWER + EXTRA; }\n')
    first = cbuild.compile_shared("answer", [src], [inc], {"EXTRA": "0"})
    assert first.is_file() and first.parent == tmp_path / "build"
    assert cbuild.compile_shared("answer", [src], [inc], {"EXTRA": "0"}) == first
    other_define = cbuild.compile_shared("answer", [src], [inc], {"EXTRA": "1"})
    (inc / "answer.h").write_text("#define ANSWER 43\n")
    other_header = cbuild.compile_shared("answer", [src], [inc], {"EXTRA": "0"})
    assert len({first, other_define, other_header}) == 3
    assert ctypes.CDLL(str(other_header)).tw_answer() == 43


def test_two_processes_build_at_once(tmp_path: Path) -> None:
    src = tmp_path / "together.c"
    src.write_text(GOOD_C)
    code = textwrap.dedent(
        f"""
        import ctypes
        from pathlib import Path
        from fmus.cbuild import compile_shared
        path = compile_shared("together", [Path({str(src)!r})])
        assert ctypes.CDLL(str(path)).tw_answer() == 42
        print(path)
        """
    )
    env = {**os.environ, cbuild.BUILD_DIR_ENV: str(tmp_path / "build")}
    root = Path(__file__).resolve().parents[1]
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env=env,
            cwd=root,
        )
        for _ in range(2)
    ]
    results = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), results
    paths = {out.decode().strip() for out, _ in results}
    assert len(paths) == 1
    assert len(list((tmp_path / "build").iterdir())) == 1  # the library, no temporaries
