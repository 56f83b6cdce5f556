"""The orchestrator: scenario schema, lockstep/realtime co-simulation master, launcher,
recorder, report and the ``telewalk`` command."""
