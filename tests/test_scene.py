"""The sites' models as Foxglove scene entities (orchestrator/scene.py), and their channels in a
recording (orchestrator/recorder.py)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
from mcap.reader import make_reader

from orchestrator.recorder import FOXGLOVE_SCHEMAS, SLAVE_WORLD, Recorder
from orchestrator.replay import MASTER_ARM_JOINTS, MASTER_BASE_POSE, ROBOT_QPOS
from orchestrator.scene import (
    MASTER_WORLD,
    SiteScene,
    body_entities,
    device_scene,
    robot_scene,
    site_scenes,
)
from sides.bus import keys
from sides.bus.messages import Message, Telemetry
from sides.master.device import default_mhi
from sides.slave.robot import HumanoidModel
from tests.conftest import ROOT, telewalk, write_scenario

MS = 1_000_000
H = 20 * MS
#: Rounding of the recorded poses (POSE_DECIMALS = 6) and float noise.
POSE_TOL = 2e-6
NEW_TOPICS = ("viz/slave/scene", "viz/slave/tf_bodies", "viz/master/scene", "viz/master/tf_bodies")
STANDING = ROOT / "scenarios" / "examples" / "mhi-hrp2-standing.yaml"

#: Every geom kind, a hidden geom, a material and an own colour, a body without geoms.
ALL_KINDS_XML = """
<mujoco>
  <asset>
    <material name="red" rgba="1 0 0 1"/>
    <mesh name="tetra" vertex="0 0 0  0.1 0 0  0 0.1 0  0 0 0.1" face="0 2 1 0 1 3 0 3 2 1 2 3"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="a" pos="0 0 1">
      <freejoint/>
      <geom name="box" type="box" size="0.1 0.2 0.3" material="red"/>
      <geom name="ball" type="sphere" size="0.05" pos="0.1 0 0" rgba="0 1 0 0.5" material="red"/>
      <geom name="egg" type="ellipsoid" size="0.1 0.2 0.3"/>
      <geom name="can" type="cylinder" size="0.04 0.1"/>
      <geom name="pill" type="capsule" size="0.02 0.15" pos="0 0 0.5" euler="90 0 0"/>
      <geom name="hidden" type="box" size="0.1 0.1 0.1" group="4"/>
    </body>
    <body name="b" pos="1 0 0">
      <joint type="hinge"/>
      <geom name="tet" type="mesh" mesh="tetra"/>
    </body>
    <body name="empty" pos="0 1 0"/>
  </worldbody>
</mujoco>
"""


def foxglove_quat(wxyz: Any) -> tuple[float, ...]:
    """MuJoCo's (w, x, y, z) in Foxglove's order (x, y, z, w)."""
    w, x, y, z = (float(c) for c in wxyz)
    return (x, y, z, w)


def xyz(d: dict[str, float]) -> tuple[float, ...]:
    return (d["x"], d["y"], d["z"])


def robot_values(k: int) -> dict[str, Any]:
    """A robot telemetry sample: half sitting, the waist moved and turned, the joints bent."""
    q = HumanoidModel().qpos_half_sitting.copy()
    q[:3] += (0.01 * k, -0.02, 0.0)
    turn = np.array([0.9, 0.1, -0.2, 0.3 + 0.01 * k])
    q[3:7] = turn / np.linalg.norm(turn)
    q[7:] += 0.1 * np.sin(np.arange(len(q) - 7) + k)
    return {ROBOT_QPOS: q.tolist(), "x": 0.5 * k}


def master_values(k: int) -> dict[str, Any]:
    """A device telemetry sample: the base moved and turned, the arms at home."""
    mhi = default_mhi()
    home = mhi.make_data().qpos
    values: dict[str, Any] = {MASTER_BASE_POSE: [0.3 + 0.01 * k, -0.2, 0.5]}
    for arm, name in MASTER_ARM_JOINTS.items():
        values[name] = (home[mhi.arms[arm].qpos_adr] + 0.01 * k).tolist()
    return values


def telemetry(site: str, k: int, values: dict[str, Any]) -> Telemetry:
    return Telemetry(t_ns=(k + 1) * H, seq=k, site=site, values=values)


# -- the scene of a model -------------------------------------------------------------------------


def test_every_geom_kind_becomes_its_primitives() -> None:
    model = mujoco.MjModel.from_xml_string(ALL_KINDS_XML)
    entities = {e["frame_id"]: e for e in body_entities(model, "test", "test_world")}
    assert set(entities) == {"test/a", "test/b"}  # the plane, the empty body: no entity
    a, b = entities["test/a"], entities["test/b"]
    assert a["frame_locked"] is True and a["id"] == "test/a"
    assert a["lifetime"] == {"sec": 0, "nsec": 0}
    [box] = a["cubes"]  # the hidden box (group 4) is left out
    assert xyz(box["size"]) == pytest.approx((0.2, 0.4, 0.6))
    assert box["color"] == {"r": 1.0, "g": 0.0, "b": 0.0, "a": 1.0}  # its material's
    ball, egg, *ends = a["spheres"]
    assert xyz(ball["size"]) == pytest.approx((0.1, 0.1, 0.1))
    assert ball["color"] == pytest.approx({"r": 0.0, "g": 1.0, "b": 0.0, "a": 0.5})  # its own
    assert xyz(egg["size"]) == pytest.approx((0.2, 0.4, 0.6))
    can, pill = a["cylinders"]
    assert xyz(can["size"]) == pytest.approx((0.08, 0.08, 0.2))
    assert (can["bottom_scale"], can["top_scale"]) == (1.0, 1.0)
    assert xyz(pill["size"]) == pytest.approx((0.04, 0.04, 0.3))
    # The capsule's axis (z) turned 90° about x lies along y: its end spheres at y = ±0.15.
    assert sorted(xyz(e["pose"]["position"]) for e in ends) == [
        pytest.approx((0.0, -0.15, 0.5)),
        pytest.approx((0.0, 0.15, 0.5)),
    ]
    assert all(xyz(e["size"]) == pytest.approx((0.04,) * 3) for e in ends)
    [tet] = b["triangles"]
    assert len(tet["points"]) == 4 and len(tet["indices"]) == 4 * 3
    assert set(tet["indices"]) == {0, 1, 2, 3}
    assert not b["cubes"]
    # A mesh of more triangles than allowed: its bounding box, holding its vertices.
    [bounding] = body_entities(model, "test", "test_world", max_mesh_triangles=3)[1]["cubes"]
    geom = model.geom("tet").id
    o = bounding["pose"]["orientation"]
    box_quat = np.array([o["w"], o["x"], o["y"], o["z"]])
    for vertex in model.mesh_vert:
        in_body, in_box = np.zeros(3), np.zeros(3)
        mujoco.mju_rotVecQuat(in_body, vertex.astype(float), model.geom_quat[geom])
        in_body += model.geom_pos[geom] - np.array(xyz(bounding["pose"]["position"]))
        mujoco.mju_rotVecQuat(in_box, in_body, box_quat * (1.0, -1.0, -1.0, -1.0))
        assert np.all(np.abs(in_box) <= np.array(xyz(bounding["size"])) / 2 + 1e-7)  # float32


def test_the_robot_has_one_entity_per_body_with_geoms_and_its_geoms_primitives() -> None:
    scene = robot_scene()
    m = scene.model
    with_geoms = {
        m.body(b).name
        for b in range(1, m.nbody)
        if any(m.geom_bodyid[g] == b for g in range(m.ngeom))
    }
    entities = {e["frame_id"]: e for e in scene.entities}
    assert set(entities) == {f"slave/{name}" for name in with_geoms}
    assert len(entities) == len(scene.entities) == 29
    kinds = np.bincount(
        [m.geom_type[g] for g in range(m.ngeom) if m.geom_bodyid[g] != 0],
        minlength=mujoco.mjtGeom.mjNGEOMTYPES,
    )
    g = mujoco.mjtGeom

    def total(field: str) -> int:
        return sum(len(e[field]) for e in scene.entities)

    assert total("cubes") == kinds[g.mjGEOM_BOX] == 9
    assert total("cylinders") == kinds[g.mjGEOM_CYLINDER] + kinds[g.mjGEOM_CAPSULE]
    assert total("spheres") == (
        kinds[g.mjGEOM_SPHERE] + kinds[g.mjGEOM_ELLIPSOID] + 2 * kinds[g.mjGEOM_CAPSULE]
    )
    assert total("triangles") == kinds[g.mjGEOM_MESH] == 0
    waist = entities["slave/WAIST"]["cubes"][0]["color"]
    body_material = m.mat_rgba[m.geom_matid[m.body("WAIST").geomadr[0]]]
    assert tuple(waist.values()) == pytest.approx(tuple(body_material))


def test_the_bodies_frames_are_mujocos_poses_in_foxglove_order() -> None:
    scene = robot_scene()
    values = robot_values(3)
    transforms = scene.body_transforms(7 * H, np.array(values[ROBOT_QPOS]))
    data = mujoco.MjData(scene.model)
    data.qpos[:] = values[ROBOT_QPOS]
    mujoco.mj_forward(scene.model, data)
    assert len(transforms) == scene.model.nbody - 1
    for body_id, tf in enumerate(transforms, start=1):
        assert tf["parent_frame_id"] == SLAVE_WORLD
        assert tf["child_frame_id"] == f"slave/{scene.model.body(body_id).name}"
        assert tf["timestamp"] == {"sec": 0, "nsec": 140 * MS}
        assert xyz(tf["translation"]) == pytest.approx(tuple(data.xpos[body_id]), abs=POSE_TOL)
        r = tf["rotation"]
        got = (r["x"], r["y"], r["z"], r["w"])
        assert got == pytest.approx(foxglove_quat(data.xquat[body_id]), abs=POSE_TOL)
    waist = transforms[0]["rotation"]
    assert waist["w"] == pytest.approx(0.9 / math.sqrt(0.9**2 + 0.1**2 + 0.2**2 + 0.33**2))


def test_the_primitives_in_their_bodys_frames_are_where_mujoco_puts_the_geoms() -> None:
    """Body frame ∘ primitive pose = the geom's world pose (``geom_xpos``, ``geom_xmat``), for
    the boxes (cubes) and the cylinders and capsules (cylinders), in geom order."""
    scene = robot_scene()
    m = scene.model
    qpos = np.array(robot_values(2)[ROBOT_QPOS])
    frames = {t["child_frame_id"]: t for t in scene.body_transforms(0, qpos)}
    data = mujoco.MjData(m)
    data.qpos[:] = qpos
    mujoco.mj_forward(m, data)
    g = mujoco.mjtGeom
    checked = 0
    for entity in scene.entities:
        body = m.body(entity["frame_id"].removeprefix("slave/")).id
        geoms = [i for i in range(m.ngeom) if m.geom_bodyid[i] == body]
        tf = frames[entity["frame_id"]]
        r = tf["rotation"]
        body_quat = np.array([r["w"], r["x"], r["y"], r["z"]])
        for field, types in (
            ("cubes", {int(g.mjGEOM_BOX)}),
            ("cylinders", {int(g.mjGEOM_CYLINDER), int(g.mjGEOM_CAPSULE)}),
        ):
            ids = [i for i in geoms if int(m.geom_type[i]) in types]
            assert len(ids) == len(entity[field])
            for geom, primitive in zip(ids, entity[field], strict=True):
                pose = primitive["pose"]
                o = pose["orientation"]
                offset, quat, xmat = np.zeros(3), np.zeros(4), np.zeros(9)
                mujoco.mju_rotVecQuat(offset, np.array(xyz(pose["position"])), body_quat)
                mujoco.mju_mulQuat(quat, body_quat, np.array([o["w"], o["x"], o["y"], o["z"]]))
                mujoco.mju_quat2Mat(xmat, quat)
                world = np.array(xyz(tf["translation"])) + offset
                assert world == pytest.approx(data.geom_xpos[geom], abs=10 * POSE_TOL)
                assert xmat == pytest.approx(data.geom_xmat[geom], abs=10 * POSE_TOL)
                checked += 1
    assert checked == 9 + 24


def test_the_device_stands_where_its_base_pose_says() -> None:
    scene = device_scene()
    [*views] = scene.views(keys.telemetry("master"), telemetry("master", 0, master_values(0)))
    assert [v[0] for v in views] == ["viz/master/scene", "viz/master/tf_bodies"]
    assert isinstance(views[1][2], bytes)
    tf = {t["child_frame_id"]: t for t in json.loads(views[1][2])["transforms"]}
    base = tf["master/base"]
    assert base["parent_frame_id"] == MASTER_WORLD
    assert xyz(base["translation"])[:2] == pytest.approx((0.3, -0.2))
    r = base["rotation"]
    assert (r["x"], r["y"], r["z"], r["w"]) == pytest.approx(
        (0.0, 0.0, math.sin(0.25), math.cos(0.25)), abs=POSE_TOL
    )
    # The scene is sent with the first sample only.
    later = scene.views(keys.telemetry("master"), telemetry("master", 1, master_values(1)))
    assert [v[0] for v in later] == ["viz/master/tf_bodies"]


def test_samples_it_cannot_show_give_no_views() -> None:
    robot, device = robot_scene(), device_scene()
    topic = keys.telemetry("slave")
    nq = robot.model.nq
    for values in ({"x": 1.0}, {ROBOT_QPOS: [0.0] * (nq - 1)}, {ROBOT_QPOS: 0.0}):
        assert robot.views(topic, telemetry("slave", 0, values)) == []
    partial = master_values(0)
    del partial[MASTER_ARM_JOINTS["left"]]
    assert device.views(keys.telemetry("master"), telemetry("master", 0, partial)) == []
    # Another site's telemetry, or the robot's qpos on another topic, are not this scene's.
    assert robot.views(keys.telemetry("master"), telemetry("master", 0, robot_values(0))) == []
    assert device.views(topic, telemetry("master", 0, master_values(0))) == []
    assert site_scenes("mass_1dof", "mass_1dof") == []


# -- in a recording -------------------------------------------------------------------------------


def recording_items(n: int) -> list[tuple[str, Message]]:
    items: list[tuple[str, Message]] = []
    for k in range(n):
        items.append((keys.telemetry("master"), telemetry("master", k, master_values(k))))
        items.append((keys.telemetry("slave"), telemetry("slave", k, robot_values(k))))
    return items


def record(path: Path, items: list[tuple[str, Message]], scenes: list[SiteScene]) -> list[Any]:
    rec = Recorder(path, {}, view_sources=scenes)
    try:
        rec.write_all((topic, msg, msg.encode()) for topic, msg in items)
    finally:
        rec.close()
    with path.open("rb") as fh:
        return list(make_reader(fh).iter_messages())


def test_a_recording_holds_both_scenes_and_frames_valid_for_their_schemas(tmp_path: Path) -> None:
    jsonschema = pytest.importorskip("jsonschema")
    n = 4
    items = recording_items(n)
    messages = record(tmp_path / "run.mcap", items, site_scenes("hrp2", "mhi"))
    by_topic: dict[str, list[Any]] = {}
    for schema, channel, message in messages:
        by_topic.setdefault(channel.topic, []).append((schema, message))
        if channel.topic in NEW_TOPICS:
            assert schema.encoding == "jsonschema"
            assert json.loads(schema.data) == FOXGLOVE_SCHEMAS[schema.name]
            jsonschema.validate(json.loads(message.data), json.loads(schema.data))
    assert set(NEW_TOPICS) <= set(by_topic)
    for site in ("slave", "master"):
        [(schema, scene)] = by_topic[f"viz/{site}/scene"]
        assert schema.name == "foxglove.SceneUpdate"
        assert scene.log_time == H  # with the site's first sample
        frames = by_topic[f"viz/{site}/tf_bodies"]
        assert len(frames) == n
        assert {s.name for s, _ in frames} == {"foxglove.FrameTransforms"}
        children = {t["child_frame_id"] for t in json.loads(frames[0][1].data)["transforms"]}
        entities = json.loads(scene.data)["entities"]
        assert entities and {e["frame_id"] for e in entities} <= children
        assert all(e["timestamp"] == {"sec": 0, "nsec": H} for e in entities)
    # The recorded messages themselves are as without the scenes, byte for byte.
    plain = record(tmp_path / "plain.mcap", items, [])
    kept = [(c.topic, m.log_time, m.data) for _, c, m in messages if c.topic not in NEW_TOPICS]
    assert kept == [(c.topic, m.log_time, m.data) for _, c, m in plain]
    again = record(tmp_path / "again.mcap", items, site_scenes("hrp2", "mhi"))
    assert (tmp_path / "again.mcap").read_bytes() == (tmp_path / "run.mcap").read_bytes()
    assert len(again) == len(messages)


@pytest.mark.slow
def test_a_run_of_both_sites_records_their_scenes(tmp_path: Path) -> None:
    scenario = write_scenario(
        tmp_path, "standing.yaml", source=STANDING, duration_s=0.5, slave__cameras={"rate_hz": 0}
    )
    run = tmp_path / "run"
    done = telewalk("run", str(scenario), "--out", str(run), "--no-progress")
    assert done.returncode == 0, done.stderr[-2000:]
    with (run / "run.mcap").open("rb") as fh:
        counts: dict[str, int] = {}
        for _, channel, _ in make_reader(fh).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts["viz/slave/scene"] == counts["viz/master/scene"] == 1
    assert counts["viz/slave/tf_bodies"] == counts["slave/telemetry"]
    assert counts["viz/master/tf_bodies"] == counts["master/telemetry"]
