<!-- Schmalz-style bellows suction cup on a flange adapter, as a robosuite gripper.
     Local +z is the approach axis (from the flange towards the cup lip); the "eef" body sits on the lip.
     Sizes are defaults: SuctionCupGripper rewrites diameter and bellows length from the cell description.
     Geom groups: 1 = visual (rendered), 4 = collision (hidden from the camera and from the seal rays). -->
<mujoco model="schmalz_suction_cup">
  <worldbody>
    <body name="suction_cup" pos="0 0 0">
      <site name="ft_frame" pos="0 0 0" size="0.01" rgba="1 0 0 0" type="sphere" group="1"/>
      <inertial pos="0 0 0.04" mass="0.35" diaginertia="4e-4 4e-4 2e-4"/>
      <!-- flange adapter and vacuum line -->
      <geom name="adapter_vis" type="cylinder" pos="0 0 0.01" size="0.03 0.01" contype="0" conaffinity="0" group="1" rgba="0.55 0.55 0.58 1"/>
      <geom name="adapter_col" type="cylinder" pos="0 0 0.01" size="0.03 0.01" group="4" rgba="0.55 0.55 0.58 1"/>
      <geom name="shaft_vis" type="cylinder" pos="0 0 0.045" size="0.009 0.025" contype="0" conaffinity="0" group="1" rgba="0.2 0.2 0.22 1"/>
      <geom name="shaft_col" type="cylinder" pos="0 0 0.045" size="0.009 0.025" group="4" rgba="0.2 0.2 0.22 1"/>
      <!-- bellows: radius and half-length are set from the cell's cup diameter and bellows length -->
      <geom name="bellows_vis" type="cylinder" pos="0 0 0.08" size="0.015 0.01" contype="0" conaffinity="0" group="1" rgba="0.1 0.25 0.75 1"/>
      <geom name="bellows_col" type="cylinder" pos="0 0 0.08" size="0.015 0.01" group="4" friction="1.0 0.01 0.001" rgba="0.1 0.25 0.75 1"/>
      <body name="eef" pos="0 0 0.09" quat="1 0 0 0">
        <site name="grip_site" pos="0 0 0" size="0.004" rgba="1 0 0 0.5" type="sphere" group="1"/>
        <site name="ee_x" pos="0.1 0 0" size="0.005 .1" quat="0.707105 0 0.707108 0" rgba="1 0 0 0" type="cylinder" group="1"/>
        <site name="ee_y" pos="0 0.1 0" size="0.005 .1" quat="0.707105 0.707108 0 0" rgba="0 1 0 0" type="cylinder" group="1"/>
        <site name="ee_z" pos="0 0 0.1" size="0.005 .1" quat="1 0 0 0" rgba="0 0 1 0" type="cylinder" group="1"/>
        <site name="grip_site_cylinder" pos="0 0 0" size="0.005 10" rgba="0 1 0 0" type="cylinder" group="1"/>
      </body>
    </body>
  </worldbody>
  <sensor>
    <force name="force_ee" site="ft_frame"/>
    <torque name="torque_ee" site="ft_frame"/>
  </sensor>
</mujoco>
