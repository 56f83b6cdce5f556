"""The slave site (paper Sec. III, "Local control on slave side"; DESIGN.md §6): the HRP-2-class
humanoid with 30 position-controlled joints on a free-floating waist in MuJoCo (``model/hrp2.xml``,
described in ``model/README.md``), its model helpers (``robot``: limb indices, CoM, support
polygon, ZMP from the ankle force sensors, hand wrenches from the wrist sensors), and the parts
built on them: the Stack of Tasks, the pattern generator and stabilizer, the collaborator model,
the head cameras and the site process.
"""
