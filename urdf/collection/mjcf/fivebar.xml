<!-- A planar five-bar linkage (pkm_pin's own test robot, BSD-3-Clause): two motors on the
     base at x = -/+0.1 m, arms 0.2 m, forearms 0.25 m, joined at the tip by an <equality><connect>.
     The body rotations put the neutral configuration (all joint angles 0) in an assembled,
     non-singular pose: arms at 225 and -45 deg in the x-z plane, the tip at z = -0.206349999782 m. -->
<mujoco model="fivebar">
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body name="left_arm" pos="-0.1 0 0" euler="0 -225 0">
      <joint name="motor_left" type="hinge" axis="0 1 0"/>
      <inertial pos="0.1 0 0" mass="0.2" diaginertia="1e-5 7e-4 7e-4"/>
      <body name="left_forearm" pos="0.2 0 0" euler="0 240.053126666 0">
        <joint name="elbow_left" type="hinge" axis="0 1 0"/>
        <inertial pos="0.125 0 0" mass="0.1" diaginertia="1e-5 5.3e-4 5.3e-4"/>
      </body>
    </body>
    <body name="right_arm" pos="0.1 0 0" euler="0 45 0">
      <joint name="motor_right" type="hinge" axis="0 1 0"/>
      <inertial pos="0.1 0 0" mass="0.2" diaginertia="1e-5 7e-4 7e-4"/>
      <body name="right_forearm" pos="0.2 0 0" euler="0 119.946873334 0">
        <joint name="elbow_right" type="hinge" axis="0 1 0"/>
        <inertial pos="0.125 0 0" mass="0.1" diaginertia="1e-5 5.3e-4 5.3e-4"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="tip" body1="left_forearm" body2="right_forearm" anchor="0.25 0 0"/>
  </equality>
  <actuator>
    <motor joint="motor_left"/>
    <motor joint="motor_right"/>
  </actuator>
</mujoco>
