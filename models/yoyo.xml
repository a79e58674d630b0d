<!--
  Yo-yo on a string held by a robot fingertip (Kojima & Iwase, TABLE II; SI units).

  The winding string is a kinematic chain (MuJoCo tendons wrap less than one turn):
    hand (vertical slide y_t) -> swing (string angle theta_s, + out-of-plane swing)
    -> twist (torsion about the string axis) -> length (unwound length L, + elastic stretch)
    -> gimbal (tilt of the axle about the string end: wobble)
    -> pivot (rolling angle phi about the string end) -> lever (lever arm rho)
    -> yoyo (spin hinge psi; mass m, spin inertia J).
  The spool is exact through joint equalities with polycoef (L quadratic, rho linear in psi),
  one set per phase; twin/ switches them at run time (eq_active):
    right       theta = psi            L = r_s psi - l_w psi^2/4pi, rho = r_s - l_w psi/2pi, phi = 0
    transition  theta = theta_b + phi  L = l, rho = r, psi = theta_b
    left        theta = psi + pi       L, rho mirrored about theta_b, phi = pi
  so theta = psi + phi in every phase. Every number twin/mjcf.py writes from the config (through
  MjSpec, which also removes the joints of effects that are switched off) is the config default
  here, to the last digit (the spool's polycoef derive from r, l, l_w): yoyo/config.py is the one
  source of TABLE II, tests/twin/test_table2.py checks this file against it.
  Coordinates: x horizontal, z up; the motion plane is x-z (the analytic model's x-y).
-->
<mujoco model="yoyo">
  <compiler angle="radian" autolimits="true"/>

  <!-- The spool equalities must be stiff: twin/mjcf.py overwrites dof_invweight0 of the chain
       joints after compiling (the near-massless links make the compiled ones, and the exact
       diagonal, huge where the lever and the string become parallel, i.e. soft constraints). -->
  <option timestep="0.00025" integrator="discrete" cone="elliptic" solver="Newton" iterations="50"
          tolerance="1e-12">
    <flag energy="enable"/>
  </option>

  <default>
    <default class="yoyo">
      <!-- near-massless chain links; all motion is carried by the yo-yo and the hand -->
      <joint armature="0" damping="0"/>
      <equality solref="0.0005 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" density="0" contype="1" conaffinity="1" condim="3" friction="0.3 0.005 0.0001"
              solref="0.002 1"/>
      </default>
      <default class="string">
        <site group="2" size="0.0005" rgba="0.9 0.9 0.8 1"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="body_red" rgba="0.8 0.1 0.1 1"/>
    <material name="axle_grey" rgba="0.6 0.6 0.6 1"/>
    <material name="hand_skin" rgba="0.9 0.75 0.6 1"/>
  </asset>

  <worldbody>
    <body name="hand" pos="0 0 0" childclass="yoyo">
      <inertial pos="0 0 0" mass="52e-6" diaginertia="1e-10 1e-10 1e-10"/>
      <joint name="hand_y" type="slide" axis="0 0 1"/>
      <geom name="finger" class="visual" type="capsule" fromto="0 0 0.004 0 0 0.06" size="0.006"
            material="hand_skin"/>
      <!-- the fingertip pad the discs hit when the yo-yo over-climbs -->
      <geom name="hand_pad" class="collision" type="box" pos="0 0 0.036" size="0.03 0.02 0.004"/>
      <site name="hand_site" class="string" pos="0 0 0"/>
      <body name="swing">
        <!-- inertia about y: J_s, the string-angle inertia of the analytic model -->
        <inertial pos="0 0 0" mass="1e-8" diaginertia="1e-7 1e-7 1e-12"/>
        <joint name="swing" type="hinge" axis="0 -1 0" damping="0.1"/>
        <joint name="swing_out" type="hinge" axis="1 0 0" damping="0.1"/>
        <site name="string_top" class="string"/>
        <body name="twist">
          <inertial pos="0 0 0" mass="1e-8" diaginertia="1e-12 1e-12 1e-12"/>
          <joint name="twist" type="hinge" axis="0 0 1" stiffness="2e-4" damping="2e-5"/>
          <body name="length">
            <inertial pos="0 0 0" mass="1e-8" diaginertia="1e-12 1e-12 1e-12"/>
            <joint name="length" type="slide" axis="0 0 -1"/>
            <body name="stretch">
            <inertial pos="0 0 0" mass="1e-8" diaginertia="1e-12 1e-12 1e-12"/>
            <!-- tension-only elastic string: a soft upper limit (negative solref = stiffness, damping,
                 here 2000 N/m and 0.5 N s/m scaled by the invweight twin/mjcf.py writes, 1e-2 / m) -->
            <joint name="stretch" type="slide" axis="0 0 -1" range="-1 0"
                   solreflimit="-384.61538461538464 -0.09615384615384616"
                   solimplimit="0.0001 0.0001 0.001 0.5 2"/>
            <!-- wobble: the axle tilts about the horizontal line through the string end that is
                 perpendicular to the string (always perpendicular to the twist axis) -->
            <body name="gimbal">
            <inertial pos="0 0 0" mass="1e-8" diaginertia="1e-12 1e-12 1e-12"/>
            <joint name="tilt" type="hinge" axis="1 0 0" stiffness="0.005" damping="1e-4"/>
            <body name="pivot">
              <inertial pos="0 0 0" mass="1e-8" diaginertia="1e-12 1e-12 1e-12"/>
              <joint name="pivot" type="hinge" axis="0 1 0"/>
              <site name="string_end" class="string"/>
              <body name="lever">
                <inertial pos="0 0 0" mass="1e-8" diaginertia="1e-12 1e-12 1e-12"/>
                <joint name="lever" type="slide" axis="1 0 0"/>
                  <body name="yoyo">
                    <!-- spin axis y: J; transverse: J_t = 0.6 J (rim-weighted discs); the centre
                         of mass 0.2 mm off the spin axis (plant.mass_offset) -->
                    <inertial pos="0.0002 0 0" mass="0.052" diaginertia="3.6e-5 6e-5 3.6e-5"/>
                    <joint name="spin" type="hinge" axis="0 1 0"/>
                    <geom name="axle" class="visual" type="cylinder" size="0.01 0.002"
                          quat="0.7071068 0.7071068 0 0" material="axle_grey"/>
                    <geom name="disc_left" class="visual" type="cylinder" size="0.028 0.006"
                          pos="0 -0.008 0" quat="0.7071068 0.7071068 0 0" material="body_red"/>
                    <geom name="disc_right" class="visual" type="cylinder" size="0.028 0.006"
                          pos="0 0.008 0" quat="0.7071068 0.7071068 0 0" material="body_red"/>
                    <geom name="disc_left_collision" class="collision" type="cylinder"
                          size="0.028 0.006" pos="0 -0.008 0" quat="0.7071068 0.7071068 0 0"/>
                    <geom name="disc_right_collision" class="collision" type="cylinder"
                          size="0.028 0.006" pos="0 0.008 0" quat="0.7071068 0.7071068 0 0"/>
                    <site name="yoyo_centre" class="string"/>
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

  <tendon>
    <!-- the string: hand to the point where it leaves the axle (L + stretch), rendered and sensed -->
    <spatial name="string" class="yoyo" width="0.0005" rgba="0.95 0.95 0.85 1">
      <site site="string_top"/>
      <site site="string_end"/>
    </spatial>
    <!-- theta = psi + phi in every phase: the unwinding angle, where the axle friction acts -->
    <fixed name="theta" class="yoyo" frictionloss="2e-05">
      <joint joint="spin" coef="1"/>
      <joint joint="pivot" coef="1"/>
    </fixed>
  </tendon>

  <equality>
    <!-- right phase (psi = theta): L = r_s psi - l_w psi^2 / 4pi, rho = r_s - l_w psi / 2pi -->
    <joint name="right_length" class="yoyo" joint1="length" joint2="spin"
           polycoef="0 0.011393267211043993 -7.957747154594768e-05 0 0"/>
    <joint name="right_lever" class="yoyo" joint1="lever" joint2="spin"
           polycoef="0.011393267211043993 -0.00015915494309189535 0 0 0"/>
    <joint name="right_pivot" class="yoyo" joint1="pivot" polycoef="0 0 0 0 0"/>
    <!-- transition (theta = theta_b + phi): the centre swings about the string end -->
    <joint name="transition_length" class="yoyo" joint1="length" polycoef="0.09364 0 0 0 0" active="false"/>
    <joint name="transition_lever" class="yoyo" joint1="lever" polycoef="0.010 0 0 0 0" active="false"/>
    <joint name="transition_spin" class="yoyo" joint1="spin" polycoef="8.754156069406694 0 0 0 0"
           active="false"/>
    <!-- left phase (theta_l = psi - theta_b): the mirror of the unwinding -->
    <joint name="left_length" class="yoyo" joint1="length" joint2="spin"
           polycoef="0.1750831213881339 -0.008606732788956007 -7.957747154594768e-05 0 0" active="false"/>
    <joint name="left_lever" class="yoyo" joint1="lever" joint2="spin"
           polycoef="0.008606732788956007 0.00015915494309189535 0 0 0" active="false"/>
    <joint name="left_pivot" class="yoyo" joint1="pivot" polycoef="3.141592653589793 0 0 0 0" active="false"/>
  </equality>

  <actuator>
    <!-- holding servo (PD to the reference y0) and the controller's pull with the feedforward -->
    <position name="hand_servo" class="yoyo" joint="hand_y" kp="300" kv="6"/>
    <motor name="hand_force" class="yoyo" joint="hand_y" gear="1"/>
    <!-- spin friction -e R(theta) theta_dot: gain -e theta_dot (affine in velocity), ctrl = R -->
    <general name="spin_friction" class="yoyo" tendon="theta" gaintype="affine" gainprm="0 0 -0.00065"
             biastype="none"/>
  </actuator>

  <sensor>
    <force name="string_force" site="string_top"/>
    <tendonpos name="string_length" tendon="string"/>
    <jointlimitfrc name="string_elastic_tension" joint="stretch"/>
    <framepos name="yoyo_pos" objtype="site" objname="yoyo_centre"/>
    <framequat name="yoyo_quat" objtype="body" objname="yoyo"/>
    <jointpos name="hand_pos" joint="hand_y"/>
    <jointvel name="hand_vel" joint="hand_y"/>
  </sensor>

  <keyframe>
    <!-- fully wound (the lever arm at r_s), at rest, string vertical -->
    <key name="rest" qpos="0 0 0 0 0 0 0 0 0.011393267211043993 0"/>
  </keyframe>
</mujoco>
