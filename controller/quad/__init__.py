"""The quadrotor's flight software: its laws, its estimator and its flight stack.

* ``controller.quad.model``  — the physical parameter set (:class:`QuadModelParams`, filled from
  the airframe's file and its hover measured on the JSBSim model), the rotor map (thrust, speed,
  voltage, duty), the thrust allocation of the PX4 quad-X layout, and the linear subsystems of
  paper 002 section II-D (eq. 19-22) with f1…f5 measured on the model (or in closed form).
* ``controller.quad.design`` / ``synthesis`` — the design as data (what the flight node reads
  back) and its computation: paper 001's altitude PD with its thrust limits rescaled to the
  motors, its y-z cascade (table 4.1) extended to 3-D, the digital attitude loops designed on the
  discretised roll/pitch/yaw dynamics with the motor lag and one sample of computation delay,
  the cascade's margins, and paper 002's traditional angle controller-observer (eq. 32-33) and
  its revisited controller-observer (section IV-D, designs #1 and #2), with their analyses.
* ``controller.quad.law`` — the run-time laws: the mixer and motor inversion, the attitude loops,
  paper 001's position cascade, paper 002's velocity laws, and the flight law (motors off on the
  ground, take-off, landing) the flight controller flies.
* ``controller.quad.estimator`` — the flight controller's estimator on ``observer.quad``'s
  filters: the rest calibration and the aiding sensors.
* ``controller.quad.stack`` — the flight stack the registration names; ``claims``, ``plots`` and
  ``report`` what ``flightnode fly``, ``trim`` and ``design`` print.

Every number is SI; the derivations and measured figures are in ``docs/quad-control.md``.
"""
