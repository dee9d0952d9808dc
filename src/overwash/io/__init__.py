"""Output writers: atomic file replacement, ParaView snapshots, gauge and probe time series."""
from .atomic import atomic_path, atomic_write_bytes, atomic_write_text

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text"]
