"""MuJoCo objects by name, with an error that says which model lacks which object (both sites
look their models' joints, sites, bodies, sensors and keyframes up this way)."""

from __future__ import annotations

import mujoco


def object_id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str, source: str = "") -> int:
    """The id of the MuJoCo object ``name`` of type ``kind``; a KeyError naming the object
    and ``source`` (the model file, if given) when there is none."""
    index = mujoco.mj_name2id(model, kind, name)
    if index < 0:
        where = f"{source}: " if source else ""
        raise KeyError(f"{where}no {kind.name} named {name!r} in the model")
    return int(index)
