"""Channel: the intercontinental link as a vector channel (DESIGN.md §5, paper Sec. V-A).

A vector u of ``WIDTH`` doubles goes in at every communication step; out comes
the newest vector that has arrived over the link, held through losses and
gaps, with a ``valid`` flag (false until the first arrival) and the ``age_s``
of the data. Underneath is the one C link model the network site runs on
every message (fmus/c/link/tw_link.c): samples thinned to ``rate_hz``, each
sent sample delayed by ``delay_ms`` plus a normal jitter of ``jitter_ms``
truncated at ±3σ, lost with long-run probability ``loss`` in bursts of mean
length ``burst_length`` (Gilbert–Elliott; 1 = independent), and a vector
older than the newest delivered one dropped as stale — seeded, so a run
repeats bit for bit. Defaults: the paper's link, about 280 ms round trip at
50 Hz.
"""

from __future__ import annotations

from fmus.description import TIME, ModelSpec, Variable

#: Doubles carried per step (one wrench or one pose as 6 axes; wire what you need).
WIDTH = 6
DEFAULT_RATE_HZ = 50.0
DEFAULT_DELAY_MS = 140.0
DEFAULT_JITTER_MS = 2.0
DEFAULT_STEP_S = 0.001


def _param(name: str, start: float, unit: str | None, text: str) -> Variable:
    return Variable(
        name=name,
        causality="parameter",
        variability="tunable",
        start=start,
        unit=unit,
        description=text,
    )


SPEC = ModelSpec(
    identifier="Channel",
    description=(
        "Intercontinental link (Evrard et al., Sec. V-A) as a vector channel: rate thinning, "
        "delay with truncated-normal jitter, Gilbert-Elliott loss, stale policy; seeded"
    ),
    variables=(
        TIME,
        _param("rate_hz", DEFAULT_RATE_HZ, "Hz", "Sample rate of the link, > 0"),
        _param("delay_ms", DEFAULT_DELAY_MS, "ms", "Mean one-way delay in ms, >= 0"),
        _param(
            "jitter_ms",
            DEFAULT_JITTER_MS,
            "ms",
            "Standard deviation of the delay in ms (normal truncated at 3 sigma); "
            "delay_ms - 3 jitter_ms >= 0",
        ),
        _param("loss", 0.0, None, "Long-run loss probability, in [0, 1)"),
        _param("burst_length", 1.0, None, "Mean length of a loss burst, >= 1 (1 = independent)"),
        Variable(
            name="seed",
            type="Int32",
            causality="parameter",
            variability="fixed",
            start=0,
            description="Seed of the link's random streams (same seed, same run)",
        ),
        *(
            Variable(
                name=f"u_{i + 1}",
                causality="input",
                variability="continuous",
                start=0.0,
                description=f"Sent vector, element {i + 1}",
            )
            for i in range(WIDTH)
        ),
        *(
            Variable(
                name=f"y_{i + 1}",
                causality="output",
                variability="discrete",
                description=f"Newest delivered vector (held on loss), element {i + 1}",
            )
            for i in range(WIDTH)
        ),
        Variable(
            name="valid",
            type="Boolean",
            causality="output",
            variability="discrete",
            description="True once a vector has been delivered",
        ),
        Variable(
            name="age_s",
            causality="output",
            variability="continuous",
            unit="s",
            description="Age of the delivered vector: now minus the time it was sent",
        ),
    ),
    default_step_s=DEFAULT_STEP_S,
    default_stop_s=10.0,
    sources=("models/channel.c", "link/tw_link.c"),
)
