"""The sites' MuJoCo models in Foxglove's 3D panel: scene entities from their geoms.

For each site whose model the recording can replay (:mod:`orchestrator.replay`: the robot's
``qpos``, the device's arms and base), the recorder writes

- ``viz/<site>/scene`` (``foxglove.SceneUpdate``), once, with the site's first telemetry
  sample: one entity per body that has geoms, in that body's frame ``<site>/<body>``
  (``frame_locked``, so it follows the frame), its geoms as primitives — box → cube,
  sphere → sphere, ellipsoid → a sphere scaled per axis, cylinder → cylinder, capsule → a
  cylinder and a sphere at each end, mesh → a triangle list of the mesh's vertices and faces
  (a mesh with more than :data:`MAX_MESH_TRIANGLES` triangles: its bounding box, so that one
  message stays small), planes (the floor) left out, Foxglove drawing its own grid; colours
  as MuJoCo draws them (the material's unless the geom sets its own rgba);
- ``viz/<site>/tf_bodies`` (``foxglove.FrameTransforms``), with every telemetry sample: every
  body's pose in the site's world frame, from ``mj_kinematics`` at the sample's ``qpos``.

The robot's world frame is the recorder's :data:`~orchestrator.recorder.SLAVE_WORLD`, the
one ``viz/tf`` already hangs the hands and the body from; the device's is
:data:`MASTER_WORLD`, the master site's own world (its base moves in it). The two are not
joined: a 3D panel shows one site at a time, its display frame set to that site's world.

Everything written derives from recorded messages and the models alone, so a lockstep
recording stays deterministic. The cost per sample is one ``mj_kinematics`` on the site's
one ``MjData`` and a list of transforms; the scene is built once, when the run starts.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt
import pydantic_core

from orchestrator.recorder import SLAVE_WORLD, FoxgloveView, foxglove_time
from orchestrator.replay import REPLAYED_DEVICE, REPLAYED_ROBOT, master_qpos_of, robot_qpos_of
from sides.bus import keys
from sides.bus.messages import Message, Telemetry
from sides.master.device import default_mhi
from sides.slave.robot import HumanoidModel

log = logging.getLogger(__name__)

#: The master site's world frame in Foxglove: the device's base moves in it.
MASTER_WORLD = "master_world"
#: A mesh with more triangles than this is shown as its bounding box: a triangle costs at most
#: 100 bytes of JSON, so this keeps one mesh under about 0.5 MB in the scene message.
MAX_MESH_TRIANGLES = 5000
#: MuJoCo's default geom colour: a geom with it takes its material's colour (as MuJoCo draws).
MUJOCO_DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)
#: Geom groups MuJoCo's viewer shows by default; geoms of other groups are left out.
VISIBLE_GEOM_GROUPS = range(3)
#: Primitive sizes in Foxglove are full extents, MuJoCo's are half sizes and radii.
DIAMETER_PER_RADIUS = 2.0
#: Foxglove's cylinder: its faces' diameters relative to its bounding box (a plain cylinder).
CYLINDER_FACE_SCALE = 1.0
#: The bodies' poses are rounded to this many decimals: 1 µm, and 1e-6 of a quaternion (about
#: 2 µrad), far below what a 3D panel shows; their recording compresses about 3.5 times
#: smaller than at full precision (digits past these are noise to zstd).
POSE_DECIMALS = 6
#: An entity's lifetime: zero keeps it until it is replaced.
FOREVER = {"sec": 0, "nsec": 0}
#: A scene entity's lists of primitives (those geoms give: cubes, spheres, cylinders, triangles).
_PRIMITIVE_KINDS = (
    "arrows",
    "cubes",
    "spheres",
    "cylinders",
    "lines",
    "triangles",
    "texts",
    "models",
)

#: Telemetry values → the model's ``qpos`` (None: the sample cannot be shown).
QposOf = Callable[[Mapping[str, Any]], npt.NDArray[np.float64] | None]


def body_frame(site: str, model: mujoco.MjModel, body_id: int, world_frame: str) -> str:
    """The Foxglove frame of a body: ``<site>/<body name>`` (the world body: ``world_frame``)."""
    if body_id == 0:
        return world_frame
    name = model.body(body_id).name or f"body{body_id}"
    return f"{site}/{name}"


def _vector(v: Any) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _pose(pos: Any, quat_wxyz: Any) -> dict[str, Any]:
    """A Foxglove pose of a MuJoCo position and (w, x, y, z) quaternion."""
    w, x, y, z = (float(c) for c in quat_wxyz)
    return {"position": _vector(pos), "orientation": {"x": x, "y": y, "z": z, "w": w}}


def geom_color(model: mujoco.MjModel, geom_id: int) -> dict[str, float]:
    """The geom's colour as MuJoCo draws it: its own rgba when set, else its material's."""
    rgba = model.geom_rgba[geom_id]
    matid = int(model.geom_matid[geom_id])
    if matid >= 0 and np.allclose(rgba, MUJOCO_DEFAULT_RGBA):
        rgba = model.mat_rgba[matid]
    r, g, b, a = (float(c) for c in rgba)
    return {"r": r, "g": g, "b": b, "a": a}


def _scaled(size: Any, pose: dict[str, Any], color: dict[str, float]) -> dict[str, Any]:
    """A cube or sphere of full extents ``size`` (m) at ``pose``."""
    return {"pose": pose, "size": _vector(size), "color": color}


def _cylinder(
    radius_m: float, length_m: float, pose: dict[str, Any], color: dict[str, float]
) -> dict[str, Any]:
    diameter_m = DIAMETER_PER_RADIUS * radius_m
    return {
        "pose": pose,
        "size": {"x": diameter_m, "y": diameter_m, "z": length_m},
        "bottom_scale": CYLINDER_FACE_SCALE,
        "top_scale": CYLINDER_FACE_SCALE,
        "color": color,
    }


def _mesh_triangles(
    model: mujoco.MjModel,
    geom_id: int,
    pose: dict[str, Any],
    color: dict[str, float],
    max_triangles: int,
) -> dict[str, Any] | None:
    """The mesh geom's triangle list (its vertices, its faces as indices), or None when it
    has more than ``max_triangles`` triangles."""
    mesh_id = int(model.geom_dataid[geom_id])
    face_adr, face_num = int(model.mesh_faceadr[mesh_id]), int(model.mesh_facenum[mesh_id])
    if face_num > max_triangles:
        return None
    vert_adr, vert_num = int(model.mesh_vertadr[mesh_id]), int(model.mesh_vertnum[mesh_id])
    vertices = model.mesh_vert[vert_adr : vert_adr + vert_num]
    faces = model.mesh_face[face_adr : face_adr + face_num]
    return {
        "pose": pose,
        "points": [{"x": x, "y": y, "z": z} for x, y, z in vertices.tolist()],
        "color": color,
        "colors": [],
        "indices": faces.reshape(-1).tolist(),
    }


def _bounding_box(model: mujoco.MjModel, geom_id: int, color: dict[str, float]) -> dict[str, Any]:
    """The geom's bounding box (MuJoCo's ``geom_aabb``, in the geom's frame) as a cube in
    its body's frame."""
    center, half = model.geom_aabb[geom_id][:3], model.geom_aabb[geom_id][3:]
    offset = np.zeros(3)
    mujoco.mju_rotVecQuat(offset, center, model.geom_quat[geom_id])
    pose = _pose(model.geom_pos[geom_id] + offset, model.geom_quat[geom_id])
    return _scaled(DIAMETER_PER_RADIUS * half, pose, color)


def geom_primitives(
    model: mujoco.MjModel, geom_id: int, max_mesh_triangles: int = MAX_MESH_TRIANGLES
) -> dict[str, list[dict[str, Any]]]:
    """The Foxglove primitives of one geom, in its body's frame, by entity field (``cubes``,
    ``spheres``, ``cylinders``, ``triangles``); empty for a plane, a height field or an SDF.

    A mesh of more than ``max_mesh_triangles`` triangles gives its bounding box."""
    kind = mujoco.mjtGeom(int(model.geom_type[geom_id]))
    size = model.geom_size[geom_id]
    pos, quat = model.geom_pos[geom_id], model.geom_quat[geom_id]
    pose = _pose(pos, quat)
    color = geom_color(model, geom_id)
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return {"cubes": [_scaled(DIAMETER_PER_RADIUS * size, pose, color)]}
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return {"spheres": [_scaled(DIAMETER_PER_RADIUS * size[[0, 0, 0]], pose, color)]}
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return {"spheres": [_scaled(DIAMETER_PER_RADIUS * size, pose, color)]}
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return {"cylinders": [_cylinder(size[0], DIAMETER_PER_RADIUS * size[1], pose, color)]}
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        radius_m, half_length_m = float(size[0]), float(size[1])
        ends = []
        for sign in (-1.0, 1.0):
            end = np.zeros(3)
            mujoco.mju_rotVecQuat(end, np.array([0.0, 0.0, sign * half_length_m]), quat)
            diameter = DIAMETER_PER_RADIUS * radius_m
            ends.append(_scaled((diameter,) * 3, _pose(pos + end, quat), color))
        cylinder = _cylinder(radius_m, DIAMETER_PER_RADIUS * half_length_m, pose, color)
        return {"cylinders": [cylinder], "spheres": ends}
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        triangles = _mesh_triangles(model, geom_id, pose, color, max_mesh_triangles)
        if triangles is not None:
            return {"triangles": [triangles]}
        log.info(
            "geom %d's mesh has more than %d triangles: shown as its bounding box",
            geom_id,
            max_mesh_triangles,
        )
        return {"cubes": [_bounding_box(model, geom_id, color)]}
    return {}


def body_entities(
    model: mujoco.MjModel,
    site: str,
    world_frame: str,
    max_mesh_triangles: int = MAX_MESH_TRIANGLES,
) -> list[dict[str, Any]]:
    """One scene entity per body with visible geoms, in the body's frame, frame locked; the
    ``timestamp`` is left for the update that sends them."""
    entities = []
    for body_id in range(model.nbody):
        fields: dict[str, list[dict[str, Any]]] = {k: [] for k in _PRIMITIVE_KINDS}
        first = int(model.body_geomadr[body_id])
        for geom_id in range(first, first + int(model.body_geomnum[body_id])):
            if int(model.geom_group[geom_id]) not in VISIBLE_GEOM_GROUPS:
                continue
            for kind, primitives in geom_primitives(model, geom_id, max_mesh_triangles).items():
                fields[kind].extend(primitives)
        if not any(fields.values()):
            continue
        frame = body_frame(site, model, body_id, world_frame)
        entity: dict[str, Any] = {
            "frame_id": frame,
            "id": frame,
            "lifetime": FOREVER,
            "frame_locked": True,
            "metadata": [{"key": "body", "value": model.body(body_id).name}],
            **fields,
        }
        entities.append(entity)
    return entities


class SiteScene:
    """One site's model in Foxglove: its scene once, its bodies' frames with every sample.

    A :class:`~orchestrator.recorder.ViewSource` of the recorder. ``qpos_of`` turns a sample
    of ``<site>/telemetry`` into the model's ``qpos`` (None: not shown). The scene's entities
    are built here, once; a sample costs one ``mj_kinematics`` on the site's one ``MjData``.
    """

    def __init__(self, site: str, model: mujoco.MjModel, world_frame: str, qpos_of: QposOf) -> None:
        self.site = site
        self.model = model
        self.world_frame = world_frame
        self.telemetry_topic = keys.telemetry(site)
        self.scene_topic = f"viz/{site}/scene"
        self.tf_topic = f"viz/{site}/tf_bodies"
        self.entities = body_entities(model, site, world_frame)
        self._qpos_of = qpos_of
        self._data = mujoco.MjData(model)
        self._frames = [
            body_frame(site, model, body_id, world_frame) for body_id in range(1, model.nbody)
        ]
        self._scene_sent = False

    def views(self, topic: str, msg: Message) -> list[FoxgloveView]:
        """The scene (with the first sample shown) and the bodies' frames of a telemetry
        sample of this site; nothing for any other message."""
        if topic != self.telemetry_topic or not isinstance(msg, Telemetry):
            return []
        qpos = self._qpos_of(msg.values)
        if qpos is None:  # (its values are finite: a Telemetry message holds no other)
            return []
        views: list[FoxgloveView] = []
        if not self._scene_sent:
            self._scene_sent = True
            scene = pydantic_core.to_json(self.scene_update(msg.t_ns))
            views.append((self.scene_topic, "foxglove.SceneUpdate", scene))
        # Encoded in Rust: ``json.dumps`` took about four times as long, most of a sample's cost.
        transforms = pydantic_core.to_json({"transforms": self.body_transforms(msg.t_ns, qpos)})
        views.append((self.tf_topic, "foxglove.FrameTransforms", transforms))
        return views

    def scene_update(self, t_ns: int) -> dict[str, Any]:
        """The ``foxglove.SceneUpdate`` of every body's entity, stamped ``t_ns``."""
        stamp = foxglove_time(t_ns)
        return {
            "deletions": [],
            "entities": [{"timestamp": stamp, **entity} for entity in self.entities],
        }

    def body_transforms(self, t_ns: int, qpos: npt.NDArray[np.float64]) -> list[dict[str, Any]]:
        """Every body's pose in the site's world frame at ``qpos`` (``mj_kinematics``), to
        :data:`POSE_DECIMALS` decimals."""
        data = self._data
        data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, data)
        stamp = foxglove_time(t_ns)
        world = self.world_frame
        return [
            {
                "timestamp": stamp,
                "parent_frame_id": world,
                "child_frame_id": frame,
                "translation": {"x": px, "y": py, "z": pz},
                "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
            }
            for frame, (px, py, pz), (qw, qx, qy, qz) in zip(
                self._frames,
                np.round(data.xpos[1:], POSE_DECIMALS).tolist(),
                np.round(data.xquat[1:], POSE_DECIMALS).tolist(),
                strict=True,
            )
        ]


def robot_scene() -> SiteScene:
    """The HRP-2's scene (frames ``slave/<body>`` in :data:`SLAVE_WORLD`), from its ``qpos``."""
    model = HumanoidModel().model
    nq = int(model.nq)
    return SiteScene("slave", model, SLAVE_WORLD, lambda values: robot_qpos_of(values, nq))


def device_scene() -> SiteScene:
    """The MHI's scene (frames ``master/<body>`` in :data:`MASTER_WORLD`), from its arms'
    joints and base; the joints it does not record at the home keyframe."""
    mhi = default_mhi()
    qpos0 = mhi.make_data().qpos.copy()
    return SiteScene(
        "master", mhi.model, MASTER_WORLD, lambda values: master_qpos_of(mhi, values, qpos0)
    )


def site_scenes(robot: str, device: str) -> list[SiteScene]:
    """The scenes of a scenario's robot and device (``slave.robot``, ``master.device``) that
    have a model the recording replays; none for the others (the 1-DOF examples)."""
    scenes = []
    if robot == REPLAYED_ROBOT:
        scenes.append(robot_scene())
    if device == REPLAYED_DEVICE:
        scenes.append(device_scene())
    return scenes
