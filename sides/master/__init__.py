"""The master site (paper Sec. IV, "Local control on master side"; DESIGN.md §6): the operator and
the mobile haptic interface, two 7-DOF ViSHaRD7-like arms on an omnidirectional base, in MuJoCo
(``model/mhi.xml``, described in ``model/README.md``), with its model (``device``), kinematics
(``kinematics``: handle poses, Jacobians, manipulability), IK (``ik``) and workspace
(``workspace``: the reach, the radius r_opt of Fig. 4), and the parts built on them: the pose
arithmetic of eq. (9) (``poses``, and on plain floats ``scalar``), the admittance of eq. (8),
the base placement of Fig. 4, the operator model, the 1 kHz inner loop (``inner_loop``, its C
kernels in ``c/`` loaded by ``native``) and the site process. ``docs/master-speed.md`` says
what a tick costs.
"""
