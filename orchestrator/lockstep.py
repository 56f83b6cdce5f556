"""The lockstep co-simulation master's bookkeeping (DESIGN.md §2).

The orchestrator grants step k, then waits until every site has reported
*done* for step k **and** every message those reports count has reached the
recorder; only then is step k complete, written to the recording in a
canonical order, and step k + 1 granted. Zenoh does not order messages across
keys, so completeness is decided from the counts, never from arrival order.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Sequence

from sides.bus import keys
from sides.bus.messages import Done, Message

Recorded = tuple[str, Message, bytes]


class StepCollector:
    """Messages received from the sites, held until the step that counts them is complete."""

    def __init__(self, sites: Sequence[str]) -> None:
        self.sites = tuple(sites)
        self._received: dict[str, dict[int, Recorded]] = defaultdict(dict)
        self._consumed: dict[str, int] = defaultdict(int)
        self._dones: dict[int, dict[str, Recorded]] = defaultdict(dict)
        self._taken = 0  # steps below this one have been taken
        #: Messages refused by the collector itself (duplicates, a done from the wrong key).
        self.refused: Counter[str] = Counter()

    def add(self, suffix: str, msg: Message, data: bytes) -> None:
        """Hold a valid message received on ``suffix``."""
        if isinstance(msg, Done):
            held = self._dones.get(msg.step, {})
            if (
                suffix != keys.done(msg.site)
                or msg.site not in self.sites
                or msg.site in held
                or msg.step < self._taken
            ):
                self.refused[suffix] += 1  # wrong key, unknown site, repeated or late report
                return
            self._dones[msg.step][msg.site] = (suffix, msg, data)
            return
        store = self._received[suffix]
        if msg.seq in store or msg.seq < self._consumed[suffix]:
            self.refused[suffix] += 1  # a repeated sequence number
            return
        store[msg.seq] = (suffix, msg, data)

    def all_done(self, k: int) -> bool:
        """Whether every site has reported step k (the condition to grant step k + 1)."""
        return len(self._dones.get(k, {})) == len(self.sites)

    def sites_done(self, k: int, sites: Sequence[str]) -> bool:
        """Whether every one of ``sites`` has reported step k."""
        dones = self._dones.get(k, {})
        return all(site in dones for site in sites)

    def done_sites(self, k: int) -> list[str]:
        """The sites that have reported step k."""
        return sorted(self._dones.get(k, {}))

    def missing(self, k: int) -> list[str]:
        """What step k still waits for, in words (empty when it is complete)."""
        dones = self._dones.get(k, {})
        out = [f"done of {site}" for site in self.sites if site not in dones]
        for _, done, _ in dones.values():
            assert isinstance(done, Done)
            for suffix, n in done.counts.items():
                first = self._consumed[suffix]
                have = sum(1 for s in range(first, first + n) if s in self._received[suffix])
                if have < n:
                    out.append(f"{n - have} of {n} messages on {suffix}")
        return out

    def complete(self, k: int) -> bool:
        """Whether every site reported step k and every message it counts has arrived."""
        return not self.missing(k)

    def take(self, k: int) -> list[Recorded]:
        """The messages of a complete step k, in canonical order (topic, sequence number)."""
        return self._take(self._dones.pop(k), k, complete=True)

    def take_available(self, k: int) -> list[Recorded]:
        """What has arrived of step k, complete or not, in canonical order.

        For a run that failed: the reports of step k that came and the messages they
        count that arrived are taken (the missing ones are skipped, their sequence
        numbers consumed), so that nothing received is left out of the recording.
        """
        return self._take(self._dones.pop(k, {}), k, complete=False)

    def _take(self, dones: dict[str, Recorded], k: int, *, complete: bool) -> list[Recorded]:
        """Step k's reports and the messages they count (all of them if ``complete``, else
        those that arrived), their sequence numbers consumed, in canonical order."""
        self._taken = max(self._taken, k + 1)
        out: list[Recorded] = []
        for _, done, _ in dones.values():
            assert isinstance(done, Done)
            for suffix, n in done.counts.items():
                first = self._consumed[suffix]
                store = self._received[suffix]
                seqs = range(first, first + n)
                out.extend(store.pop(s) for s in seqs if complete or s in store)
                self._consumed[suffix] = first + n
        out.extend(dones.values())
        out.sort(key=lambda r: (r[0], r[1].seq))
        return out

    def take_leftovers(self) -> list[Recorded]:
        """Every message still held (no report counted it, or its step never completed)."""
        out = [r for store in self._received.values() for r in store.values()]
        out += [r for dones in self._dones.values() for r in dones.values()]
        self._received.clear()
        self._dones.clear()
        out.sort(key=lambda r: (r[0], r[1].seq))
        return out

    def unaccounted(self) -> int:
        """Valid messages no done report counted (left over at the end of a run)."""
        return sum(len(store) for store in self._received.values())
