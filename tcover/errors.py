"""Errors tcover raises for bad input.

Every problem with what a user gave us (a file, a key, a value, a size) is an
:class:`InputError`.  The CLI prints its message on one line and exits with status 2; the
message always starts with what is wrong (a key path such as ``outposts[1].x`` or a file name)
followed by why.
"""


class InputError(ValueError):
    """A user-supplied file, key, value or size that tcover refuses.

    Parameters
    ----------
    where
        What is wrong: a key path (``flight.margin``), a file name, or an option.
    why
        Why it is refused, in a short phrase.
    """

    def __init__(self, where: str, why: str):
        self.where = where
        self.why = why
        super().__init__(f"{where}: {why}")
