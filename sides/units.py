"""Time units of the bus (DESIGN.md §3: times are integer nanoseconds). numpy-free, so that
the site runtime can import it before the native thread pools are sized."""

from __future__ import annotations

NS_PER_S = 1_000_000_000
"""Nanoseconds per second."""
NS_PER_MS = 1_000_000
"""Nanoseconds per millisecond."""
