"""What several benchmarks share (imported as ``common``: a bench runs as a script, its folder first on the path)."""

import socket

from robotd.photo_check import OrbPeer  # noqa: F401  (the place-recognition peer: ORB, ratio test)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def best_cell(cells, L, theta) -> int:
    """The reference cell ours takes a view for (``places.best_guess``: the model's winner, or where no cell is at
    RT the most active one, as ORB always gives a best guess)."""
    from robotd.model.places import best_guess

    return best_guess(*cells.scores(L, theta), cells.p.rt)
