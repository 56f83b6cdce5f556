"""The FMUs of telewalk (DESIGN.md §5): admittance, link and person models for FMI tools.

The models live in ``fmus.models`` (one ModelSpec per FMU), their C in ``fmus/c``; ``fmus.build``
builds them from source and ``fmus.stepper`` steps them for the sites.
"""
