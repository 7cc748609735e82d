<!--
  The e-puck, from the real robot's numbers (GCtronic specs and the Webots E-puck PROTO).
  Frame: +x forward, +y left, z up, origin on the floor below the axle centre.
  Body cylinder r = 0.037 m, h = 0.045 m; wheels r = 0.0205 m at y = +-0.026 m (axle 0.052 m);
  total mass 0.15 kg with the centre of mass 0.015 m up; two frictionless casters carry the body.
  ps0..ps7 are rangefinders along each site's +z axis at 0.033 m height; raw IR units are computed
  from their distances in swarm_clean/core/epuck.py (the real lookup table with its relative noise).
  Collision bits: 1 = ground (wheels, casters <-> floor), 2 = bodies (robot <-> robot, walls, obstacles).
-->
<mujoco model="epuck">
  <default>
    <default class="epuck">
      <geom contype="0" conaffinity="0" group="1"/>
      <default class="body">
        <geom type="cylinder" contype="2" conaffinity="2" condim="3" friction="0.3 0.005 0.0001"/>
      </default>
      <default class="wheel">
        <!-- the tyre's contact is a sphere of the wheel's radius: one analytic contact with the floor
             (a cylinder gives several, through the slower convex path); the cylinder is drawn -->
        <geom type="sphere" size="0.0205" contype="0" conaffinity="1" condim="3"
              friction="1.0 0.005 0.0001" group="3" rgba="0.15 0.15 0.15 0"/>
        <joint type="hinge" axis="0 1 0" damping="0.0001" armature="0.001"/>
      </default>
      <default class="caster">
        <geom type="sphere" size="0.004" contype="0" conaffinity="1" condim="1" priority="1" friction="0 0 0" rgba="0.3 0.3 0.3 1"/>
      </default>
      <default class="ir">
        <site type="sphere" size="0.002" rgba="0.9 0.2 0.2 1" group="4"/>
      </default>
      <default class="decor">
        <geom contype="0" conaffinity="0" group="1" mass="0"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="epuck">
      <inertial pos="0 0 0.015" mass="0.13" diaginertia="7.5e-5 7.5e-5 8.9e-5"/>
      <geom name="shell" class="body" size="0.037 0.0225" pos="0 0 0.0265" rgba="0.2 0.6 0.3 1"/>
      <geom name="heading_mark" class="decor" type="box" size="0.014 0.006 0.001" pos="0.018 0 0.0495"
            rgba="0.05 0.05 0.05 1"/>
      <geom name="caster_front" class="caster" pos="0.028 0 0.004"/>
      <geom name="caster_back" class="caster" pos="-0.028 0 0.004"/>
      <camera name="chase" pos="-0.25 0 0.18" xyaxes="0 -1 0 0.55 0 0.83" fovy="60"/>

      <site name="ps0" class="ir" pos="0.030 -0.010 0.033" zaxis="0.9553 -0.2957 0"/>
      <site name="ps1" class="ir" pos="0.022 -0.025 0.033" zaxis="0.6959 -0.7181 0"/>
      <site name="ps2" class="ir" pos="0.000 -0.031 0.033" zaxis="0 -1 0"/>
      <site name="ps3" class="ir" pos="-0.030 -0.015 0.033" zaxis="-0.8788 -0.4772 0"/>
      <site name="ps4" class="ir" pos="-0.030 0.015 0.033" zaxis="-0.8763 0.4818 0"/>
      <site name="ps5" class="ir" pos="0.000 0.031 0.033" zaxis="0 1 0"/>
      <site name="ps6" class="ir" pos="0.022 0.025 0.033" zaxis="0.6972 0.7169 0"/>
      <site name="ps7" class="ir" pos="0.030 0.010 0.033" zaxis="0.9557 0.2940 0"/>

      <body name="left_wheel" pos="0 0.026 0.0205">
        <joint name="left_wheel" class="wheel"/>
        <geom name="left_wheel" class="wheel" mass="0.01"/>
        <geom name="left_tyre" class="decor" type="cylinder" size="0.0205 0.0025" zaxis="0 1 0" rgba="0.15 0.15 0.15 1"/>
      </body>
      <body name="right_wheel" pos="0 -0.026 0.0205">
        <joint name="right_wheel" class="wheel"/>
        <geom name="right_wheel" class="wheel" mass="0.01"/>
        <geom name="right_tyre" class="decor" type="cylinder" size="0.0205 0.0025" zaxis="0 1 0" rgba="0.15 0.15 0.15 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- velocity servos on the wheel hinges, limited to the e-puck's 6.28 rad/s -->
    <velocity name="left_wheel" joint="left_wheel" kv="0.1" ctrlrange="-6.28 6.28" forcerange="-0.1 0.1"/>
    <velocity name="right_wheel" joint="right_wheel" kv="0.1" ctrlrange="-6.28 6.28" forcerange="-0.1 0.1"/>
  </actuator>

  <sensor>
    <rangefinder name="ps0" site="ps0"/>
    <rangefinder name="ps1" site="ps1"/>
    <rangefinder name="ps2" site="ps2"/>
    <rangefinder name="ps3" site="ps3"/>
    <rangefinder name="ps4" site="ps4"/>
    <rangefinder name="ps5" site="ps5"/>
    <rangefinder name="ps6" site="ps6"/>
    <rangefinder name="ps7" site="ps7"/>
    <jointpos name="left_encoder" joint="left_wheel"/>
    <jointpos name="right_encoder" joint="right_wheel"/>
  </sensor>
</mujoco>
