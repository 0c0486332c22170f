"""The navigation model of the paper, one stage a module (see each module's docstring for its section)."""
