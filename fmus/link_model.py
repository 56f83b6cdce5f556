"""ctypes binding of the C link model ``fmus/c/link/tw_link.c`` (DESIGN.md §5).

One model, two faces (the model itself is stated in ``fmus/c/link/tw_link.h``):

- :class:`PacketModel`, the **packet face** (:mod:`fmus.link_packet`):
  ``offer(seq, t_sample_ns)``, then ``advance(t_ns)`` returns the transmissions of the sender
  ticks T_n <= t_ns: each lost, or due at t_send + max(0, round(1e6·(d + σ·z))) ns with
  z ~ N(0, 1) truncated at ±3; ``accept`` applies the order policy. Sides/network wraps it as
  ``PacketLink``.
- :class:`Channel`, the **vector channel face** FMI tools use (:mod:`fmus.link_channel`):
  ``step(t_ns, h_ns, u)`` with a vector of N doubles returns the delayed vector (held through
  losses), a valid flag and the age of the data. It makes the same decisions as a
  :class:`PacketModel` with the same seed fed the same samples.

Both take :class:`ModelParams` and report :class:`ModelStats` (:mod:`fmus.link_values`). The
shared library, its structs and signatures are :mod:`fmus.link_binding`; it is compiled from
the C sources on first use through :func:`fmus.cbuild.compile_shared` (cached; nothing binary
is committed). Seeds are unsigned 64-bit integers; times are integer nanoseconds.
"""

from __future__ import annotations

from fmus.link_binding import capacity, library, max_width
from fmus.link_channel import Channel, ChannelOutput, ChannelRun
from fmus.link_packet import PacketModel
from fmus.link_values import ModelParams, ModelStats, Tx, check_params

__all__ = [
    "Channel",
    "ChannelOutput",
    "ChannelRun",
    "ModelParams",
    "ModelStats",
    "PacketModel",
    "Tx",
    "capacity",
    "check_params",
    "library",
    "max_width",
]
