"""cfgen: embeddable C for the adaptive command-filtered backstepping controller of H. Li (2025)."""

__version__ = "0.1.0"
