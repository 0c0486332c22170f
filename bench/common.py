"""What several benchmarks share (imported as ``common``: a bench runs as a script, its folder first on the path)."""

import socket


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class OrbPeer:
    """The place-recognition peer of the benches: ORB (500 features) on each reference panorama; a query is the
    reference with the most matches passing Lowe's ratio test (0.75) on Hamming distances."""

    def __init__(self, references) -> None:
        import cv2

        self.orb = cv2.ORB_create(nfeatures=500)
        self.matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
        self.descriptors = [self.orb.detectAndCompute(p, None)[1] for p in references]

    def best(self, pano) -> int:
        """Index of the reference this panorama matches best (detection included, as a query costs it)."""
        _, d = self.orb.detectAndCompute(pano, None)
        good = []
        for rd in self.descriptors:
            pairs = self.matcher.knnMatch(d, rd, k=2) if d is not None and rd is not None else []
            good.append(sum(1 for m in pairs if len(m) == 2 and m[0].distance < 0.75 * m[1].distance))
        return int(max(range(len(good)), key=good.__getitem__))


def best_cell(cells, L, theta) -> int:
    """The reference cell ours takes a view for (``places.best_guess``: the model's winner, or where no cell is at
    RT the most active one, as ORB always gives a best guess)."""
    from robotd.model.places import best_guess

    return best_guess(*cells.scores(L, theta), cells.p.rt)
