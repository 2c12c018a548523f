"""Progress bars on long work: tqdm's, made only when shown.

A hidden tqdm bar still makes tqdm's lock, which in a worker process of a batch is a named
semaphore of the multiprocessing resource tracker; a worker ended with its batch (Ctrl-C,
SIGTERM) would leave it behind. A bar that is not shown is :class:`Hidden`, which holds
nothing.
"""

from __future__ import annotations


class Hidden:
    """A progress bar that shows and holds nothing (tqdm's methods the project uses)."""

    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self) -> Hidden:
        return self

    def __exit__(self, *exc) -> bool:
        return False


def progress_bar(shown: bool, **tqdm_arguments):
    """A tqdm bar (``tqdm.auto``, with these arguments) when ``shown``, else :class:`Hidden`."""
    if not shown:
        return Hidden()
    from tqdm.auto import tqdm

    return tqdm(**tqdm_arguments)
