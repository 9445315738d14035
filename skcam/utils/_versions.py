"""The library versions every record of skcam's work carries (model files, cards, results)."""

import importlib.metadata
import platform

# Recorded beside skcam, scikit-learn, numpy and Python where installed: the
# distributions a saved model's fitted state depends on.
_OPTIONAL = ("torch", "skorch", "skops")


def library_versions():
    """Versions of skcam, scikit-learn, numpy, Python, and of torch, skorch and skops.

    One record for every place that stores versions (a model file's manifest, a model
    card, a results file), so they agree. The optional distributions are read from
    their installed metadata (nothing is imported) and left out where not installed.

    Returns
    -------
    versions : dict of str to str
        ``"skcam"``, ``"scikit-learn"``, ``"numpy"``, ``"python"``, then each of
        ``"torch"``, ``"skorch"``, ``"skops"`` that is installed.

    Examples
    --------
    >>> import sklearn
    >>> from skcam.utils import library_versions
    >>> versions = library_versions()
    >>> versions["scikit-learn"] == sklearn.__version__
    True
    >>> list(versions)[:4]
    ['skcam', 'scikit-learn', 'numpy', 'python']
    """
    import numpy as np
    import sklearn

    import skcam  # the package is imported before any of its functions can run

    versions = {"skcam": skcam.__version__, "scikit-learn": sklearn.__version__,
                "numpy": np.__version__, "python": platform.python_version()}
    for name in _OPTIONAL:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            pass
    return versions
