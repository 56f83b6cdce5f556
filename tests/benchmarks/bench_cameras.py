"""The head cameras' work, part by part, and whether each part lets the control loop run.

    .venv/bin/python tests/benchmarks/bench_cameras.py [--repeats N]

A control loop and a worker thread share one interpreter: the loop computes only while the
worker does not hold the GIL. Here a pure-Python thread counts as fast as it can (the control
loop's stand-in) while the main thread runs each part of the cameras' work; the table gives
each part's wall time and how far the counter got meanwhile. A part that holds the GIL
throughout lets it get nowhere (the sort of a long list, C code that never releases it, is
that reference); a part that releases it lets it count at a rate near the one it has with
nobody else in the interpreter (less by what the other processes on the machine and the
renderer's own threads take of the CPUs). Parts shorter than the interpreter's switch
interval (0.5 ms in the sites) cannot show either: the counter's thread is not woken in time.

The last table is the control thread's share of a camera tick as the robot site does it now
(:class:`~sides.slave.head_cameras.HeadCameras`: copy the configuration, queue it) against
the work the worker takes off it (both eyes rendered and encoded).
"""

from __future__ import annotations

import argparse
import base64
import io
import os
import sys
import threading
import time
from collections.abc import Callable

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo's import

import mujoco
import numpy as np
from PIL import Image
from rich.console import Console
from rich.table import Table

from sides.cameras import FrameWorker, jpeg_base64
from sides.runtime.process import GIL_SWITCH_INTERVAL_S
from sides.slave.head_cameras import EYES, Capture, MujocoEyes
from sides.slave.robot import HumanoidModel

WIDTH, HEIGHT = 320, 240
#: The reference that holds the GIL: sorting this many floats (C code, no release).
SORT_SIZE = 2_000_000
#: Pause between two measured calls, s (the counter's thread gets the interpreter back).
PAUSE_S = 0.01
MS_PER_S = 1e3


class Counter:
    """A pure-Python thread counting as fast as it can: the control loop's stand-in."""

    def __init__(self) -> None:
        self.count = 0
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop:
            self.count += 1

    def __enter__(self) -> Counter:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop = True
        self._thread.join()


def measure(counter: Counter, call: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median wall time of ``call`` (ms) and the counter's median rate meanwhile (1/s)."""
    walls, rates = [], []
    for _ in range(repeats):
        time.sleep(PAUSE_S)
        began, counted = time.perf_counter(), counter.count
        call()
        wall = time.perf_counter() - began
        walls.append(wall)
        rates.append((counter.count - counted) / wall)
    return float(np.median(walls)) * MS_PER_S, float(np.median(rates))


def gil_table(repeats: int) -> Table:
    model = HumanoidModel().model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = mujoco.Renderer(model, HEIGHT, WIDTH)
    renderer.update_scene(data, camera=EYES[0][1])
    pixels = renderer.render()
    big = np.tile(pixels, (10, 10, 1))  # a JPEG long enough to show what the codec does
    small_jpeg = base64.b64decode(jpeg_base64(pixels))
    big_jpeg = base64.b64decode(jpeg_base64(big))
    floats = np.random.default_rng(1).random(SORT_SIZE).tolist()

    def encode(image: np.ndarray) -> Callable[[], object]:
        return lambda: Image.fromarray(image).save(io.BytesIO(), format="JPEG", quality=80)

    def decode(jpeg: bytes) -> Callable[[], object]:
        return lambda: np.asarray(Image.open(io.BytesIO(jpeg)).convert("RGB"))

    def kinematics() -> None:
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_camlight(model, data)

    parts: list[tuple[str, Callable[[], object]]] = [
        ("reference: sorted() of 2 M floats (holds the GIL)", lambda: sorted(floats)),
        ("mj_kinematics + mj_comPos + mj_camlight", kinematics),
        ("Renderer.update_scene", lambda: renderer.update_scene(data, camera=EYES[0][1])),
        (f"Renderer.render {WIDTH}×{HEIGHT}", renderer.render),
        (f"PIL JPEG encode {WIDTH}×{HEIGHT}", encode(pixels)),
        (f"PIL JPEG encode {big.shape[1]}×{big.shape[0]}", encode(big)),
        (f"PIL JPEG decode {WIDTH}×{HEIGHT}", decode(small_jpeg)),
        (f"PIL JPEG decode {big.shape[1]}×{big.shape[0]}", decode(big_jpeg)),
    ]
    table = Table(title="does it let the control loop run? (a Python thread counting meanwhile)")
    for name in ("part", "ms", "counter, 1/s", "of the counter alone"):
        table.add_column(name, justify="left" if name == "part" else "right")
    with Counter() as counter:
        alone_ms, alone = measure(counter, lambda: time.sleep(PAUSE_S), repeats)
        table.add_row(
            "nothing (the counter alone: a sleep)", f"{alone_ms:.2f}", f"{alone:.3g}", "1.00"
        )
        for name, call in parts:
            ms, rate = measure(counter, call, repeats)
            table.add_row(name, f"{ms:.2f}", f"{rate:.3g}", f"{rate / alone:.2f}")
    renderer.close()
    return table


def tick_table(repeats: int) -> Table:
    """The control thread's part of a camera tick, and the worker's."""
    model = HumanoidModel().model
    eyes = MujocoEyes(model)
    qpos = mujoco.MjData(model).qpos
    worker: FrameWorker[Capture, object] = FrameWorker(
        "bench-cameras", eyes.render, on_exit=eyes.close
    )
    capture_ms, render_ms = [], []
    for k in range(repeats):
        began = time.perf_counter()
        future = worker.submit(Capture(k, k, WIDTH, HEIGHT, qpos.copy()))
        capture_ms.append((time.perf_counter() - began) * MS_PER_S)
        began = time.perf_counter()
        future.result()
        render_ms.append((time.perf_counter() - began) * MS_PER_S)
    worker.close()
    table = Table(title="a camera tick: the control thread's part and the worker's (ms)")
    for name in ("", "p50", "p99", "max"):
        table.add_column(name, justify="left" if not name else "right")
    for name, values in (
        ("control thread: copy qpos, queue the capture", capture_ms[1:]),  # 1st: the thread
        ("worker: kinematics, both eyes rendered and encoded", render_ms[1:]),  # 1st: GL setup
    ):
        table.add_row(
            name, *(f"{np.percentile(values, q):.3f}" for q in (50, 99)), f"{max(values):.3f}"
        )
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15, help="calls measured per part")
    args = parser.parse_args()
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)  # as in the sites
    console = Console(width=140)
    with open("/proc/loadavg") as fh:
        console.print(f"load: {fh.read().strip()}")
    console.print(gil_table(args.repeats))
    console.print(tick_table(args.repeats))


if __name__ == "__main__":
    main()
