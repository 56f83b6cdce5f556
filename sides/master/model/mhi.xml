<?xml version="1.0" encoding="utf-8"?>
<!--
  mhi.xml: the master side's mobile haptic interface (MHI) of the reference paper
  (Evrard et al., Sec. IV "Local control on master side", Fig. 4): two 7-DOF
  haptic arms after the ViSHaRD7 [17] side by side on an omnidirectional mobile
  base [18]. sides/master/model/README.md has the same table with the reasoning.

  Sources. The reference paper gives only the structure: two 7-DOF arms with a
  human-sized workspace and a high force output; an omnidirectional base that is
  slower than the arms; the first joint of each arm is rotational; the handles
  have the best manipulability on circles of radius r_opt around the first
  joints (the same circle at any height); d_P (distance between the first
  joints) and n_P (distance of the platform centre from the line through them).
  The ViSHaRD papers (Ueberle, Mock, Buss: ViSHaRD10, ViSHaRD7) were not
  available offline. What is recalled from them, and is not checked against their
  figures: a SCARA-type positioning stage (vertical rotational axes, a vertical
  translation) decoupled from a redundant rotational wrist whose axes meet at
  the handle, a cylindrical workspace of about 1.7 m in diameter and 0.6 m in
  height, and a peak force of about 170 N. Every number below is an
  ENGINEERING ESTIMATE chosen to fit those facts and the task brief. None is a
  measured value of the real device.

  Frames. Base frame: x forward (toward the handles; the operator faces +x),
  y to the left, z up, origin on the floor under the platform centre (site
  base_center). World = base frame when base_x = base_y = base_yaw = 0. The
  right arm is at y = -d_P/2 and the left arm at +d_P/2. Both shoulders are
  n_P in front of the centre.

  Kinematics of one arm (joint zero: links along +x; right arm shown, left mirrored by y):
    j1  hinge z   shoulder, on the column top at height h_S    range ±1.90 rad
    j2  hinge z   elbow, l1 = 0.40 m from j1                   range ±2.60 rad
    j3  slide z   vertical stage at the forearm end, l2 = 0.40 m from j2
                  (the wrist centre is at h_S + q3)            range -0.35..+0.25 m
    j4  hinge z   wrist yaw     \                              range ±3.00 rad
    j5  hinge x   wrist roll     | all four axes meet at the   range ±1.40 rad
    j6  hinge y   wrist pitch    | handle (grip) centre:       range ±1.40 rad
    j7  hinge z   handle spin   /  a redundant spherical wrist range ±3.00 rad
  So the handle position depends on (q1, q2, q3) only, and the translational
  manipulability is l1·l2·|sin q2| (times 1 for the vertical slide): it does not
  depend on q1, q3 or the wrist. The best radius is r_opt = √(l1² + l2²) ≈ 0.566 m
  (kinematics.r_opt derives it numerically). The reach in the horizontal plane is
  2·l·cos(|q2|max/2) = 0.214 m ≤ r ≤ l1 + l2 = 0.80 m (stretched: singular).
  The height is h_S - 0.35 ≤ z ≤ h_S + 0.25, i.e. 0.75..1.35 m.

    h_S = 1.10 m    shoulder (first joint) height: an operator's hand height with
                    the elbow bent (estimate).
    d_P = 0.60 m    distance between the first joints: the operator stands between
                    the columns, with a shoulder width of about 0.45 m plus clearance
                    (estimate).
    n_P = 0.30 m    the shoulders are 0.30 m in front of the platform centre, at the
                    front edge of the deck (estimate).
    handle          the F/T sensor (site ft_<arm>, the handle mount) is 0.07 m above
                    the grip centre (site handle_<arm>), on the handle axis (z).

  Dynamics (estimates). Link masses: l1 6 kg, l2 5 kg, stage 3 kg, wrist
  0.8/0.6/0.5/0.3 kg, handle 0.25 kg; base 120 kg. Armature: reflected rotor
  inertia behind high-ratio gears (rotor ~6e-5 kg·m² × 100² ≈ 0.6 kg·m² at j1).
  Motor limits of a high-force device: j1 100 N·m (≈ 177 N at r_opt, the ~170 N
  class), j2 60 N·m, j3 400 N (carries the ~4 kg below it, plus force), wrist
  10 N·m (j7 6 N·m). Base: velocity servos (the base controller commands
  velocities), 0.5 m/s and 0.8 rad/s at most (slower than the arms), with drive
  force limits of 500 N and 200 N·m. Gravity is on. The arms are NOT gravity
  compensated here: the controller does that with qfrc_bias. No contacts: all
  geoms have contype = conaffinity = 0, the joint limits keep the arms in range,
  and the floor is only drawn.

  Sensors: handle_<arm>_force / handle_<arm>_torque on site ft_<arm> (MuJoCo's
  force/torque sensors: what the wrist exerts on the handle body, in the site
  frame, the torque taken about the site). kinematics.handle_wrench turns them
  into the wrench the operator applies at the grip, in world frame.

  Names: joints and actuators right_j1..right_j7, left_j1..left_j7, base_x, base_y,
  base_yaw (an actuator has the name of its joint). Sites: handle_<arm>, ft_<arm>,
  shoulder_<arm> (on the j1 axis at h_S; x axis = the arm's zero direction = the
  base's forward), base_center. Keyframe "home": both handles on their r_opt
  circle, straight ahead of the shoulders at shoulder height, elbows out,
  handles aligned with the base.
-->
<mujoco model="mhi">
  <compiler angle="radian" autolimits="false"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="implicitfast"/>

  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>

  <asset>
    <material name="deck" rgba="0.35 0.37 0.40 1"/>
    <material name="column" rgba="0.55 0.57 0.60 1"/>
    <material name="link" rgba="0.85 0.55 0.15 1"/>
    <material name="wrist" rgba="0.25 0.25 0.28 1"/>
    <material name="grip" rgba="0.10 0.45 0.85 1"/>
    <material name="floor" rgba="0.80 0.80 0.78 1"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0" group="1"/>
    <site group="3" size="0.015"/>
    <default class="shoulder">
      <joint type="hinge" axis="0 0 1" limited="true" range="-1.90 1.90" armature="0.6" damping="2.0"/>
      <motor ctrllimited="true" ctrlrange="-100 100" forcelimited="true" forcerange="-100 100"/>
    </default>
    <default class="elbow">
      <joint type="hinge" axis="0 0 1" limited="true" range="-2.60 2.60" armature="0.3" damping="1.5"/>
      <motor ctrllimited="true" ctrlrange="-60 60" forcelimited="true" forcerange="-60 60"/>
    </default>
    <default class="stage">
      <joint type="slide" axis="0 0 1" limited="true" range="-0.35 0.25" armature="4.0" damping="30"/>
      <motor ctrllimited="true" ctrlrange="-400 400" forcelimited="true" forcerange="-400 400"/>
    </default>
    <default class="wrist">
      <joint type="hinge" limited="true" armature="0.02" damping="0.2"/>
      <motor ctrllimited="true" ctrlrange="-10 10" forcelimited="true" forcerange="-10 10"/>
    </default>
    <default class="spin">
      <joint type="hinge" axis="0 0 1" limited="true" range="-3.00 3.00" armature="0.01" damping="0.1"/>
      <motor ctrllimited="true" ctrlrange="-6 6" forcelimited="true" forcerange="-6 6"/>
    </default>
    <default class="base_slide">
      <joint type="slide" limited="true" range="-50 50" damping="20"/>
      <velocity kv="2000" ctrllimited="true" ctrlrange="-0.5 0.5" forcelimited="true" forcerange="-500 500"/>
    </default>
    <default class="base_turn">
      <joint type="hinge" axis="0 0 1" limited="false" damping="10"/>
      <velocity kv="400" ctrllimited="true" ctrlrange="-0.8 0.8" forcelimited="true" forcerange="-200 200"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="10 10 0.1" material="floor" group="0"/>

    <body name="base" pos="0 0 0">
      <joint name="base_x" class="base_slide" axis="1 0 0"/>
      <joint name="base_y" class="base_slide" axis="0 1 0"/>
      <joint name="base_yaw" class="base_turn"/>
      <!-- 120 kg platform (drives, batteries, computers): a 0.9 x 0.8 x 0.3 m box, centre 0.25 m up -->
      <inertial pos="0 0 0.25" mass="120" diaginertia="7.3 9.0 14.5"/>
      <site name="base_center" pos="0 0 0"/>
      <geom name="deck" type="box" size="0.45 0.40 0.15" pos="0 0 0.25" material="deck"/>
      <geom name="wheel_fr" type="cylinder" size="0.08 0.03" pos="0.35 -0.33 0.08" euler="1.5708 0 0" material="wrist"/>
      <geom name="wheel_fl" type="cylinder" size="0.08 0.03" pos="0.35 0.33 0.08" euler="1.5708 0 0" material="wrist"/>
      <geom name="wheel_rr" type="cylinder" size="0.08 0.03" pos="-0.35 -0.33 0.08" euler="1.5708 0 0" material="wrist"/>
      <geom name="wheel_rl" type="cylinder" size="0.08 0.03" pos="-0.35 0.33 0.08" euler="1.5708 0 0" material="wrist"/>
      <geom name="column_right" type="cylinder" fromto="0.30 -0.30 0.40 0.30 -0.30 1.06" size="0.06" material="column"/>
      <geom name="column_left" type="cylinder" fromto="0.30 0.30 0.40 0.30 0.30 1.06" size="0.06" material="column"/>
      <site name="shoulder_right" pos="0.30 -0.30 1.10"/>
      <site name="shoulder_left" pos="0.30 0.30 1.10"/>

      <!-- ======================= right arm ======================= -->
      <body name="right_link1" pos="0.30 -0.30 1.10">
        <joint name="right_j1" class="shoulder"/>
        <inertial pos="0.22 0 0" mass="6.0" diaginertia="0.006 0.095 0.095"/>
        <geom name="right_link1" type="capsule" fromto="0 0 0 0.40 0 0" size="0.05" material="link"/>
        <body name="right_link2" pos="0.40 0 0">
          <joint name="right_j2" class="elbow"/>
          <inertial pos="0.20 0 0" mass="5.0" diaginertia="0.004 0.070 0.070"/>
          <geom name="right_link2" type="capsule" fromto="0 0 0 0.40 0 0" size="0.045" material="link"/>
          <body name="right_stage" pos="0.40 0 0">
            <joint name="right_j3" class="stage"/>
            <inertial pos="0 0 0.30" mass="3.0" diaginertia="0.035 0.035 0.002"/>
            <geom name="right_rod" type="capsule" fromto="0 0 0.12 0 0 0.55" size="0.025" material="column"/>
            <body name="right_wrist1">
              <joint name="right_j4" class="wrist" axis="0 0 1" range="-3.00 3.00"/>
              <inertial pos="0 0 0.10" mass="0.8" diaginertia="0.004 0.004 0.001"/>
              <geom name="right_wrist1" type="capsule" fromto="0 0 0.12 0 -0.10 0.12" size="0.02" material="wrist"/>
              <body name="right_wrist2">
                <joint name="right_j5" class="wrist" axis="1 0 0" range="-1.40 1.40"/>
                <inertial pos="0 -0.06 0.04" mass="0.6" diaginertia="0.003 0.003 0.001"/>
                <geom name="right_wrist2" type="capsule" fromto="0 -0.10 0.12 0 -0.10 0" size="0.018" material="wrist"/>
                <body name="right_wrist3">
                  <joint name="right_j6" class="wrist" axis="0 1 0" range="-1.40 1.40"/>
                  <inertial pos="0 -0.05 0.02" mass="0.5" diaginertia="0.002 0.002 0.001"/>
                  <geom name="right_wrist3" type="capsule" fromto="0 -0.10 0 0 -0.02 0.09" size="0.016" material="wrist"/>
                  <body name="right_wrist4">
                    <joint name="right_j7" class="spin"/>
                    <inertial pos="0 0 0.09" mass="0.3" diaginertia="0.001 0.001 0.0005"/>
                    <geom name="right_wrist4" type="cylinder" fromto="0 0 0.09 0 0 0.10" size="0.03" material="wrist"/>
                    <body name="right_handle" pos="0 0 0.07">
                      <inertial pos="0 0 -0.07" mass="0.25" diaginertia="0.0004 0.0004 0.00005"/>
                      <site name="ft_right" pos="0 0 0" type="cylinder" size="0.025 0.01"/>
                      <site name="handle_right" pos="0 0 -0.07"/>
                      <geom name="right_grip" type="cylinder" fromto="0 0 -0.13 0 0 -0.01" size="0.018" material="grip"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ======================= left arm (mirror of the right in y) ======================= -->
      <body name="left_link1" pos="0.30 0.30 1.10">
        <joint name="left_j1" class="shoulder"/>
        <inertial pos="0.22 0 0" mass="6.0" diaginertia="0.006 0.095 0.095"/>
        <geom name="left_link1" type="capsule" fromto="0 0 0 0.40 0 0" size="0.05" material="link"/>
        <body name="left_link2" pos="0.40 0 0">
          <joint name="left_j2" class="elbow"/>
          <inertial pos="0.20 0 0" mass="5.0" diaginertia="0.004 0.070 0.070"/>
          <geom name="left_link2" type="capsule" fromto="0 0 0 0.40 0 0" size="0.045" material="link"/>
          <body name="left_stage" pos="0.40 0 0">
            <joint name="left_j3" class="stage"/>
            <inertial pos="0 0 0.30" mass="3.0" diaginertia="0.035 0.035 0.002"/>
            <geom name="left_rod" type="capsule" fromto="0 0 0.12 0 0 0.55" size="0.025" material="column"/>
            <body name="left_wrist1">
              <joint name="left_j4" class="wrist" axis="0 0 1" range="-3.00 3.00"/>
              <inertial pos="0 0 0.10" mass="0.8" diaginertia="0.004 0.004 0.001"/>
              <geom name="left_wrist1" type="capsule" fromto="0 0 0.12 0 0.10 0.12" size="0.02" material="wrist"/>
              <body name="left_wrist2">
                <joint name="left_j5" class="wrist" axis="1 0 0" range="-1.40 1.40"/>
                <inertial pos="0 0.06 0.04" mass="0.6" diaginertia="0.003 0.003 0.001"/>
                <geom name="left_wrist2" type="capsule" fromto="0 0.10 0.12 0 0.10 0" size="0.018" material="wrist"/>
                <body name="left_wrist3">
                  <joint name="left_j6" class="wrist" axis="0 1 0" range="-1.40 1.40"/>
                  <inertial pos="0 0.05 0.02" mass="0.5" diaginertia="0.002 0.002 0.001"/>
                  <geom name="left_wrist3" type="capsule" fromto="0 0.10 0 0 0.02 0.09" size="0.016" material="wrist"/>
                  <body name="left_wrist4">
                    <joint name="left_j7" class="spin"/>
                    <inertial pos="0 0 0.09" mass="0.3" diaginertia="0.001 0.001 0.0005"/>
                    <geom name="left_wrist4" type="cylinder" fromto="0 0 0.09 0 0 0.10" size="0.03" material="wrist"/>
                    <body name="left_handle" pos="0 0 0.07">
                      <inertial pos="0 0 -0.07" mass="0.25" diaginertia="0.0004 0.0004 0.00005"/>
                      <site name="ft_left" pos="0 0 0" type="cylinder" size="0.025 0.01"/>
                      <site name="handle_left" pos="0 0 -0.07"/>
                      <geom name="left_grip" type="cylinder" fromto="0 0 -0.13 0 0 -0.01" size="0.018" material="grip"/>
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
    <velocity name="base_x" joint="base_x" class="base_slide"/>
    <velocity name="base_y" joint="base_y" class="base_slide"/>
    <velocity name="base_yaw" joint="base_yaw" class="base_turn"/>
    <motor name="right_j1" joint="right_j1" class="shoulder"/>
    <motor name="right_j2" joint="right_j2" class="elbow"/>
    <motor name="right_j3" joint="right_j3" class="stage"/>
    <motor name="right_j4" joint="right_j4" class="wrist"/>
    <motor name="right_j5" joint="right_j5" class="wrist"/>
    <motor name="right_j6" joint="right_j6" class="wrist"/>
    <motor name="right_j7" joint="right_j7" class="spin"/>
    <motor name="left_j1" joint="left_j1" class="shoulder"/>
    <motor name="left_j2" joint="left_j2" class="elbow"/>
    <motor name="left_j3" joint="left_j3" class="stage"/>
    <motor name="left_j4" joint="left_j4" class="wrist"/>
    <motor name="left_j5" joint="left_j5" class="wrist"/>
    <motor name="left_j6" joint="left_j6" class="wrist"/>
    <motor name="left_j7" joint="left_j7" class="spin"/>
  </actuator>

  <sensor>
    <force name="handle_right_force" site="ft_right"/>
    <torque name="handle_right_torque" site="ft_right"/>
    <force name="handle_left_force" site="ft_left"/>
    <torque name="handle_left_torque" site="ft_left"/>
  </sensor>

  <keyframe>
    <!-- qpos: base_x base_y base_yaw | right j1..j7 | left j1..j7 -->
    <key name="home" qpos="0 0 0  -0.785398 1.570796 0 -0.785398 0 0 0  0.785398 -1.570796 0 0.785398 0 0 0"/>
  </keyframe>
</mujoco>
