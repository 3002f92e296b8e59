"""cbtools: construction-robotics research toolkit; every stage reads and writes MCAP logs."""

__version__ = "0.1.0"
