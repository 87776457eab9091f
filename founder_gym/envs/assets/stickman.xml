<!--
  Stickman: a planar humanoid written for founder-gym (not part of dm_control).
  A torso with a head, two legs (thigh, shin, foot) and two arms (upper arm,
  forearm, hand), moving in the x-z plane. Ten motors: hips, knees, ankles,
  shoulders and elbows. Standing, the torso centre is at z = 1.3 and the feet
  rest on the floor. Bodies collide with the floor only.
-->
<mujoco model="planar stickman">
  <include file="./common/visual.xml"/>
  <include file="./common/skybox.xml"/>
  <include file="./common/materials.xml"/>

  <option timestep="0.0025"/>

  <statistic extent="2.2" center="0 0 1"/>

  <default>
    <joint damping=".1" armature="0.01" limited="true" solimplimit="0 .99 .01"/>
    <geom contype="1" conaffinity="0" friction=".7 .1 .1"/>
    <motor ctrlrange="-1 1" ctrllimited="true"/>
    <site size="0.01"/>
    <default class="stickman">
      <geom material="self" type="capsule"/>
      <joint axis="0 -1 0"/>
      <default class="left">
        <geom material="effector"/>
      </default>
    </default>
  </default>

  <worldbody>
    <geom name="floor" type="plane" conaffinity="1" pos="248 0 0" size="250 .8 .2" material="grid" zaxis="0 0 1"/>
    <body name="torso" pos="0 0 1.3" childclass="stickman">
      <light name="light" pos="0 0 2.2" mode="trackcom"/>
      <camera name="side" pos="0 -2.6 .5" euler="72 0 0" mode="trackcom"/>
      <camera name="back" pos="-2.4 0 .6" xyaxes="0 -1 0 1 0 3" mode="trackcom"/>
      <joint name="rootz" axis="0 0 1" type="slide" limited="false" armature="0" damping="0"/>
      <joint name="rootx" axis="1 0 0" type="slide" limited="false" armature="0" damping="0"/>
      <joint name="rooty" axis="0 1 0" type="hinge" limited="false" armature="0" damping="0"/>
      <geom name="torso" fromto="0 0 -0.28 0 0 0.22" size="0.07"/>
      <geom name="head" type="sphere" material="effector" pos="0 0 0.4" size="0.1"/>

      <body name="right_thigh" pos="0 -.05 -0.3">
        <joint name="right_hip" range="-30 110"/>
        <geom name="right_thigh" fromto="0 0 0 0 0 -0.45" size="0.05"/>
        <body name="right_leg" pos="0 0 -0.45">
          <joint name="right_knee" range="-150 0"/>
          <geom name="right_leg" fromto="0 0 0 0 0 -0.5" size="0.04"/>
          <body name="right_foot" pos="0 0 -0.5">
            <joint name="right_ankle" range="-45 45"/>
            <geom name="right_foot" fromto="-0.05 0 0 0.15 0 0" size="0.05"/>
          </body>
        </body>
      </body>
      <body name="left_thigh" pos="0 .05 -0.3" childclass="left">
        <joint name="left_hip" range="-30 110"/>
        <geom name="left_thigh" fromto="0 0 0 0 0 -0.45" size="0.05"/>
        <body name="left_leg" pos="0 0 -0.45">
          <joint name="left_knee" range="-150 0"/>
          <geom name="left_leg" fromto="0 0 0 0 0 -0.5" size="0.04"/>
          <body name="left_foot" pos="0 0 -0.5">
            <joint name="left_ankle" range="-45 45"/>
            <geom name="left_foot" fromto="-0.05 0 0 0.15 0 0" size="0.05"/>
          </body>
        </body>
      </body>

      <body name="right_upper_arm" pos="0 -.1 0.18">
        <joint name="right_shoulder" range="-60 180"/>
        <geom name="right_upper_arm" fromto="0 0 0 0 0 -0.3" size="0.04"/>
        <body name="right_forearm" pos="0 0 -0.3">
          <joint name="right_elbow" range="0 150"/>
          <geom name="right_forearm" fromto="0 0 0 0 0 -0.25" size="0.035"/>
          <body name="right_hand" pos="0 0 -0.25">
            <geom name="right_hand" type="sphere" size="0.045"/>
          </body>
        </body>
      </body>
      <body name="left_upper_arm" pos="0 .1 0.18" childclass="left">
        <joint name="left_shoulder" range="-60 180"/>
        <geom name="left_upper_arm" fromto="0 0 0 0 0 -0.3" size="0.04"/>
        <body name="left_forearm" pos="0 0 -0.3">
          <joint name="left_elbow" range="0 150"/>
          <geom name="left_forearm" fromto="0 0 0 0 0 -0.25" size="0.035"/>
          <body name="left_hand" pos="0 0 -0.25">
            <geom name="left_hand" type="sphere" size="0.045"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <sensor>
    <subtreelinvel name="torso_subtreelinvel" body="torso"/>
  </sensor>

  <actuator>
    <motor name="right_hip" joint="right_hip" gear="100"/>
    <motor name="right_knee" joint="right_knee" gear="50"/>
    <motor name="right_ankle" joint="right_ankle" gear="20"/>
    <motor name="left_hip" joint="left_hip" gear="100"/>
    <motor name="left_knee" joint="left_knee" gear="50"/>
    <motor name="left_ankle" joint="left_ankle" gear="20"/>
    <motor name="right_shoulder" joint="right_shoulder" gear="20"/>
    <motor name="right_elbow" joint="right_elbow" gear="10"/>
    <motor name="left_shoulder" joint="left_shoulder" gear="20"/>
    <motor name="left_elbow" joint="left_elbow" gear="10"/>
  </actuator>
</mujoco>
