"""Pure models of the paper (standard library only; bundled into every FMU).

Modules and where each equation of the paper lives:

- :mod:`.integrators` -- fixed-step RK4 (any ``rhs(t, x, u, p)``).
- :mod:`.heading` -- reduced heading plant, eqs. (4)-(5) with the sideslip row of paper notes §1,
  Section 5 disturbance d(t).
- :mod:`.actuator` -- non-symmetric dead-zone (20)-(22) (corrected), saturation (35),
  X-fin mixing (the missing eq. 48, paper notes §3), allocation, servo lag and rate limit.
- :mod:`.reference` -- the canonical second-order reference filter and square wave (paper notes §5).
- :mod:`.controller` -- PID, ASMC (13)-(14), ASMC + observer (26)-(30),
  ASMC + observer + anti-windup (36)-(39), boundary layer (19), sliding surface (7)-(8).
- :mod:`.sampling` -- the sample-and-hold clock shared by the digital components.
- :mod:`.guidance` -- the Section 6 climb guidance: phase switch, depth law, roll PD.
- :mod:`.sixdof`, :mod:`.sixdof_params` -- the 6-DOF plant, eqs. (1)-(3), Table 1 and every
  assumed value with its source.
- :mod:`.params` -- the Section 5 parameter sets in readings C and U1 (paper notes §4), with sources.
- :mod:`.errors` -- :class:`ParameterError` and the range checks shared by the FMUs.

Nothing here imports numpy, scipy, pythonfmu or fmpy, and only relative imports are used
between these modules, so the package works under any module name (each FMU loads its copy
under a name unique to its build).
"""
