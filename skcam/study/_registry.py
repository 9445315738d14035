"""The registry of study experiments: each experiment is one object, registered once."""

import json

#: The registered experiments by name, in report order.
EXPERIMENTS = {}


class Experiment:
    """One experiment of the study: its cells, its data, how to run a cell, its report.

    Subclass it, set the class attributes and register an instance with
    :func:`register`; nothing else in the study names an experiment. A *cell* is a
    dict of conditions (JSON-able values) fitted and scored as one unit; its rows go to
    ``runs.csv`` as soon as it finishes, so a study resumes cell by cell.

    Attributes
    ----------
    name : str
        Registry key, used by presets, ``runs.csv`` and ``skcam study --experiments``.
    title : str
        Report section title.
    help : str
        One sentence for the command-line help.
    defaults : dict
        Parameters of the experiment; a preset overrides them in
        ``StudyConfig.options[name]`` (see :meth:`params`).
    stage : int
        Experiments of a lower stage run first (the search, whose best network the
        others may use, is stage 0).

    Examples
    --------
    >>> from skcam.study import EXPERIMENTS
    >>> list(EXPERIMENTS)[:3]
    ['lstm_core', 'search', 'horizon']
    """

    name = ""
    title = ""
    help = ""
    defaults = {}
    stage = 1

    def params(self, config):
        """The experiment's parameters under ``config`` (defaults, then the preset's)."""
        return {**self.defaults, **config.options.get(self.name, {})}

    def cells(self, config):
        """The experiment's cells under ``config``: a list of dicts, each with a ``seed``."""
        raise NotImplementedError

    def data(self, cell, store):
        """The :class:`~skcam.study._data.Data` a cell runs on (default: the study's data)."""
        return store.get()

    def run(self, cell, data, config):
        """Fit and score one cell; returns its ``runs.csv`` rows (dicts)."""
        raise NotImplementedError

    def describe(self, cell, config, sizes=None):
        """``(network, estimated_seconds)`` of a cell, for the dry run (``sizes``: the
        study data's ``n_pos`` and ``n_neg``)."""
        return "", 0.0

    def report(self, frame, ctx):
        """The experiment's report sections: a list of ``(title, markdown_blocks)``.

        ``frame`` holds the experiment's rows of ``runs.csv``; ``ctx`` is a
        :class:`~skcam.study._report.ReportContext` (folder, config, all rows). Figures
        are saved into ``ctx.out`` (see :mod:`skcam.study._figures`).
        """
        raise NotImplementedError


def register(experiment):
    """Register an :class:`Experiment` instance under its name (replacing any of that name).

    Parameters
    ----------
    experiment : Experiment

    Returns
    -------
    experiment : Experiment
        The same object, so that ``register`` can follow a class definition.

    Examples
    --------
    >>> from skcam.study import EXPERIMENTS, Experiment, PRESETS, register
    >>> class Nothing(Experiment):
    ...     name = "nothing"
    ...     def cells(self, config):
    ...         return [{"seed": s} for s in config.seeds]
    >>> _ = register(Nothing())
    >>> len(Nothing().cells(PRESETS["quick"]))
    2
    >>> del EXPERIMENTS["nothing"]
    """
    if not isinstance(experiment, Experiment) or not experiment.name:
        raise ValueError("register expects an Experiment instance with a name.")
    EXPERIMENTS[experiment.name] = experiment
    return experiment


def selected(config, names=None):
    """The experiments a study runs: ``names`` (or the preset's), in registry order.

    Raises ``ValueError`` naming unknown experiments.
    """
    wanted = list(names) if names is not None else (
        list(config.experiments) if config.experiments is not None else list(EXPERIMENTS))
    unknown = [n for n in wanted if n not in EXPERIMENTS]
    if unknown:
        raise ValueError(f"Unknown experiments {unknown}; choose from {list(EXPERIMENTS)}.")
    return [e for name, e in EXPERIMENTS.items() if name in wanted]


def cell_key(cell):
    """The cell's identity in ``runs.csv``: its conditions as sorted JSON."""
    return json.dumps({k: cell[k] for k in sorted(cell)}, sort_keys=True, default=str)
