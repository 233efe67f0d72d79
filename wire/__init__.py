"""What travels between the processes: the messages, the keys, the Zenoh sessions.

On msgspec, zenoh and numpy only; it imports nothing of ours, so every process can
stand on it (the layers are a contract in pyproject.toml).
"""
