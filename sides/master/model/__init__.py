"""The MJCF of the mobile haptic interface (``mhi.xml``; see ``README.md`` here).

A package only so that the model ships as package data (pyproject: ``*.xml``).
"""
