"""The bus: one Zenoh session config, the key expressions of a run, typed messages."""
