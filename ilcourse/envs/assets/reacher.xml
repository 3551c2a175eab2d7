<!--
  ilcourse Reacher: a 2-link planar arm, modelled on Gymnasium's reacher.xml (v5).

  Same arm as Gymnasium: links of 0.1 m and 0.11 m (shoulder to elbow, elbow to fingertip),
  joint armature 1 and damping 1, motors with gear 200 and control range [-1, 1],
  elbow limited to [-3, 3] rad so the links cannot fold through each other.

  Differences, and why:
  - Integrator Euler (implicit in the joint damping) instead of RK4: about 3x fewer
    dynamics evaluations per step, and stable at timestep 0.01 for this damped arm.
  - Gravity off and contacts disabled: the arm moves in the horizontal plane and no geom
    collides, so both would only cost time.
  - The target is a mocap body (moved by the env, no joints) instead of two slide joints:
    the simulated state is just the two arm joints.
  - A top-down camera and a dimmer headlight for rgb_array rendering.
-->
<mujoco model="ilcourse_reacher">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="0.01" integrator="Euler" gravity="0 0 0">
    <flag contact="disable"/>
  </option>
  <visual>
    <!-- Dimmer than MuJoCo's default headlight, so the light floor is not washed out. -->
    <headlight ambient="0.3 0.3 0.3" diffuse="0.2 0.2 0.2" specular="0 0 0"/>
  </visual>
  <default>
    <joint armature="1" damping="1"/>
    <geom contype="0" conaffinity="0" rgba="0.7 0.7 0 1"/>
  </default>
  <worldbody>
    <light name="top_light" pos="0 0 1.5" dir="0 0 -1" directional="true" diffuse="0.5 0.5 0.5"/>
    <camera name="top" pos="0 0 0.8" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <!-- Arena -->
    <geom name="ground" type="plane" pos="0 0 0" size="1 1 10" rgba="0.85 0.85 0.85 1"/>
    <geom name="sideS" type="capsule" fromto="-.3 -.3 .01  .3 -.3 .01" size=".02" rgba="0.9 0.4 0.6 1"/>
    <geom name="sideE" type="capsule" fromto=" .3 -.3 .01  .3  .3 .01" size=".02" rgba="0.9 0.4 0.6 1"/>
    <geom name="sideN" type="capsule" fromto="-.3  .3 .01  .3  .3 .01" size=".02" rgba="0.9 0.4 0.6 1"/>
    <geom name="sideW" type="capsule" fromto="-.3 -.3 .01 -.3  .3 .01" size=".02" rgba="0.9 0.4 0.6 1"/>
    <!-- Arm -->
    <geom name="root" type="cylinder" fromto="0 0 0 0 0 0.02" size=".011" rgba="0.9 0.4 0.6 1"/>
    <body name="body0" pos="0 0 .01">
      <joint name="joint0" type="hinge" axis="0 0 1" pos="0 0 0"/>
      <geom name="link0" type="capsule" fromto="0 0 0 0.1 0 0" size=".01" rgba="0.0 0.4 0.6 1"/>
      <body name="body1" pos="0.1 0 0">
        <joint name="joint1" type="hinge" axis="0 0 1" pos="0 0 0" limited="true" range="-3.0 3.0"/>
        <geom name="link1" type="capsule" fromto="0 0 0 0.1 0 0" size=".01" rgba="0.0 0.4 0.6 1"/>
        <body name="fingertip" pos="0.11 0 0">
          <geom name="fingertip" type="sphere" pos="0 0 0" size=".01" rgba="0.0 0.8 0.6 1"/>
          <site name="fingertip" pos="0 0 0" size=".005"/>
        </body>
      </body>
    </body>
    <!-- Target: moved by the env through data.mocap_pos -->
    <body name="target" mocap="true" pos=".1 -.1 .01">
      <geom name="target" type="sphere" pos="0 0 0" size=".009" rgba="0.9 0.2 0.2 1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder" joint="joint0" gear="200.0" ctrllimited="true" ctrlrange="-1.0 1.0"/>
    <motor name="elbow" joint="joint1" gear="200.0" ctrllimited="true" ctrlrange="-1.0 1.0"/>
  </actuator>
</mujoco>
