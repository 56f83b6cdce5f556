"""The orchestrator: the lockstep/realtime co-simulation master, launcher, recorder, report,
the export of a scenario's loop as FMUs and SSP, and the ``telewalk`` command. It sits on top
of the layers: it uses the sites' shared parts, ``fmus`` and the schema (``sides.scenario``)."""
