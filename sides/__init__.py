"""The site processes of telewalk and what they share (DESIGN.md §2, §6).

- ``bus``: Zenoh sessions, key expressions, typed messages and their validating decoder;
- ``scenario``: the scenario schema, a leaf that imports nothing of the project;
- ``runtime``: the participant lifecycle every site shares; ``registry``: the site kinds;
- ``network``: the emulated intercontinental link;
- ``examples``: the 1-DOF bilateral example sites.
"""
