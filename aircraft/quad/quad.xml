<?xml version="1.0"?>
<!--
  Parrot Mambo quadrotor, X layout, flown by JSBSim on four motor duties.

  This file is the airframe's single parameter set: the Python side (aircraft/quad/params.py,
  QuadParams) reads mass, inertia, rotor geometry, rotor, motor and battery constants, the
  ground contacts and the battery's open-circuit voltage table from it, so no number is written
  twice. The propulsion system propulsion.xml beside it is GENERATED from this file
  (python -m aircraft.quad.propulsion_xml) and its Python reference is
  aircraft.quad.propulsion.step_propulsion (tests/test_quad_model.py compares them step by step).

  Sources, written [key] below:
    [MW]   MathWorks Aerospace Blockset, Parrot minidrone model: asbQuadcopter vehicleVars.m
           (c) 2013-2017 The MathWorks, derived from P. Corke's Robotics Toolbox and F. Riether's
           Rolling Spider model; the same numbers ship in Parrot's RollingSpiderEdu toolbox.
           Case 'Mambo': mass, inertia; Airframe.d = 0.0624 m, xy = d sqrt(2)/2, h = -0.015876 m;
           Rotor.radius 0.033 m, Ct 0.0107, Cq = Ct sqrt(Ct/2), bladeMass 3.75e-4 kg,
           bladeInertia = bladeMass r^2/4; b = Ct rho A r^2, k = Cq rho A r^3;
           Motor.commandToW2Gain 13840.8 (rad/s)^2 per command, maxLimit 500, so the full-speed
           omega = sqrt(500 x 13840.8) = 2630.7 rad/s. Air density 1.184 kg/m3 (25 degC, sea level).
    [A20]  J. B. Andersen, Quadrotor control, Aarhus University 2020 (papers/001): the same
           mass and inertia (table 2.1).
    [MS09] P. Martin, E. Salauen, The true role of accelerometer feedback in quadrotor control,
           2009 (papers/002): rotor drag eq. 1 and 6, f1 = 4 lambda1 omega_bar / m = 0.25 1/s.
    [BC720] Bitcraze, "4 x 7x20 mm DC-motor" datasheet (github.com/bitcraze/hardware,
           src/products/motor-4x-7x20mm/datasheet/index.md, v1 2022-11-28): brushed coreless
           7 x 20 mm, 3.6 g, Kv 13 000 rpm/V (+-15 %), rated 3.4 V, 2.6 A max, terminal
           resistance 0.75 Ohm (+-20 %). No 8.5 x 20 mm ("8520") datasheet with a resistance
           could be found; this is the closest published coreless flight motor of the Mambo's
           class. It gives no no-load current, inductance or rotor inertia.
    [BCT]  Bitcraze, Crazyflie 2.0 thrust investigation (wiki.bitcraze.io/misc:investigations:thrust,
           also crazyflie-firmware docs "PWM to thrust"): battery current and terminal voltage of
           a 1S 250 mAh Crazyflie at 11 PWM steps, 0.24 A / 4.01 V ... 2.39 A / 3.65 V; their
           least-squares slope is 0.175 Ohm (cell + connector + board wiring).
    [AMP]  AMPOW, "LiPo voltage chart" (blog.ampow.com/lipo-voltage-chart), 1S resting voltage
           against state of charge, 0 % 3.27 V ... 100 % 4.20 V in 5 % steps.
    [DID]  DIDEL SA, "Motor specifications" (didel.com/microkit/moteurs/Motors.html): coreless
           motors below 12 mm; the no-load current is 2 % (MS08) to 30 % (MK04) of the stall current.
    [EST]  Estimate made for this model, with its reasoning beside it (the datasheet leaves the
           value open). docs/quad-model.md lists each one and what it was adjusted for.

  Frames and signs. Body axes are JSBSim's (x forward, y right, z down), origin at the CG.
  JSBSim's structural frame, in which every <location> below is written, has x AFT, y right and
  z UP, with the CG at its origin: a body point (xb, yb, zb) is written (-xb, yb, -zb).
  Rotors in PX4's quad-X order, the order of HIL_ACTUATOR_CONTROLS controls[0..3]; properties
  number them motor1..motor4 in that order (motorN is channel N-1):
    motor1  channel 0  front-right  CCW seen from above
    motor2  channel 1  rear-left    CCW
    motor3  channel 2  front-left   CW
    motor4  channel 3  rear-right   CW
  A rotor spinning CCW seen from above has its angular velocity along -z (up); the motor's
  reaction on its stator turns the airframe CW seen from above: a positive yaw moment (nose
  right) for motor1 and motor2.

  Command: propulsion/motorN/duty-cmd-norm, the PWM duty V_N / V_batt in 0..1, applied to the
  battery's terminal voltage (which sags under the total current). Failsafe: 0.
-->
<fdm_config name="quad" version="2.0" release="ALPHA"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author>flightnode project</author>
    <filecreationdate>2026-12-16</filecreationdate>
    <version>1.0</version>
    <description>Parrot Mambo quadrotor (X), four brushed coreless motors on a 1S LiPo</description>
    <reference refID="MW" author="The MathWorks" title="Aerospace Blockset asbQuadcopter, vehicleVars.m (Parrot minidrone)" date="2017"/>
    <reference refID="A20" author="J. B. Andersen" title="Quadrotor control, Aarhus University" date="2020"/>
    <reference refID="MS09" author="P. Martin, E. Salauen" title="The true role of accelerometer feedback in quadrotor control" date="2009"/>
    <reference refID="BC720" author="Bitcraze" title="4 x 7x20 mm DC-motor datasheet" date="2022"/>
    <reference refID="BCT" author="Bitcraze" title="Crazyflie 2.0 thrust investigation (PWM to thrust)" date="2015"/>
    <reference refID="AMP" author="AMPOW" title="LiPo voltage chart" date="n.d."/>
    <reference refID="DID" author="DIDEL SA" title="Motor specifications (coreless motors below 12 mm)" date="n.d."/>
  </fileheader>

  <!-- Reference geometry: no aerodynamic coefficient uses it (the frame's drag is neglected, as
       in [MW] (Cdx = Cdy = 0) and [MS09] section II-B); JSBSim requires the element. The
       values are the Mambo's size: about 0.18 m across [EST], the rotor disc area 0.00342 m2. -->
  <metrics>
    <wingarea unit="M2"> 0.00342 </wingarea>
    <wingspan unit="M"> 0.18 </wingspan>
    <chord unit="M"> 0.05 </chord>
    <htailarea unit="M2"> 0.0 </htailarea>
    <htailarm unit="M"> 0.0 </htailarm>
    <vtailarea unit="M2"> 0.0 </vtailarea>
    <vtailarm unit="M"> 0.0 </vtailarm>
    <location name="AERORP" unit="M"> <x> 0.0 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
    <!-- The accelerometer sits at the CG: accelerations/a-pilot-* is the CG's specific force. -->
    <location name="EYEPOINT" unit="M"> <x> 0.0 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
    <location name="VRP" unit="M"> <x> 0.0 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
  </metrics>

  <!-- Mass and inertia [MW] case 'Mambo' (also [A20] table 2.1): m = 0.063 kg with its battery,
       J = diag(5.82857e-5, 7.16914e-5, 1.0e-4) kg.m2, principal axes. -->
  <mass_balance>
    <ixx unit="KG*M2"> 5.82857e-5 </ixx>
    <iyy unit="KG*M2"> 7.16914e-5 </iyy>
    <izz unit="KG*M2"> 1.0e-4 </izz>
    <emptywt unit="KG"> 0.063 </emptywt>
    <location name="CG" unit="M"> <x> 0.0 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
  </mass_balance>

  <!-- Four feet under the rotor arms, 25 mm below the CG [EST: the Mambo stands about 4 cm tall,
       its CG near the battery in the middle of the body]. Springs sized from the mass: 1 mm static
       compression, so the four together give K = m g / 1 mm = 617.8 N/m, 154.45 N/m each, a
       vertical natural frequency sqrt(K/m) = 99 rad/s (a 63 ms period, 63 physics steps); each
       foot's damper c = sqrt(k m) = 3.119 N.s/m makes the vertical mode critically damped while
       compressing (total 4c = 2 sqrt(K m)). A floor cannot pull: JSBSim drops a contact force
       that would pull the airframe down, and with critical damping also in rebound that cut lets
       a hard landing (0.5 m drop, 3.1 m/s) lift the feet 0.4 mm off the floor; twice the damping
       while extending (zeta = 2, 6.238 N.s/m) keeps them on it (tests/test_quad_model.py).
       Friction of plastic feet on a floor [EST]. Four more contacts on top, over the rotor hubs
       26 mm above the CG (the motor caps, 10 mm above the rotor plane [EST]), with the same
       springs, so that a quadrotor upside down rests on them instead of sinking through the
       floor (the rotor blades' rims are not contacts). -->
  <ground_reactions>
    <contact type="STRUCTURE" name="foot-front-right">
      <location unit="M"> <x> -0.0441235 </x> <y> 0.0441235 </y> <z> -0.025 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 154.45 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 3.119 </damping_coeff>
      <damping_coeff_rebound unit="N/M/SEC"> 6.238 </damping_coeff_rebound>
    </contact>
    <contact type="STRUCTURE" name="foot-rear-left">
      <location unit="M"> <x> 0.0441235 </x> <y> -0.0441235 </y> <z> -0.025 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 154.45 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 3.119 </damping_coeff>
      <damping_coeff_rebound unit="N/M/SEC"> 6.238 </damping_coeff_rebound>
    </contact>
    <contact type="STRUCTURE" name="foot-front-left">
      <location unit="M"> <x> -0.0441235 </x> <y> -0.0441235 </y> <z> -0.025 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 154.45 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 3.119 </damping_coeff>
      <damping_coeff_rebound unit="N/M/SEC"> 6.238 </damping_coeff_rebound>
    </contact>
    <contact type="STRUCTURE" name="foot-rear-right">
      <location unit="M"> <x> 0.0441235 </x> <y> 0.0441235 </y> <z> -0.025 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 154.45 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 3.119 </damping_coeff>
      <damping_coeff_rebound unit="N/M/SEC"> 6.238 </damping_coeff_rebound>
    </contact>
    <contact type="STRUCTURE" name="top-front-right">
      <location unit="M"> <x> -0.0441235 </x> <y> 0.0441235 </y> <z> 0.026 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 154.45 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 3.119 </damping_coeff>
      <damping_coeff_rebound unit="N/M/SEC"> 6.238 </damping_coeff_rebound>
    </contact>
    <contact type="STRUCTURE" name="top-rear-left">
      <location unit="M"> <x> 0.0441235 </x> <y> -0.0441235 </y> <z> 0.026 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 154.45 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 3.119 </damping_coeff>
      <damping_coeff_rebound unit="N/M/SEC"> 6.238 </damping_coeff_rebound>
    </contact>
    <contact type="STRUCTURE" name="top-front-left">
      <location unit="M"> <x> -0.0441235 </x> <y> -0.0441235 </y> <z> 0.026 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 154.45 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 3.119 </damping_coeff>
      <damping_coeff_rebound unit="N/M/SEC"> 6.238 </damping_coeff_rebound>
    </contact>
    <contact type="STRUCTURE" name="top-rear-right">
      <location unit="M"> <x> 0.0441235 </x> <y> 0.0441235 </y> <z> 0.026 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 154.45 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 3.119 </damping_coeff>
      <damping_coeff_rebound unit="N/M/SEC"> 6.238 </damping_coeff_rebound>
    </contact>
  </ground_reactions>

  <!-- Propulsion constants, read by aircraft/quad/params.py and used by propulsion.xml. -->
  <system name="quad-propulsion-parameters">
    <!-- Rotor [MW]: radius, thrust coefficient (thrust = Ct rho A r^2 omega^2, A = pi r^2; the
         torque coefficient Cq = Ct sqrt(Ct/2) is derived from it in propulsion.xml), and the
         propeller's inertia bladeMass r^2 / 4 = 3.75e-4 x 0.033^2 / 4 kg.m2. -->
    <property value="0.033"> propulsion/rotor-radius-m </property>
    <property value="0.0107"> propulsion/rotor-thrust-coeff </property>
    <property value="1.0209375e-7"> propulsion/propeller-inertia-kgm2 </property>
    <!-- Density at which [MW] states its coefficients (25 degC at sea level): the parameter
         checks (can it hover? can the battery lift it?) use it. The flight uses JSBSim's air. -->
    <property value="1.184"> propulsion/reference-air-density-kgpm3 </property>
    <!-- Rotor drag [MS09] eq. 1 and 6: a force -lambda1 omega_i V_perp at each rotor, V_perp the
         air-relative velocity of the rotor hub in the rotor plane. lambda1 = f1 m / (4 omega_bar)
         with the paper's f1 = 0.25 1/s and the hover speed omega_bar = 1809 rad/s of [MW] at
         1.184 kg/m3: 0.25 x 0.063 / (4 x 1809) = 2.177e-6 kg/rad. (The Crazyflie's identified
         in-plane drag 1.0251e-6 kg/rad, Foerster 2015 via RotorPy, scaled by the rotor radius
         squared (33 / 23.1)^2 gives 2.09e-6.) -->
    <property value="2.18e-6"> propulsion/rotor-drag-coeff-kg_per_rad </property>

    <!-- Motor: brushed coreless DC motor [BC720] Kv and terminal resistance, datasheet centre
         values, unchanged. Kt = 1/Kv (SI). -->
    <property value="13000.0"> propulsion/motor-kv-rpm_per_v </property>
    <property value="0.75"> propulsion/motor-resistance-ohm </property>
    <!-- [EST] Winding inductance: [BC720] gives none; coreless (ironless) windings have
         electrical time constants L/R of some tens of microseconds. 25 uH gives L/R = 33 us,
         30x below the 1 ms physics step: propulsion.xml integrates the current implicitly, so
         any L from 0 up is stable and the value hardly matters (docs/quad-model.md). -->
    <property value="25.0e-6"> propulsion/motor-inductance-h </property>
    <!-- [EST] No-load current (brush and bearing friction as a torque Kt I0 against the spin):
         [BC720] gives none. 0.25 A is 5 % of the 4.9 A stall current at 3.7 V, inside the
         2-30 % of micro coreless motors [DID]; chosen, with the battery resistance below, so that
         full duty at half charge gives the [MW] 2630 rad/s (2625 rad/s, docs/quad-model.md). -->
    <property value="0.25"> propulsion/motor-no-load-current-a </property>
    <!-- [EST] Armature inertia: the copper-wire cup of a 7 mm coreless rotor (about 0.6 g between
         radii 2.4 and 2.9 mm) plus its 1 mm shaft, m (ro^2 + ri^2) / 2 = 4e-9 kg.m2, 4 % of the
         propeller's. -->
    <property value="4.0e-9"> propulsion/motor-armature-inertia-kgm2 </property>

    <!-- Battery: one LiPo cell. Capacity 660 mAh, Parrot's Mambo battery (manufacturer's rating;
         the earlier minidrones' cell was 550 mAh). Internal resistance [BCT]: the measured slope
         of a 1S micro drone's terminal voltage against its current, 0.175 Ohm (cell, connector
         and wiring; a 660 mAh cell alone would be lower: this value was kept as the measured
         figure of a complete 1S micro drone supply). -->
    <property value="0.66"> propulsion/battery-capacity-ah </property>
    <property value="0.175"> propulsion/battery-resistance-ohm </property>
    <!-- State of charge 0..1, the battery's state (propulsion.xml integrates the current drawn). A
         freshly charged battery by default. -->
    <property value="1.0"> propulsion/battery/soc-norm </property>

    <!-- Spin direction of each rotor seen from above: +1 CW, -1 CCW (PX4 quad-X, see the top). -->
    <property value="-1.0"> propulsion/motor1/spin-sign </property>
    <property value="-1.0"> propulsion/motor2/spin-sign </property>
    <property value="1.0"> propulsion/motor3/spin-sign </property>
    <property value="1.0"> propulsion/motor4/spin-sign </property>

    <channel name="battery-open-circuit-voltage">
      <!-- Open-circuit (resting) voltage of the cell against its state of charge [AMP], linear
           between the points; held at the ends. -->
      <fcs_function name="propulsion/battery/open-circuit-voltage-v">
        <function>
          <table>
            <independentVar lookup="row"> propulsion/battery/soc-norm </independentVar>
            <tableData>
              0.00  3.27
              0.05  3.61
              0.10  3.69
              0.15  3.71
              0.20  3.73
              0.25  3.75
              0.30  3.77
              0.35  3.79
              0.40  3.80
              0.45  3.82
              0.50  3.84
              0.55  3.85
              0.60  3.87
              0.65  3.91
              0.70  3.95
              0.75  3.98
              0.80  4.02
              0.85  4.08
              0.90  4.11
              0.95  4.15
              1.00  4.20
            </tableData>
          </table>
        </function>
      </fcs_function>
    </channel>
  </system>

  <!-- The four motors, the battery and the rotor forces: outputs propulsion/motorN/thrust-n,
       drag-x-n, drag-y-n, propulsion/yaw-moment-nm and the gyroscopic moments (SI). -->
  <system file="propulsion"/>

  <!-- What the rotors do to the airframe, BODY frame. Each rotor's thrust (along -z, up) and its
       rotor drag (body x and y) act at its hub, so JSBSim makes the roll, pitch and drag moments
       from the geometry. Rotor hubs [MW]: xy = d sqrt(2)/2 = 0.0624 x 0.7071 = 0.0441235 m
       from the CG along body x and y, h = -0.015876 m along body z (above the CG); written
       here in the structural frame (x aft, z up). Magnitudes in lbf (0.224808943 lbf per N),
       moments in lbf.ft (0.737562149 lbf.ft per N.m). -->
  <external_reactions>
    <!-- motor1, channel 0: front-right, CCW -->
    <force name="motor1-thrust" frame="BODY" unit="LBS">
      <function> <product> <property> propulsion/motor1/thrust-n </property> <value> 0.224808943 </value> </product> </function>
      <location unit="M"> <x> -0.0441235 </x> <y> 0.0441235 </y> <z> 0.015876 </z> </location>
      <direction> <x> 0.0 </x> <y> 0.0 </y> <z> -1.0 </z> </direction>
    </force>
    <force name="motor1-drag-x" frame="BODY" unit="LBS">
      <function> <product> <property> propulsion/motor1/drag-x-n </property> <value> 0.224808943 </value> </product> </function>
      <location unit="M"> <x> -0.0441235 </x> <y> 0.0441235 </y> <z> 0.015876 </z> </location>
      <direction> <x> 1.0 </x> <y> 0.0 </y> <z> 0.0 </z> </direction>
    </force>
    <force name="motor1-drag-y" frame="BODY" unit="LBS">
      <function> <product> <property> propulsion/motor1/drag-y-n </property> <value> 0.224808943 </value> </product> </function>
      <location unit="M"> <x> -0.0441235 </x> <y> 0.0441235 </y> <z> 0.015876 </z> </location>
      <direction> <x> 0.0 </x> <y> 1.0 </y> <z> 0.0 </z> </direction>
    </force>
    <!-- motor2, channel 1: rear-left, CCW -->
    <force name="motor2-thrust" frame="BODY" unit="LBS">
      <function> <product> <property> propulsion/motor2/thrust-n </property> <value> 0.224808943 </value> </product> </function>
      <location unit="M"> <x> 0.0441235 </x> <y> -0.0441235 </y> <z> 0.015876 </z> </location>
      <direction> <x> 0.0 </x> <y> 0.0 </y> <z> -1.0 </z> </direction>
    </force>
    <force name="motor2-drag-x" frame="BODY" unit="LBS">
      <function> <product> <property> propulsion/motor2/drag-x-n </property> <value> 0.224808943 </value> </product> </function>
      <location unit="M"> <x> 0.0441235 </x> <y> -0.0441235 </y> <z> 0.015876 </z> </location>
      <direction> <x> 1.0 </x> <y> 0.0 </y> <z> 0.0 </z> </direction>
    </force>
    <force name="motor2-drag-y" frame="BODY" unit="LBS">
      <function> <product> <property> propulsion/motor2/drag-y-n </property> <value> 0.224808943 </value> </product> </function>
      <location unit="M"> <x> 0.0441235 </x> <y> -0.0441235 </y> <z> 0.015876 </z> </location>
      <direction> <x> 0.0 </x> <y> 1.0 </y> <z> 0.0 </z> </direction>
    </force>
    <!-- motor3, channel 2: front-left, CW -->
    <force name="motor3-thrust" frame="BODY" unit="LBS">
      <function> <product> <property> propulsion/motor3/thrust-n </property> <value> 0.224808943 </value> </product> </function>
      <location unit="M"> <x> -0.0441235 </x> <y> -0.0441235 </y> <z> 0.015876 </z> </location>
      <direction> <x> 0.0 </x> <y> 0.0 </y> <z> -1.0 </z> </direction>
    </force>
    <force name="motor3-drag-x" frame="BODY" unit="LBS">
      <function> <product> <property> propulsion/motor3/drag-x-n </property> <value> 0.224808943 </value> </product> </function>
      <location unit="M"> <x> -0.0441235 </x> <y> -0.0441235 </y> <z> 0.015876 </z> </location>
      <direction> <x> 1.0 </x> <y> 0.0 </y> <z> 0.0 </z> </direction>
    </force>
    <force name="motor3-drag-y" frame="BODY" unit="LBS">
      <function> <product> <property> propulsion/motor3/drag-y-n </property> <value> 0.224808943 </value> </product> </function>
      <location unit="M"> <x> -0.0441235 </x> <y> -0.0441235 </y> <z> 0.015876 </z> </location>
      <direction> <x> 0.0 </x> <y> 1.0 </y> <z> 0.0 </z> </direction>
    </force>
    <!-- motor4, channel 3: rear-right, CW -->
    <force name="motor4-thrust" frame="BODY" unit="LBS">
      <function> <product> <property> propulsion/motor4/thrust-n </property> <value> 0.224808943 </value> </product> </function>
      <location unit="M"> <x> 0.0441235 </x> <y> 0.0441235 </y> <z> 0.015876 </z> </location>
      <direction> <x> 0.0 </x> <y> 0.0 </y> <z> -1.0 </z> </direction>
    </force>
    <force name="motor4-drag-x" frame="BODY" unit="LBS">
      <function> <product> <property> propulsion/motor4/drag-x-n </property> <value> 0.224808943 </value> </product> </function>
      <location unit="M"> <x> 0.0441235 </x> <y> 0.0441235 </y> <z> 0.015876 </z> </location>
      <direction> <x> 1.0 </x> <y> 0.0 </y> <z> 0.0 </z> </direction>
    </force>
    <force name="motor4-drag-y" frame="BODY" unit="LBS">
      <function> <product> <property> propulsion/motor4/drag-y-n </property> <value> 0.224808943 </value> </product> </function>
      <location unit="M"> <x> 0.0441235 </x> <y> 0.0441235 </y> <z> 0.015876 </z> </location>
      <direction> <x> 0.0 </x> <y> 1.0 </y> <z> 0.0 </z> </direction>
    </force>

    <!-- Yaw: the sum of the four motors' reactions on their stators (propulsion.xml). -->
    <moment name="motor-reactions-yaw" frame="BODY" unit="LBSFT">
      <function> <product> <property> propulsion/yaw-moment-nm </property> <value> 0.737562149 </value> </product> </function>
      <direction> <x> 0.0 </x> <y> 0.0 </y> <z> 1.0 </z> </direction>
    </moment>
    <!-- Gyroscopic moment of the spinning rotors, -Omega x h_rotors ([MS09] eq. 10). -->
    <moment name="rotor-gyroscopic-roll" frame="BODY" unit="LBSFT">
      <function> <product> <property> propulsion/gyroscopic-roll-moment-nm </property> <value> 0.737562149 </value> </product> </function>
      <direction> <x> 1.0 </x> <y> 0.0 </y> <z> 0.0 </z> </direction>
    </moment>
    <moment name="rotor-gyroscopic-pitch" frame="BODY" unit="LBSFT">
      <function> <product> <property> propulsion/gyroscopic-pitch-moment-nm </property> <value> 0.737562149 </value> </product> </function>
      <direction> <x> 0.0 </x> <y> 1.0 </y> <z> 0.0 </z> </direction>
    </moment>
  </external_reactions>

  <!-- No aerodynamic coefficients: the frame's drag is neglected ([MW] Cdx = Cdy = 0; [MS09]
       section II-B: quadratic in the speed, small at low speed); the rotors' drag is above.
       JSBSim needs the axes declared. -->
  <aerodynamics>
    <axis name="DRAG"/>
    <axis name="SIDE"/>
    <axis name="LIFT"/>
    <axis name="ROLL"/>
    <axis name="PITCH"/>
    <axis name="YAW"/>
  </aerodynamics>
</fdm_config>
