"""robotd: the onboard controller daemon for K-Team Koala / Labo3 research robots."""

__version__ = "0.1.0"
