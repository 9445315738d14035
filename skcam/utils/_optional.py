"""Optional dependencies: import them where needed, or say which extra installs them."""

import importlib


def import_optional(module, extra, *, purpose="This part of skcam"):
    """Import an optional dependency, or raise an ImportError naming the extra to install.

    Parameters
    ----------
    module : str
        Dotted module name, e.g. ``"skops.io"``.
    extra : str
        The ``skcam`` extra that installs it (``pip install skcam[extra]``).
    purpose : str, default="This part of skcam"
        What needs it, the subject of the error message.

    Returns
    -------
    module : module

    Raises
    ------
    ImportError
        Naming the missing distribution and the extra that installs it.

    Examples
    --------
    >>> from skcam.utils import import_optional
    >>> import_optional("json", "io").__name__
    'json'
    >>> import_optional("no_such_module_xyz", "io", purpose="Reading ROS bags")
    Traceback (most recent call last):
    ...
    ImportError: Reading ROS bags needs the optional dependency 'no_such_module_xyz'; install it with `pip install skcam[io]`.
    """  # noqa: E501
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ImportError(
            f"{purpose} needs the optional dependency {module.split('.')[0]!r}; install it "
            f"with `pip install skcam[{extra}]`."
        ) from exc
