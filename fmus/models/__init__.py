"""The FMUs telewalk builds, one module per model: its variables and its C sources.

Each module defines ``SPEC``, the model's :class:`~fmus.description.ModelSpec`;
:data:`MODELS` registers them by identifier.
"""

from __future__ import annotations

from fmus.description import ModelSpec
from fmus.models import channel, master_admittance, person, slave_admittance

MODELS: dict[str, ModelSpec] = {
    m.SPEC.identifier: m.SPEC for m in (master_admittance, slave_admittance, channel, person)
}
