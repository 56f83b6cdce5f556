<?xml version="1.0" encoding="utf-8"?>
<!--
  hrp2.xml: the slave side's humanoid of the reference paper (Evrard et al., Sec. III "Local
  control on slave side"): an HRP-2-class robot with 30 actuated DOF on a free-floating waist,
  position-controlled joints, six-axis force/torque sensors at both wrists and both ankles, an
  IMU on the waist and two narrow-angle head cameras. sides/slave/model/README.md has the same
  numbers in tables, with the reasoning; sides/slave/robot.py loads the model (HumanoidModel).

  The real HRP-2 model is not public, so this one is built from published figures and
  estimates. Nothing here was checked against the papers' own figures: they were not available
  offline.
  PUBLISHED (Kaneko et al. 2004, "Humanoid robot HRP-2", ICRA; and the reference paper):
    30 DOF = legs 2x6, chest (waist joints) 2, neck 2, arms 2x6, hands 2x1; total mass 58 kg
    (with batteries); height 1.539 m; force sensors at the wrists and ankles; two narrow-angle
    cameras in the head (reference paper Sec. III and V).
  PUBLISHED HRP-2 MODEL FIGURES (as given in the task brief, the HRP-2 numbers used by the
  humanoid walking literature): thigh 0.30 m, shank 0.30 m; the hip joints 0.06 m to each side
  of the waist plus a lateral 0.035 m hip link (feet 0.19 m apart); the ankle 0.105 m above the
  sole; sole 0.2172 x 0.138 m; the half-sitting angles of the keyframe; joint names and order.
  ESTIMATES (everything else): link masses and inertias (tuned so the total is 58 kg and the
  half-sitting CoM is 0.81 m high, a few mm ahead of the feet centre), the chest, neck and
  shoulder positions, arm lengths, hand and gripper shape, joint ranges, servo gains, force
  limits, armature, the sensor and camera placements and the cameras' 30 deg field of view.

  Frames. World: x forward, y left, z up; the floor is z = 0. WAIST (the free-floating root,
  joint WAIST) has its origin on the line through the hip roll/pitch axes, midway between the
  hips; all joints at zero stand the robot straight with the arms hanging. Axes (both sides):
  yaw = +z, roll = +x, pitch = +y; so the left side's roll and yaw ranges are the right's
  mirrored, and the pitch angles are the same on both sides (knee bent = positive, elbow
  bent = negative).

  Kinematics (joint: axis, offset from the parent joint):
    legs   LEG_JOINT0 hip yaw z (0, +-0.06, 0) | 1 hip roll x (0, +-0.035, 0) | 2 hip pitch y |
           3 knee y (0, 0, -0.30) | 4 ankle pitch y (0, 0, -0.30) | 5 ankle roll x;
           sole bottom 0.105 below the ankle, the sole centred under the ankle (estimate).
    chest  CHEST_JOINT0 yaw z (0.032, 0, 0.3507) | CHEST_JOINT1 pitch y
    head   HEAD_JOINT0 yaw z (-0.007, 0, 0.2973) from the chest | HEAD_JOINT1 pitch y
    arms   ARM_JOINT0 shoulder pitch y (0.008, +-0.25, 0.181) from the chest | 1 shoulder roll x |
           2 shoulder yaw z | 3 elbow pitch y (0, 0, -0.25) | 4 wrist yaw z (0, 0, -0.25) |
           5 wrist pitch y; the grasp point (site r/lhand) 0.11 below the wrist pitch axis.
           This is HRP-2's order: shoulder pitch, roll, yaw, elbow, wrist yaw, wrist pitch.
    hands  HAND_JOINT0 pitch y: one finger hinged 0.02 in front of / 0.05 below the wrist,
           closing toward the palm plate behind the grasp point (0 = open as modelled, + closes).

  Dynamics. timestep 1 ms, implicitfast (the servo damping is integrated implicitly). Position
  servos (force = kp (ctrl - q) - kv qdot, clamped to forcerange; ctrlrange = joint range):
  legs kp 20000 N m/rad, kv 1000 N m s/rad, armature 0.2 kg m^2 (DESIGN.md section 8: the
  values that walked; softer or less damped servos rocked the body over the ankles); chest
  20000 / 500 / 0.2; shoulders and elbow 5000 / 100 / 0.1; wrists 1000 / 15 / 0.05; head
  1000 / 25 / 0.05; grippers 50 / 1.5 / 0.005. These make every joint about critically damped
  or overdamped on its own inertia, and the whole body swaying over both ankles about 0.8 of
  critical (README). Force limits (estimates): hip yaw 150, hip roll/pitch and knee 300,
  ankle 250, chest 200, shoulder 120, elbow 100, wrist 30, head 20, gripper 10 N m.

  Contacts. Only the sole boxes (geoms rsole/lsole: condim 3, friction 1, solref 0.02 1,
  solimp 0.9 0.95 0.001, DESIGN.md section 8) touch the floor: no robot geom has a contype bit,
  so the robot never collides with itself; the soles have conaffinity 1 (anything with contype
  1 touches them), the hand geoms conaffinity 2 (an object to hold gets contype 2). The soles
  rest 0.5 mm deep in the floor, and the keyframe puts them there. Elliptic friction cones with
  impratio 10 (option): MuJoCo's friction is a soft constraint, and at impratio 1 a sole well
  below its friction limit still creeps; walking, the stance foot turned back about 1 degree per
  step of a turn on the spot (the turns came out 83 of 90 degrees, and the online MPC's turn fell
  over), which stiffer friction stops (the limit mu = 1 is unchanged).

  Sensors (MuJoCo force/torque: what the site's body receives from its parent, in the site
  frame, the torque about the site): r/lwrist_force, r/lwrist_torque on site r/lwrist_ft
  (on the palm body ARM_LINK5, 0.02 below the wrist pitch axis, so between forearm and hand);
  r/lankle_force, r/lankle_torque on site r/lankle_ft (on the foot body LEG_LINK5, 0.04 above
  the sole, between the ankle and the sole). waist_accel, waist_gyro, waist_quat on site waist.
  Cameras cam_left / cam_right: 0.06 m apart on the head, looking along the head's +x, fovy 30.

  Names: joints and actuators RLEG_JOINT0..5, LLEG_JOINT0..5, CHEST_JOINT0..1, HEAD_JOINT0..1,
  RARM_JOINT0..5, RHAND_JOINT0, LARM_JOINT0..5, LHAND_JOINT0 (qpos after the free joint, and
  ctrl, in this order); bodies WAIST and <limb>_LINK<n> (the body each joint moves). Sites
  waist, head, r/lhand, r/lsole, r/lwrist_ft, r/lankle_ft. Keyframe half_sitting.
-->

<mujoco model="hrp2">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="0"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.70 0.90" rgb2="0.95 0.95 0.95" width="64" height="64"/>
    <texture name="checker" type="2d" builtin="checker" rgb1="0.75 0.75 0.72" rgb2="0.45 0.45 0.43" width="64" height="64"/>
    <material name="floor" texture="checker" texrepeat="20 20" reflectance="0"/>
    <material name="body" rgba="0.82 0.84 0.88 1"/>
    <material name="joint" rgba="0.20 0.22 0.28 1"/>
    <material name="hand" rgba="0.15 0.35 0.75 1"/>
    <material name="sole" rgba="0.12 0.12 0.12 1"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0" group="1"/>
    <site group="3"/>
    <default class="visual">
      <geom material="joint"/>
    </default>
    <default class="limb">
      <geom material="body"/>
    </default>
    <default class="sole">
      <geom group="0" contype="0" conaffinity="1" condim="3" friction="1 0.005 0.0001"
            solref="0.02 1" solimp="0.9 0.95 0.001" material="sole"/>
    </default>
    <default class="hand">
      <geom contype="0" conaffinity="2" condim="3" friction="1 0.005 0.0001" material="hand"/>
    </default>
    <joint type="hinge" limited="true"/>
    <position inheritrange="1"/>
    <default class="hip_yaw">
      <joint armature="0.2"/>
      <position kp="20000" kv="1000" forcerange="-150 150"/>
    </default>
    <default class="hip">
      <joint armature="0.2"/>
      <position kp="20000" kv="1000" forcerange="-300 300"/>
    </default>
    <default class="knee">
      <joint armature="0.2"/>
      <position kp="20000" kv="1000" forcerange="-300 300"/>
    </default>
    <default class="ankle">
      <joint armature="0.2"/>
      <position kp="20000" kv="1000" forcerange="-250 250"/>
    </default>
    <default class="chest">
      <joint armature="0.2"/>
      <position kp="20000" kv="500" forcerange="-200 200"/>
    </default>
    <default class="head">
      <joint armature="0.05"/>
      <position kp="1000" kv="25" forcerange="-20 20"/>
    </default>
    <default class="shoulder">
      <joint armature="0.1"/>
      <position kp="5000" kv="100" forcerange="-120 120"/>
    </default>
    <default class="elbow">
      <joint armature="0.1"/>
      <position kp="5000" kv="100" forcerange="-100 100"/>
    </default>
    <default class="wrist">
      <joint armature="0.05"/>
      <position kp="1000" kv="15" forcerange="-30 30"/>
    </default>
    <default class="gripper">
      <joint armature="0.005" range="-0.7 0.5"/>
      <position kp="50" kv="1.5" forcerange="-10 10"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 5" dir="-0.3 0.2 -1" directional="true" diffuse="0.7 0.7 0.7"/>
    <geom name="floor" type="plane" size="20 20 0.05" material="floor" contype="1" conaffinity="1"
          condim="3" friction="1 0.005 0.0001" solref="0.02 1" solimp="0.9 0.95 0.001"/>

    <!-- The free-floating waist (WAIST), origin on the line through the hip roll/pitch axes. -->
    <body name="WAIST" pos="-0.00949 0 0.648702">
      <freejoint name="WAIST"/>
      <inertial pos="-0.01 0 0.08" mass="10" diaginertia="0.09867 0.07367 0.1057"/>
      <site name="waist" pos="0 0 0" size="0.02"/>
      <geom class="limb" type="box" pos="-0.01 0 0.07" size="0.10 0.13 0.09"/>
      <body name="RLEG_LINK0" pos="0 -0.06 0">
        <joint name="RLEG_JOINT0" class="hip_yaw" axis="0 0 1" range="-0.785398 0.523599"/>  <!-- hip yaw -->
        <inertial pos="0 0 0.03" mass="1" diaginertia="0.001067 0.001367 0.001367"/>
        <geom class="visual" type="cylinder" fromto="0 0 0.07 0 0 0.01" size="0.035"/>
        <body name="RLEG_LINK1" pos="0 -0.035 0">
          <joint name="RLEG_JOINT1" class="hip" axis="1 0 0" range="-0.610865 0.349066"/>  <!-- hip roll -->
          <inertial pos="0 0 0" mass="1.2" diaginertia="0.00128 0.00164 0.00164"/>
          <geom class="visual" type="cylinder" fromto="-0.05 0 0 0.05 0 0" size="0.04"/>
          <body name="RLEG_LINK2">
            <joint name="RLEG_JOINT2" class="hip" axis="0 1 0" range="-2.181662 0.733038"/>  <!-- hip pitch -->
            <inertial pos="0 0 -0.12" mass="3" diaginertia="0.025 0.02552 0.005525"/>
            <geom class="limb" type="capsule" fromto="0 0 -0.03 0 0 -0.27" size="0.055"/>
            <body name="RLEG_LINK3" pos="0 0 -0.3">
              <joint name="RLEG_JOINT3" class="knee" axis="0 1 0" range="-0.034907 2.617994"/>  <!-- knee pitch -->
              <inertial pos="0 0 -0.13" mass="2" diaginertia="0.01635 0.01667 0.003017"/>
              <geom class="limb" type="capsule" fromto="0 0 -0.02 0 0 -0.27" size="0.05"/>
              <body name="RLEG_LINK4" pos="0 0 -0.3">
                <joint name="RLEG_JOINT4" class="ankle" axis="0 1 0" range="-1.308997 0.733038"/>  <!-- ankle pitch -->
                <inertial pos="0 0 0" mass="0.8" diaginertia="0.0006667 0.0006667 0.0008533"/>
                <geom class="visual" type="cylinder" fromto="0 -0.035 0 0 0.035 0" size="0.035"/>
                <body name="RLEG_LINK5">
                  <joint name="RLEG_JOINT5" class="ankle" axis="1 0 0" range="-0.349066 0.610865"/>  <!-- ankle roll -->
                  <inertial pos="0.005 0 -0.07" mass="1.2" diaginertia="0.00194 0.00425 0.00569"/>
                  <geom class="visual" type="box" pos="0 0 -0.065" size="0.09 0.055 0.02"/>
                  <geom name="rsole" class="sole" type="box" pos="0 0 -0.095" size="0.1086 0.069 0.01"/>
                  <site name="rsole" pos="0 0 -0.105" size="0.01"/>
                  <site name="rankle_ft" pos="0 0 -0.065" type="cylinder" size="0.04 0.008"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="LLEG_LINK0" pos="0 0.06 0">
        <joint name="LLEG_JOINT0" class="hip_yaw" axis="0 0 1" range="-0.523599 0.785398"/>  <!-- hip yaw -->
        <inertial pos="0 0 0.03" mass="1" diaginertia="0.001067 0.001367 0.001367"/>
        <geom class="visual" type="cylinder" fromto="0 0 0.07 0 0 0.01" size="0.035"/>
        <body name="LLEG_LINK1" pos="0 0.035 0">
          <joint name="LLEG_JOINT1" class="hip" axis="1 0 0" range="-0.349066 0.610865"/>  <!-- hip roll -->
          <inertial pos="0 0 0" mass="1.2" diaginertia="0.00128 0.00164 0.00164"/>
          <geom class="visual" type="cylinder" fromto="-0.05 0 0 0.05 0 0" size="0.04"/>
          <body name="LLEG_LINK2">
            <joint name="LLEG_JOINT2" class="hip" axis="0 1 0" range="-2.181662 0.733038"/>  <!-- hip pitch -->
            <inertial pos="0 0 -0.12" mass="3" diaginertia="0.025 0.02552 0.005525"/>
            <geom class="limb" type="capsule" fromto="0 0 -0.03 0 0 -0.27" size="0.055"/>
            <body name="LLEG_LINK3" pos="0 0 -0.3">
              <joint name="LLEG_JOINT3" class="knee" axis="0 1 0" range="-0.034907 2.617994"/>  <!-- knee pitch -->
              <inertial pos="0 0 -0.13" mass="2" diaginertia="0.01635 0.01667 0.003017"/>
              <geom class="limb" type="capsule" fromto="0 0 -0.02 0 0 -0.27" size="0.05"/>
              <body name="LLEG_LINK4" pos="0 0 -0.3">
                <joint name="LLEG_JOINT4" class="ankle" axis="0 1 0" range="-1.308997 0.733038"/>  <!-- ankle pitch -->
                <inertial pos="0 0 0" mass="0.8" diaginertia="0.0006667 0.0006667 0.0008533"/>
                <geom class="visual" type="cylinder" fromto="0 -0.035 0 0 0.035 0" size="0.035"/>
                <body name="LLEG_LINK5">
                  <joint name="LLEG_JOINT5" class="ankle" axis="1 0 0" range="-0.610865 0.349066"/>  <!-- ankle roll -->
                  <inertial pos="0.005 0 -0.07" mass="1.2" diaginertia="0.00194 0.00425 0.00569"/>
                  <geom class="visual" type="box" pos="0 0 -0.065" size="0.09 0.055 0.02"/>
                  <geom name="lsole" class="sole" type="box" pos="0 0 -0.095" size="0.1086 0.069 0.01"/>
                  <site name="lsole" pos="0 0 -0.105" size="0.01"/>
                  <site name="lankle_ft" pos="0 0 -0.065" type="cylinder" size="0.04 0.008"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="CHEST_LINK0" pos="0.032 0 0.3507">
        <joint name="CHEST_JOINT0" class="chest" axis="0 0 1" range="-0.785398 0.785398"/>  <!-- chest yaw -->
        <inertial pos="0 0 0" mass="1.2" diaginertia="0.00136 0.00136 0.002"/>
        <geom class="visual" type="cylinder" fromto="0 0 -0.20 0 0 0.02" size="0.06"/>
        <body name="CHEST_LINK1">
          <joint name="CHEST_JOINT1" class="chest" axis="0 1 0" range="-0.087266 1.047198"/>  <!-- chest pitch -->
          <inertial pos="-0.035 0 0.125" mass="16.2" diaginertia="0.2943 0.216 0.2338"/>
          <geom class="limb" type="box" pos="-0.02 0 0.13" size="0.11 0.17 0.14"/>
          <site name="chest" pos="0 0 0.13" size="0.012"/>
          <body name="HEAD_LINK0" pos="-0.007 0 0.2973">
            <joint name="HEAD_JOINT0" class="head" axis="0 0 1" range="-0.785398 0.785398"/>  <!-- head yaw -->
            <inertial pos="0 0 0.02" mass="0.4" diaginertia="0.00024 0.00024 0.00024"/>
            <geom class="visual" type="cylinder" fromto="0 0 -0.02 0 0 0.04" size="0.03"/>
            <body name="HEAD_LINK1">
              <joint name="HEAD_JOINT1" class="head" axis="0 1 0" range="-0.523599 0.785398"/>  <!-- head pitch -->
              <inertial pos="0.01 0 0.09" mass="1.6" diaginertia="0.00732 0.007733 0.006413"/>
              <geom class="limb" type="box" pos="0 0 0.1" size="0.08 0.075 0.08"/>
              <site name="head" pos="0.08 0 0.1" size="0.015"/>
              <camera name="cam_left" pos="0.085 0.03 0.1" xyaxes="0 -1 0 0 0 1" fovy="30"/>
              <camera name="cam_right" pos="0.085 -0.03 0.1" xyaxes="0 -1 0 0 0 1" fovy="30"/>
            </body>
          </body>
          <body name="RARM_LINK0" pos="0.008 -0.25 0.181">
            <joint name="RARM_JOINT0" class="shoulder" axis="0 1 0" range="-3.141593 1.047198"/>  <!-- shoulder pitch -->
            <inertial pos="0 0 0" mass="0.9" diaginertia="0.00096 0.00096 0.00096"/>
            <geom class="visual" type="cylinder" fromto="0 -0.045 0 0 0.045 0" size="0.045"/>
            <body name="RARM_LINK1">
              <joint name="RARM_JOINT1" class="shoulder" axis="1 0 0" range="-1.658063 0.174533"/>  <!-- shoulder roll -->
              <inertial pos="0 0 -0.04" mass="0.8" diaginertia="0.0008533 0.0008533 0.0008533"/>
              <body name="RARM_LINK2">
                <joint name="RARM_JOINT2" class="shoulder" axis="0 0 1" range="-1.570796 1.570796"/>  <!-- shoulder yaw -->
                <inertial pos="0 0 -0.13" mass="1.3" diaginertia="0.005937 0.005937 0.001387"/>
                <geom class="limb" type="capsule" fromto="0 0 -0.04 0 0 -0.22" size="0.04"/>
                <body name="RARM_LINK3" pos="0 0 -0.25">
                  <joint name="RARM_JOINT3" class="elbow" axis="0 1 0" range="-2.356194 0"/>  <!-- elbow pitch -->
                  <inertial pos="0 0 -0.03" mass="0.7" diaginertia="0.0005717 0.0005717 0.0005717"/>
                  <geom class="visual" type="cylinder" fromto="0 -0.035 0 0 0.035 0" size="0.035"/>
                  <body name="RARM_LINK4">
                    <joint name="RARM_JOINT4" class="wrist" axis="0 0 1" range="-1.570796 1.570796"/>  <!-- wrist yaw -->
                    <inertial pos="0 0 -0.14" mass="0.8" diaginertia="0.002993 0.002993 0.0006533"/>
                    <geom class="limb" type="capsule" fromto="0 0 -0.05 0 0 -0.22" size="0.035"/>
                    <body name="RARM_LINK5" pos="0 0 -0.25">
                      <joint name="RARM_JOINT5" class="wrist" axis="0 1 0" range="-1.570796 1.570796"/>  <!-- wrist pitch -->
                      <inertial pos="-0.01 0 -0.07" mass="0.5" diaginertia="0.0006208 0.0005208 0.0003083"/>
                      <site name="rwrist_ft" pos="0 0 -0.02" type="cylinder" size="0.03 0.008"/>
                      <site name="rhand" pos="0 0 -0.11" size="0.012"/>
                      <geom class="visual" type="cylinder" fromto="0 0 -0.012 0 0 -0.028" size="0.03"/>
                      <geom class="hand" type="box" pos="-0.025 0 -0.09" size="0.012 0.035 0.06"/>
                      <body name="RHAND_LINK0" pos="0.02 0 -0.05">
                        <joint name="RHAND_JOINT0" class="gripper" axis="0 1 0"/>  <!-- gripper -->
                        <inertial pos="0 0 -0.04" mass="0.1" diaginertia="7.417e-05 5.667e-05 2.417e-05"/>
                        <geom class="hand" type="capsule" fromto="0 0 0 0 0 -0.08" size="0.01"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
          <body name="LARM_LINK0" pos="0.008 0.25 0.181">
            <joint name="LARM_JOINT0" class="shoulder" axis="0 1 0" range="-3.141593 1.047198"/>  <!-- shoulder pitch -->
            <inertial pos="0 0 0" mass="0.9" diaginertia="0.00096 0.00096 0.00096"/>
            <geom class="visual" type="cylinder" fromto="0 -0.045 0 0 0.045 0" size="0.045"/>
            <body name="LARM_LINK1">
              <joint name="LARM_JOINT1" class="shoulder" axis="1 0 0" range="-0.174533 1.658063"/>  <!-- shoulder roll -->
              <inertial pos="0 0 -0.04" mass="0.8" diaginertia="0.0008533 0.0008533 0.0008533"/>
              <body name="LARM_LINK2">
                <joint name="LARM_JOINT2" class="shoulder" axis="0 0 1" range="-1.570796 1.570796"/>  <!-- shoulder yaw -->
                <inertial pos="0 0 -0.13" mass="1.3" diaginertia="0.005937 0.005937 0.001387"/>
                <geom class="limb" type="capsule" fromto="0 0 -0.04 0 0 -0.22" size="0.04"/>
                <body name="LARM_LINK3" pos="0 0 -0.25">
                  <joint name="LARM_JOINT3" class="elbow" axis="0 1 0" range="-2.356194 0"/>  <!-- elbow pitch -->
                  <inertial pos="0 0 -0.03" mass="0.7" diaginertia="0.0005717 0.0005717 0.0005717"/>
                  <geom class="visual" type="cylinder" fromto="0 -0.035 0 0 0.035 0" size="0.035"/>
                  <body name="LARM_LINK4">
                    <joint name="LARM_JOINT4" class="wrist" axis="0 0 1" range="-1.570796 1.570796"/>  <!-- wrist yaw -->
                    <inertial pos="0 0 -0.14" mass="0.8" diaginertia="0.002993 0.002993 0.0006533"/>
                    <geom class="limb" type="capsule" fromto="0 0 -0.05 0 0 -0.22" size="0.035"/>
                    <body name="LARM_LINK5" pos="0 0 -0.25">
                      <joint name="LARM_JOINT5" class="wrist" axis="0 1 0" range="-1.570796 1.570796"/>  <!-- wrist pitch -->
                      <inertial pos="-0.01 0 -0.07" mass="0.5" diaginertia="0.0006208 0.0005208 0.0003083"/>
                      <site name="lwrist_ft" pos="0 0 -0.02" type="cylinder" size="0.03 0.008"/>
                      <site name="lhand" pos="0 0 -0.11" size="0.012"/>
                      <geom class="visual" type="cylinder" fromto="0 0 -0.012 0 0 -0.028" size="0.03"/>
                      <geom class="hand" type="box" pos="-0.025 0 -0.09" size="0.012 0.035 0.06"/>
                      <body name="LHAND_LINK0" pos="0.02 0 -0.05">
                        <joint name="LHAND_JOINT0" class="gripper" axis="0 1 0"/>  <!-- gripper -->
                        <inertial pos="0 0 -0.04" mass="0.1" diaginertia="7.417e-05 5.667e-05 2.417e-05"/>
                        <geom class="hand" type="capsule" fromto="0 0 0 0 0 -0.08" size="0.01"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="RLEG_JOINT0" joint="RLEG_JOINT0" class="hip_yaw"/>
    <position name="RLEG_JOINT1" joint="RLEG_JOINT1" class="hip"/>
    <position name="RLEG_JOINT2" joint="RLEG_JOINT2" class="hip"/>
    <position name="RLEG_JOINT3" joint="RLEG_JOINT3" class="knee"/>
    <position name="RLEG_JOINT4" joint="RLEG_JOINT4" class="ankle"/>
    <position name="RLEG_JOINT5" joint="RLEG_JOINT5" class="ankle"/>
    <position name="LLEG_JOINT0" joint="LLEG_JOINT0" class="hip_yaw"/>
    <position name="LLEG_JOINT1" joint="LLEG_JOINT1" class="hip"/>
    <position name="LLEG_JOINT2" joint="LLEG_JOINT2" class="hip"/>
    <position name="LLEG_JOINT3" joint="LLEG_JOINT3" class="knee"/>
    <position name="LLEG_JOINT4" joint="LLEG_JOINT4" class="ankle"/>
    <position name="LLEG_JOINT5" joint="LLEG_JOINT5" class="ankle"/>
    <position name="CHEST_JOINT0" joint="CHEST_JOINT0" class="chest"/>
    <position name="CHEST_JOINT1" joint="CHEST_JOINT1" class="chest"/>
    <position name="HEAD_JOINT0" joint="HEAD_JOINT0" class="head"/>
    <position name="HEAD_JOINT1" joint="HEAD_JOINT1" class="head"/>
    <position name="RARM_JOINT0" joint="RARM_JOINT0" class="shoulder"/>
    <position name="RARM_JOINT1" joint="RARM_JOINT1" class="shoulder"/>
    <position name="RARM_JOINT2" joint="RARM_JOINT2" class="shoulder"/>
    <position name="RARM_JOINT3" joint="RARM_JOINT3" class="elbow"/>
    <position name="RARM_JOINT4" joint="RARM_JOINT4" class="wrist"/>
    <position name="RARM_JOINT5" joint="RARM_JOINT5" class="wrist"/>
    <position name="RHAND_JOINT0" joint="RHAND_JOINT0" class="gripper"/>
    <position name="LARM_JOINT0" joint="LARM_JOINT0" class="shoulder"/>
    <position name="LARM_JOINT1" joint="LARM_JOINT1" class="shoulder"/>
    <position name="LARM_JOINT2" joint="LARM_JOINT2" class="shoulder"/>
    <position name="LARM_JOINT3" joint="LARM_JOINT3" class="elbow"/>
    <position name="LARM_JOINT4" joint="LARM_JOINT4" class="wrist"/>
    <position name="LARM_JOINT5" joint="LARM_JOINT5" class="wrist"/>
    <position name="LHAND_JOINT0" joint="LHAND_JOINT0" class="gripper"/>
  </actuator>

  <sensor>
    <force name="rwrist_force" site="rwrist_ft"/>
    <torque name="rwrist_torque" site="rwrist_ft"/>
    <force name="lwrist_force" site="lwrist_ft"/>
    <torque name="lwrist_torque" site="lwrist_ft"/>
    <force name="rankle_force" site="rankle_ft"/>
    <torque name="rankle_torque" site="rankle_ft"/>
    <force name="lankle_force" site="lankle_ft"/>
    <torque name="lankle_torque" site="lankle_ft"/>
    <accelerometer name="waist_accel" site="waist"/>
    <gyro name="waist_gyro" site="waist"/>
    <framequat name="waist_quat" objtype="site" objname="waist"/>
  </sensor>

  <keyframe>
    <!-- qpos: WAIST (x y z qw qx qy qz) | RLEG 0..5 | LLEG 0..5 | CHEST 0..1 | HEAD 0..1 |
         RARM 0..5 RHAND | LARM 0..5 LHAND;  ctrl: the 30 joint targets in the same order -->
    <key name="half_sitting"
         qpos="-0.00949 0 0.648202 1 0 0 0
               0 0 -0.453786 0.872665 -0.418879 0 0 0 -0.453786 0.872665 -0.418879 0
               0 0 0 0
               0.261799 -0.17453 0 -0.523599 0 0 0
               0.261799 0.17453 0 -0.523599 0 0 0"
         ctrl="0 0 -0.453786 0.872665 -0.418879 0 0 0 -0.453786 0.872665 -0.418879 0
               0 0 0 0
               0.261799 -0.17453 0 -0.523599 0 0 0
               0.261799 0.17453 0 -0.523599 0 0 0"/>
    <!-- hold_hands: half_sitting with the arms as the robot holds a person's hands (the
         collaborator's, paper Fig. 5): the grasp points at shoulder width (y = -+0.25, the
         shoulders' spacing) and 0.68 m high, 0.02 ahead of the shoulders, the hands upright
         (wrist pitch = -(shoulder pitch + elbow)). At that height the arm reaches about
         +-0.30 m fore and aft with the hand upright (elbow 0.15 rad from straight, shoulder
         pitch at its 60 deg backward limit): the widest span of any height, and more than
         the planner mode's lag of the body behind the hands at walking pace (about 0.23 m:
         sides/slave/walking/step_decision.py). The hanging arms of half_sitting (grasp at
         0.60 m, 0.70 m apart) reach +-0.19 m. Solved by least squares on this model
         (tests/test_hrp2_model.py checks the pose and the reach). -->
    <key name="hold_hands"
         qpos="-0.00949 0 0.648202 1 0 0 0
               0 0 -0.453786 0.872665 -0.418879 0 0 0 -0.453786 0.872665 -0.418879 0
               0 0 0 0
               0.6236 0 0 -1.3496 0 0.7261 0
               0.6236 0 0 -1.3496 0 0.7261 0"
         ctrl="0 0 -0.453786 0.872665 -0.418879 0 0 0 -0.453786 0.872665 -0.418879 0
               0 0 0 0
               0.6236 0 0 -1.3496 0 0.7261 0
               0.6236 0 0 -1.3496 0 0.7261 0"/>
  </keyframe>
</mujoco>
