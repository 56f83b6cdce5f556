"""The FMUs of telewalk (DESIGN.md §5): admittance, link and person models for FMI tools.

Built by the FMU capability (issue 3); until then this package holds no model.
"""
