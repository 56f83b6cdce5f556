"""The network site: the link model (rate, delay, jitter, loss, order) and its process."""
