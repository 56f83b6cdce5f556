"""The simulated people: a person who walks a path and holds two handles or hands with
spring–damper arms (:mod:`sides.human.operator`). The master site's operator and the robot
site's collaborator are both one (DESIGN.md §2), so the model lives below both sites.
"""
