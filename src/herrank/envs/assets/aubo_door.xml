<!--
  herrank: AUBO-i5 on a static mobile base pushing open a hinged door.

  Written for herrank from public numbers (see docs/door_env.md):
  * Arm: joint origins/axes from AUBO's aubo_description URDF (BSD). Each body below is a URDF
    link frame; `pos`/`euler` are the URDF joint origin xyz/rpy (URDF rpy = extrinsic X-Y-Z,
    hence eulerseq="XYZ"); every joint turns about its local z axis, range +-3.05 rad.
    Link masses 0.834 (base), 1.577, 4.042, 2.271, 0.500, 0.500, 0.158 kg (URDF); inertias are
    those of the primitive cylinder/capsule that stands for each link.
  * Door: a 0.44 x 0.58 x 0.04 m panel of 2.43 kg (robosuite Door) on a vertical hinge with
    damping 1 (robosuite 0.1-1, Adroit 1) and frictionloss 2 (Adroit; robosuite 0-1): it takes
    a sustained ~5.4 N at the handle (2 N m / 0.37 m) to start the door, so a firm push opens
    it while a light, slow brush past it does not (numbers in docs/door_env.md).
  * Gravity is off (the real arm compensates gravity); AuboDoorEnv(gravity=True) turns it on.

  Collision groups: robot geoms contype=1 conaffinity=2, door/floor geoms contype=2
  conaffinity=1, so the robot touches the door and floor but not itself, and the door does not
  rub on its own frame.
-->
<mujoco model="aubo_i5_door">
  <compiler angle="radian" eulerseq="XYZ" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 0"/>

  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="1024"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>

  <default>
    <default class="robot">
      <geom contype="1" conaffinity="2" friction="0.8 0.005 0.0001" rgba="0.85 0.85 0.88 1"/>
      <joint axis="0 0 1" range="-3.05 3.05" limited="true" damping="2" armature="0.05"/>
      <default class="joint_cap">
        <geom type="cylinder" rgba="0.2 0.35 0.7 1"/>
      </default>
    </default>
    <default class="door">
      <geom contype="2" conaffinity="1" friction="0.8 0.005 0.0001" rgba="0.62 0.45 0.28 1"/>
    </default>
    <default class="frame">
      <geom contype="0" conaffinity="0" rgba="0.35 0.3 0.25 1"/>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.45 0.47 0.5" rgb2="0.38 0.4 0.43"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0.05"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.7 0.8 0.9" rgb2="0.95 0.95 0.95"
             width="64" height="64"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0.5 -0.5 3" dir="0 0.2 -1" directional="true" diffuse="0.6 0.6 0.6"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="floor" contype="2" conaffinity="1"/>

    <!-- Static mobile base (kept still, as in the paper): a box chassis on four wheels. -->
    <body name="mobile_base" pos="0 0 0">
      <geom name="chassis" type="box" pos="-0.15 0 0.25" size="0.3 0.24 0.17" class="frame"
            rgba="0.25 0.25 0.28 1"/>
      <geom name="deck" type="box" pos="-0.15 0 0.43" size="0.31 0.25 0.01" class="frame"
            rgba="0.15 0.15 0.15 1"/>
      <geom name="wheel_fl" type="cylinder" pos="0.08 0.25 0.08" euler="1.5708 0 0" size="0.08 0.03" class="frame" rgba="0.08 0.08 0.08 1"/>
      <geom name="wheel_fr" type="cylinder" pos="0.08 -0.25 0.08" euler="1.5708 0 0" size="0.08 0.03" class="frame" rgba="0.08 0.08 0.08 1"/>
      <geom name="wheel_rl" type="cylinder" pos="-0.38 0.25 0.08" euler="1.5708 0 0" size="0.08 0.03" class="frame" rgba="0.08 0.08 0.08 1"/>
      <geom name="wheel_rr" type="cylinder" pos="-0.38 -0.25 0.08" euler="1.5708 0 0" size="0.08 0.03" class="frame" rgba="0.08 0.08 0.08 1"/>

      <!-- AUBO-i5 base_link, bolted to the deck. -->
      <body name="base_link" pos="0 0 0.44" childclass="robot">
        <inertial pos="0 0 0.05" mass="0.834" diaginertia="0.0016 0.0016 0.0018"/>
        <geom name="base_geom" type="cylinder" pos="0 0 0.05" size="0.075 0.05"/>

        <body name="shoulder_link" pos="0 0 0.122" euler="0 0 3.1416">
          <inertial pos="0 0.03 0" mass="1.577" diaginertia="0.0046 0.0046 0.0033"/>
          <joint name="shoulder_joint"/>
          <geom name="shoulder_geom" class="joint_cap" pos="0 0 -0.02" size="0.065 0.05"/>
          <geom name="shoulder_arm" type="capsule" fromto="0 0 0 0 0.07 0" size="0.055"/>

          <body name="upperArm_link" pos="0 0.1215 0" euler="-1.5708 -1.5708 0">
            <inertial pos="0.204 0 0" mass="4.042" diaginertia="0.0073 0.0597 0.0597"/>
            <joint name="upperArm_joint"/>
            <geom name="upperArm_cap" class="joint_cap" pos="0 0 0" size="0.065 0.06"/>
            <geom name="upperArm_geom" type="capsule" fromto="0.05 0 0 0.36 0 0" size="0.05"/>
            <geom name="elbow_cap" class="joint_cap" pos="0.408 0 0" size="0.055 0.055"/>

            <body name="foreArm_link" pos="0.408 0 0" euler="-3.1416 0 0">
              <inertial pos="0.188 0 0" mass="2.271" diaginertia="0.0023 0.0279 0.0279"/>
              <joint name="foreArm_joint"/>
              <geom name="foreArm_geom" type="capsule" fromto="0.05 0 0 0.34 0 0" size="0.04"/>

              <body name="wrist1_link" pos="0.376 0 0" euler="3.1416 0 1.5708">
                <inertial pos="0 0.05 0" mass="0.5" diaginertia="0.00067 0.0005 0.00067"/>
                <joint name="wrist1_joint" damping="1"/>
                <geom name="wrist1_cap" class="joint_cap" pos="0 0 0" size="0.045 0.05"/>
                <geom name="wrist1_geom" type="capsule" fromto="0 0.02 0 0 0.07 0" size="0.04"/>

                <body name="wrist2_link" pos="0 0.1025 0" euler="-1.5708 0 0">
                  <inertial pos="0 -0.047 0" mass="0.5" diaginertia="0.00067 0.0005 0.00067"/>
                  <joint name="wrist2_joint" damping="1"/>
                  <geom name="wrist2_cap" class="joint_cap" pos="0 0 0" size="0.045 0.045"/>
                  <geom name="wrist2_geom" type="capsule" fromto="0 -0.02 0 0 -0.06 0" size="0.04"/>

                  <body name="wrist3_link" pos="0 -0.094 0" euler="1.5708 0 0">
                    <inertial pos="0 0 -0.01" mass="0.158" diaginertia="0.0001 0.0001 0.00015"/>
                    <joint name="wrist3_joint" damping="1"/>
                    <geom name="wrist3_cap" class="joint_cap" pos="0 0 -0.01" size="0.042 0.02"/>

                    <!-- End effector: a flange with a pusher rod ending in a ball (site ee). -->
                    <body name="tool" pos="0 0 0.01">
                      <inertial pos="0 0 0.06" mass="0.2" diaginertia="0.0003 0.0003 0.00005"/>
                      <geom name="flange" type="cylinder" pos="0 0 0.005" size="0.035 0.005" rgba="0.3 0.3 0.3 1"/>
                      <geom name="pusher_rod" type="capsule" fromto="0 0 0.01 0 0 0.1" size="0.012" rgba="0.3 0.3 0.3 1"/>
                      <geom name="pusher_tip" type="sphere" pos="0 0 0.12" size="0.025" rgba="0.85 0.2 0.15 1"/>
                      <site name="ee" pos="0 0 0.12" size="0.005" rgba="1 0 0 1"/>
                      <!-- Camera on the flange beside the rod, looking along the tool (+z). -->
                      <camera name="ee_cam" pos="0 0.06 0.03" xyaxes="1 0 0 0 -1 0" fovy="60"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!--
      Door frame: the env moves this whole body at reset (the handle position is sampled in a
      30 cm cube). Its origin lies on the hinge axis at mid height; the panel hangs towards -y and
      its robot-facing (-x) side lies in the plane x = 0 of the frame. Opening turns the free edge
      towards +x, away from the robot.
    -->
    <body name="door_frame" pos="0.76 0.37 0.7">
      <geom name="post_hinge" type="box" pos="0.02 0.035 0" size="0.02 0.025 0.33" class="frame"/>
      <geom name="post_free" type="box" pos="0.02 -0.475 0" size="0.02 0.025 0.33" class="frame"/>
      <geom name="lintel" type="box" pos="0.02 -0.22 0.315" size="0.02 0.23 0.015" class="frame"/>
      <geom name="sill" type="box" pos="0.02 -0.22 -0.315" size="0.02 0.23 0.015" class="frame"/>
      <body name="door" pos="0 0 0">
        <joint name="door_hinge" type="hinge" axis="0 0 1" range="0 1.57" limited="true"
               damping="1" frictionloss="2" armature="0.01"/>
        <geom name="door_panel" type="box" pos="0.02 -0.22 0" size="0.02 0.215 0.29" mass="2.43"
              class="door"/>
        <geom name="hinge_barrel" type="cylinder" pos="0 0 0" size="0.012 0.29" mass="0.05" class="frame"
              rgba="0.5 0.5 0.5 1"/>
        <!-- Vertical bar handle on the robot side, 0.37 m from the hinge axis. -->
        <geom name="handle_post_top" type="box" group="1" pos="-0.025 -0.37 0.06" size="0.025 0.008 0.008"
              mass="0.02" class="door" rgba="0.75 0.75 0.78 1"/>
        <geom name="handle_post_bottom" type="box" group="1" pos="-0.025 -0.37 -0.06" size="0.025 0.008 0.008"
              mass="0.02" class="door" rgba="0.75 0.75 0.78 1"/>
        <geom name="handle_bar" type="box" group="1" pos="-0.06 -0.37 0" size="0.012 0.012 0.08" mass="0.1"
              class="door" rgba="0.75 0.75 0.78 1"/>
        <site name="handle" pos="-0.06 -0.37 0" size="0.01" rgba="0 1 0 1"/>
      </body>
    </body>

    <camera name="scene_cam" pos="0.15 -1.75 1.3" xyaxes="0.9883 -0.1525 0 0.0547 0.3543 0.9335"
            fovy="55"/>
    <!-- The ER-CNN's two views of the reach (the arm's tool and every handle position the 30 cm
         cube allows): from the side, looking along +y, and from above, looking down. -->
    <camera name="side_cam" pos="0.53 -1.45 0.72" xyaxes="1 0 0 0 0 1" fovy="40"/>
    <camera name="top_cam" pos="0.55 0.05 2.1" xyaxes="1 0 0 0 1 0" fovy="40"/>
  </worldbody>

  <keyframe>
    <!-- Home pose: tool tip at (0.40, 0, 0.70), tool pointing at the door (+x); door closed. -->
    <key name="home" qpos="0.762 0.621 2.437 -1.325 -0.809 0 0"
         ctrl="0.762 0.621 2.437 -1.325 -0.809 0 0 0 0 0 0 0"/>
  </keyframe>

  <actuator>
    <!--
      Each joint has a servo made of a position actuator (stiffness) and a velocity actuator
      (damping towards the commanded joint speed), so the arm follows the IK's joint path
      without the lag a plain position servo's damping would add.
    -->
    <position name="shoulder_pos" joint="shoulder_joint" kp="10000" ctrlrange="-3.05 3.05"/>
    <position name="upperArm_pos" joint="upperArm_joint" kp="10000" ctrlrange="-3.05 3.05"/>
    <position name="foreArm_pos" joint="foreArm_joint" kp="10000" ctrlrange="-3.05 3.05"/>
    <position name="wrist1_pos" joint="wrist1_joint" kp="2000" ctrlrange="-3.05 3.05"/>
    <position name="wrist2_pos" joint="wrist2_joint" kp="2000" ctrlrange="-3.05 3.05"/>
    <position name="wrist3_pos" joint="wrist3_joint" kp="2000" ctrlrange="-3.05 3.05"/>
    <velocity name="shoulder_vel" joint="shoulder_joint" kv="300" ctrlrange="-3.14 3.14"/>
    <velocity name="upperArm_vel" joint="upperArm_joint" kv="300" ctrlrange="-3.14 3.14"/>
    <velocity name="foreArm_vel" joint="foreArm_joint" kv="300" ctrlrange="-3.14 3.14"/>
    <velocity name="wrist1_vel" joint="wrist1_joint" kv="40" ctrlrange="-2.6 2.6"/>
    <velocity name="wrist2_vel" joint="wrist2_joint" kv="40" ctrlrange="-2.6 2.6"/>
    <velocity name="wrist3_vel" joint="wrist3_joint" kv="40" ctrlrange="-2.6 2.6"/>
  </actuator>
</mujoco>
