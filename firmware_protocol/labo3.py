"""The Labo3 base.

No public specification of the Labo3 exists (see ``shared/reference/protocols.md``,
section 3): nothing documents its maker's interface. This project *assumes* it
speaks the same K-Team ASCII command family as the Koala (``B``, ``D``, ``G``,
``H``, ``N``, ...), which is how the paper's team drove both robots with one
architecture. What differs is data: 12 IR sensors (section 8 of the paper) and
its own geometry, in :data:`firmware_protocol.profiles.LABO3`. If your Labo3
answers differently, its profile and, if needed, a codec subclass are the
places to change; nothing above ``drivers`` depends on the letters.
"""

from __future__ import annotations

from .koala import KTeamCodec
from .profiles import LABO3


def codec() -> KTeamCodec:
    """A host-side codec for the Labo3 profile (12 IR values in ``n``/``o``)."""
    return KTeamCodec.for_profile(LABO3)


__all__ = ["LABO3", "codec"]
