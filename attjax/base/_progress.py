"""Progress bars for long jobs: tqdm's, a widget in notebooks (with ipywidgets) and text on a
terminal or in a log elsewhere."""


def _tqdm():
    try:
        import ipywidgets  # noqa: F401  (tqdm's notebook widget needs it)
        from tqdm.auto import tqdm
    except ImportError:
        from tqdm.std import tqdm
    return tqdm


class ProgressBar:
    """A ``progress(done, total)`` callback for ``sweep``, drawn by tqdm.

    Its rate and time left count only the work done by this run, not what was resumed from
    finished chunks. In notebooks with ipywidgets it is a widget, elsewhere text.

    Arguments:
        **options: passed to ``tqdm`` (``unit`` is ``"bodies"`` unless given).

    >>> import io
    >>> bar = ProgressBar(file=io.StringIO(), ncols=60)
    >>> bar(40, 100); bar(100, 100)
    >>> bar.bar.n, bar.bar.initial
    (100, 40)
    """

    def __init__(self, **options):
        self.options = {"unit": "bodies", **options}
        self.bar = None

    def __call__(self, done, total):
        if self.bar is None:
            self.bar = _tqdm()(total=total, initial=done, **self.options)
        self.bar.update(done - self.bar.n)
        if done >= total:
            self.bar.close()
