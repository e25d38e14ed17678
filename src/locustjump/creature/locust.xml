<!-- A locust-like jumper at three times adult size (see docs/model.md for why).
     Units: metres, kilograms, seconds, degrees.
     Every geom has density 300 kg/m^3 (the paper's figure); masses follow from
     volume. Joint angles are zero in the crouched start posture (the paper's
     Fig. 3), so "back to the initial posture" means "back to zero".
     Front and hind legs only (the middle legs of the sibling paper were
     passive; we leave them out). Legs are mirrored left/right; the controller drives each pair with one
     command. Only the creature-floor contacts are simulated (contype 1,
     conaffinity 0 on the creature): leg segments pass through each other. -->
<mujoco model="locust">
  <compiler angle="degree" autolimits="true"/>
  <!-- The timestep and integrator are set from the config (physics.timestep,
       physics.integrator); the timestep must divide the 1/120 s control step.
       These are the defaults, for viewing the file on its own. -->
  <option timestep="0.0010416666666666667" integrator="RK4" cone="elliptic" gravity="0 0 -9.81"/>
  <size memory="1M"/>

  <visual>
    <global offwidth="640" offheight="480"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.82 0.80 0.72" rgb2="0.62 0.60 0.52" mark="edge" markrgb="0.3 0.3 0.3"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.95 0.97 1" width="256" height="256"/>
    <material name="ground" texture="grid" texrepeat="20 20" texuniform="true"/>
    <material name="cuticle" rgba="0.45 0.55 0.25 1"/>
    <material name="leg" rgba="0.55 0.60 0.30 1"/>
    <material name="foot" rgba="0.35 0.25 0.15 1"/>
  </asset>

  <default>
    <geom density="300" contype="1" conaffinity="0" condim="3" friction="1.0 0.005 0.0001"
          solref="0.02 1" solimp="0.95 0.99 0.001"/>
    <joint type="hinge" axis="0 1 0" limited="true" armature="1.25e-6" damping="1e-5"/>
    <site size="0.005" rgba="1 0 0 0.2" group="3"/>
    <default class="thin">
      <geom type="capsule" size="0.002" material="leg"/>
    </default>
    <default class="foot">
      <geom type="sphere" size="0.0027" material="foot" friction="1.2 0.005 0.0001"/>
    </default>
    <default class="hind">
      <position kp="0.3" dampratio="1" forcerange="-0.3 0.3"/>
    </default>
    <default class="front">
      <position kp="0.05" dampratio="1" forcerange="-0.05 0.05"/>
    </default>
    <default class="hind_joint">
      <joint armature="5e-6"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.15" material="ground" contype="1" conaffinity="1"/>

    <body name="torso" pos="0 0 0.0204">
      <freejoint name="root"/>
      <camera name="track" mode="trackcom" pos="-0.1 -0.45 0.16" xyaxes="0.976 -0.217 0 0.07 0.315 0.946"/>
      <camera name="side" mode="trackcom" pos="0 -0.38 0.03" xyaxes="1 0 0 0 0.05 1"/>
      <geom name="head" type="sphere" size="0.012" pos="0.057 0 0.003" material="cuticle"/>
      <geom name="thorax" type="capsule" fromto="0 0 0 0.039 0 0" size="0.015" material="cuticle"/>
      <geom name="abdomen" type="capsule" fromto="-0.009 0 0 -0.072 0 0" size="0.0114" material="cuticle"/>
      <site name="imu" pos="0 0 0"/>

      <!-- Front legs: coxa (theta1), femur (theta2), tibia (theta3). -->
      <body name="front_coxa_left" pos="0.033 0.0135 -0.006" euler="25 0 0">
        <joint name="theta1_left" range="-30 30"/>
        <geom name="front_coxa_left" class="thin" fromto="0 0 0 0.0015 0 -0.006"/>
        <body name="front_femur_left" pos="0.0015 0 -0.006">
          <joint name="theta2_left" range="-40 40"/>
          <geom name="front_femur_left" class="thin" fromto="0 0 0 0.018 0 0.0105"/>
          <body name="front_tibia_left" pos="0.018 0 0.0105">
            <joint name="theta3_left" range="-40 60"/>
            <geom name="front_tibia_left" class="thin" fromto="0 0 0 0.006 0 -0.0177"/>
            <geom name="front_foot_left" class="foot" pos="0.006 0 -0.0177"/>
            <site name="front_foot_left" pos="0.006 0 -0.0177"/>
          </body>
        </body>
      </body>
      <body name="front_coxa_right" pos="0.033 -0.0135 -0.006" euler="-25 0 0">
        <joint name="theta1_right" range="-30 30"/>
        <geom name="front_coxa_right" class="thin" fromto="0 0 0 0.0015 0 -0.006"/>
        <body name="front_femur_right" pos="0.0015 0 -0.006">
          <joint name="theta2_right" range="-40 40"/>
          <geom name="front_femur_right" class="thin" fromto="0 0 0 0.018 0 0.0105"/>
          <body name="front_tibia_right" pos="0.018 0 0.0105">
            <joint name="theta3_right" range="-40 60"/>
            <geom name="front_tibia_right" class="thin" fromto="0 0 0 0.006 0 -0.0177"/>
            <geom name="front_foot_right" class="foot" pos="0.006 0 -0.0177"/>
            <site name="front_foot_right" pos="0.006 0 -0.0177"/>
          </body>
        </body>
      </body>

      <!-- Hind legs: body-femur (phi1, positive depresses the femur) and
           femur-tibia (phi2, positive extends the tibia). In the crouch the
           femur points back and up, the tibia folded under it. -->
      <body name="hind_femur_left" pos="-0.006 0.0165 -0.003" euler="15 0 0">
        <joint name="phi1_left" class="hind_joint" axis="0 -1 0" range="-20 80"/>
        <geom name="hind_femur_left" type="capsule" fromto="0 0 0 -0.0591 0 0.0414" size="0.0042" material="leg"/>
        <body name="hind_tibia_left" pos="-0.0591 0 0.0414">
          <joint name="phi2_left" class="hind_joint" range="0 150"/>
          <geom name="hind_tibia_left" class="thin" fromto="0 0 0 0.0396 0 -0.0564"/>
          <geom name="hind_foot_left" class="foot" pos="0.0396 0 -0.0564"/>
          <site name="hind_foot_left" pos="0.0396 0 -0.0564"/>
        </body>
      </body>
      <body name="hind_femur_right" pos="-0.006 -0.0165 -0.003" euler="-15 0 0">
        <joint name="phi1_right" class="hind_joint" axis="0 -1 0" range="-20 80"/>
        <geom name="hind_femur_right" type="capsule" fromto="0 0 0 -0.0591 0 0.0414" size="0.0042" material="leg"/>
        <body name="hind_tibia_right" pos="-0.0591 0 0.0414">
          <joint name="phi2_right" class="hind_joint" range="0 150"/>
          <geom name="hind_tibia_right" class="thin" fromto="0 0 0 0.0396 0 -0.0564"/>
          <geom name="hind_foot_right" class="foot" pos="0.0396 0 -0.0564"/>
          <site name="hind_foot_right" pos="0.0396 0 -0.0564"/>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- One position actuator per joint; the controller writes the same command
       to the left and right actuator of a pair. Force limits: see docs/model.md. -->
  <actuator>
    <position name="theta1_left" joint="theta1_left" class="front"/>
    <position name="theta1_right" joint="theta1_right" class="front"/>
    <position name="theta2_left" joint="theta2_left" class="front"/>
    <position name="theta2_right" joint="theta2_right" class="front"/>
    <position name="theta3_left" joint="theta3_left" class="front"/>
    <position name="theta3_right" joint="theta3_right" class="front"/>
    <position name="phi1_left" joint="phi1_left" class="hind"/>
    <position name="phi1_right" joint="phi1_right" class="hind"/>
    <position name="phi2_left" joint="phi2_left" class="hind"/>
    <position name="phi2_right" joint="phi2_right" class="hind"/>
  </actuator>

  <sensor>
    <touch name="touch_front_left" site="front_foot_left"/>
    <touch name="touch_front_right" site="front_foot_right"/>
    <touch name="touch_hind_left" site="hind_foot_left"/>
    <touch name="touch_hind_right" site="hind_foot_right"/>
    <!-- Number of creature-floor contacts: zero means airborne. -->
    <contact name="ground_contacts" subtree1="torso" geom2="floor" data="found" reduce="netforce" num="1"/>
    <!-- load_model adds com_velocity, the centre-of-mass velocity, to any model. -->
  </sensor>
</mujoco>
