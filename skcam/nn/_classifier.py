"""`LSTMClassifier`: the paper's LSTM network as a scikit-learn classifier (skorch inside)."""

import copy
import math
import warnings
from numbers import Integral, Real

import numpy as np
import torch
from scipy.special import log_softmax
from sklearn.base import BaseEstimator, ClassifierMixin, _fit_context
from sklearn.preprocessing import LabelEncoder
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted
from skorch import NeuralNetClassifier
from skorch.callbacks import EarlyStopping, LRScheduler
from skorch.dataset import Dataset, ValidSplit
from skorch.helper import predefined_split
from skorch.utils import noop

from ..utils import (
    MAX_SEED,
    SEQUENCE_INPUT,
    Fitted,
    check_finite_in_dtype,
    torch_threads,
    validate_sequences,
)
from ._batched import train_batched
from ._module import LSTMNetwork
from ._precision import PRECISION_OPTIONS, AutocastMixin, resolve_device, resolve_precision
from ._state import (
    export_state,
    split_state,
    state_attributes,
    state_weights,
)

__all__ = ["LSTMClassifier", "PAPER_PARAMS", "fit_batched"]


#: The final network of the paper (section "Hyperparameter Tuning" of RESULTS).
#: ``max_epochs`` is not given there: early stopping (patience 3) ends training.
PAPER_PARAMS = {
    "hidden_sizes": (1100, 300),
    "dropout": 0.2,
    "n_batchnorm": 1,
    "l2": 1e-3,
    "lr": 1e-4,
    "lr_decay": 0.99,
    "batch_size": 128,
    "max_epochs": 100,
    "early_stopping": True,
    "patience": 3,
}


class _PenalisedNet(NeuralNetClassifier):
    """skorch classifier adding ``l2 * sum(w**2)`` over the LSTM weights to the training loss.

    The penalty is added to the loss that is back-propagated (``training=True``)
    only, so the validation loss monitored by early stopping is the plain
    cross-entropy.
    """

    def __init__(self, *args, l2=0.0, **kwargs):
        super().__init__(*args, **kwargs)
        self.l2 = l2

    def l2_penalty(self):
        """The L2 term, ``l2 * sum of squared LSTM weights`` (Keras' ``l2`` convention)."""
        return self.l2 * sum(w.pow(2).sum() for w in self.module_.lstm_weights())

    def get_loss(self, y_pred, y_true, X=None, training=False):
        if not training and getattr(self.criterion_, "weight", None) is not None:
            # class weights shape the training objective only: validation is plain CE
            return torch.nn.functional.cross_entropy(y_pred, y_true.to(y_pred.device).long())
        loss = super().get_loss(y_pred, y_true, X=X, training=training)
        if training and self.l2 > 0:
            loss = loss + self.l2_penalty()
        return loss


class _MixedPrecisionNet(AutocastMixin, _PenalisedNet):
    """:class:`_PenalisedNet` under autocast (``LSTMClassifier(precision=...)``)."""


def _stratified_split_feasible(y, fraction):
    """Whether ``StratifiedShuffleSplit(test_size=fraction)`` can split ``y``."""
    counts = np.bincount(y)
    n_valid = math.ceil(fraction * len(y))
    n_classes = len(counts)
    return counts.min() >= 2 and n_valid >= n_classes and len(y) - n_valid >= n_classes


class LSTMClassifier(ClassifierMixin, BaseEstimator):
    """The paper's LSTM network as a scikit-learn classifier.

    One or two LSTM layers, each followed by dropout, optional batch
    normalisation, a linear head giving one logit per class, trained with Adam on
    the cross-entropy plus an L2 penalty on the LSTM weights, with an exponential
    learning-rate decay per epoch and early stopping on a stratified validation
    split. The defaults are a small, fast network; :meth:`paper` gives the paper's
    final network.

    Parameters
    ----------
    hidden_sizes : tuple of int, default=(32,)
        Units of each LSTM layer: one or two layers.
    dropout : float, default=0.2
        Dropout probability after each LSTM layer.
    n_batchnorm : {0, 1, 2}, default=0
        Number of batch-norm layers. With two LSTM layers the first goes between
        the two LSTM-dropout blocks (the paper's position), the second before the
        head; with one layer, the first goes before the head, the second on the
        input. See :func:`skcam.nn.batchnorm_slots`.
    l2 : float, default=0.0
        Weight of the L2 penalty ``l2 * sum(w**2)`` over the LSTM weight matrices
        (input-to-hidden and hidden-to-hidden; not the biases, batch norm or
        head), added to the mean batch cross-entropy during training. This is
        Keras' ``l2`` regulariser. It is *not* Adam's ``weight_decay``: Adam
        divides that gradient term by its running gradient scale, so its strength
        varies per weight; a penalty in the loss is what the paper's "L2
        regularization" means.
    lr : float, default=1e-3
        Adam's initial learning rate.
    lr_decay : float, default=1.0
        Multiplicative learning-rate decay per epoch: epoch ``i`` (from 0) trains
        with ``lr * lr_decay**i``. 1.0 disables it.
    batch_size : int, default=64
        Mini-batch size for training and prediction.
    max_epochs : int, default=20
        Maximum number of training epochs.
    early_stopping : bool, default=True
        Stop when the validation loss has not decreased for ``patience``
        consecutive epochs, and restore the weights of the epoch with the lowest
        validation loss. The validation set is the fixed ``X_valid, y_valid``
        given to ``fit`` or else a stratified random ``validation_fraction`` of
        the training windows, held out from training. If ``y`` is too small to
        split stratified (a class with one sample, or fewer validation windows
        than classes), a warning is issued and all windows are used for training
        without early stopping.
    patience : int, default=3
        Epochs without improvement before stopping.
    validation_fraction : float, default=0.1
        Fraction of the training windows held out for early stopping (when ``fit``
        is given no ``X_valid``).
    class_weight : "balanced", dict or None, default=None
        Weights of the classes in the training cross-entropy: ``"balanced"`` gives
        class ``c`` the weight ``n_windows / (n_classes * n_c)`` (scikit-learn's
        convention), a dict maps class labels to weights (missing ones: 1), None
        weighs every window equally. The validation loss is unweighted.
    random_state : int, RandomState instance or None, default=None
        Seeds the weight initialisation, dropout, mini-batch shuffling and
        validation split. torch's global random state is left untouched (the seeding
        happens inside :func:`torch.random.fork_rng`). An int gives identical
        predictions on every fit (for a fixed thread count and device).
    n_threads : int or None, default=None
        torch threads during fit and predict; the previous count is restored
        afterwards. None leaves torch's setting alone. Use 1 when several fits run
        in parallel (in processes: torch's thread count is process-wide, so fits in
        threads of one process, e.g. joblib's threading backend, would change each
        other's). Small networks train about as fast on one thread, and much faster
        when another process holds a core.
    device : str, default="cpu"
        torch device (``"cpu"``, ``"cuda"``, ``"cuda:1"``, ...); ``"auto"`` means
        CUDA when available, else the CPU. On CUDA, batches are loaded from pinned
        memory. See :ref:`gpu`.
    precision : {"float32", "bfloat16", "float16", "auto"}, default="float32"
        Precision of the forward passes (training, validation and prediction).
        "bfloat16" and "float16" run them under ``torch.autocast`` (matrix
        products in that dtype, weights and optimizer in float32); "float16" also
        scales the loss (``torch.amp.GradScaler``) and needs CUDA. Results change
        slightly (member probabilities by ~1e-3 to 6e-3 in the benchmark). Meant for
        GPUs: on a CPU with AMX bfloat16 units bfloat16 measured 0.8-1.3x the
        float32 speed, within the shared machine's noise. ``fit`` refuses a
        precision the device lacks natively (:func:`skcam.nn.native_precisions`: a
        CPU without AVX-512/AMX bfloat16 has no bfloat16 LSTM) with a
        ``ValueError``; "auto" is bfloat16 on a CUDA GPU that has it natively,
        else float32 (:func:`skcam.nn.resolve_precision`). A network restored by
        :meth:`from_fitted_state` on a device without its precision predicts in
        float32, with a warning.
    verbose : int, default=0
        skorch's per-epoch log when > 0.
    callbacks : list of skorch callbacks or (name, callback) tuples, default=None
        Extra skorch callbacks, run before the learning-rate scheduler and early
        stopping. They are deep-copied in ``fit``, so the fitted ones are in
        ``net_.callbacks_``.

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
        Class labels.
    n_features_in_ : int
        Number of time steps per window seen in ``fit`` (the sklearn convention for
        ``X.shape[1]``; see :func:`skcam.utils.validate_sequences`).
    n_channels_in_ : int
        Number of channels per time step seen in ``fit``.
    net_ : skorch.NeuralNetClassifier
        The trained skorch net; ``net_.module_`` is the
        :class:`~skcam.nn.LSTMNetwork`, ``net_.history`` the training history.
    n_iter_ : int
        Number of epochs trained.

    See Also
    --------
    skcam.nn.LSTMNetwork : The torch module.
    skcam.ensemble.BalancedEnsembleClassifier : The paper's ensemble of these nets.

    Notes
    -----
    Input is ``(n_windows, n_timesteps, n_channels)``; a 2-D ``(n_windows,
    n_timesteps)`` array is read as one channel (``skcam.utils.validate_sequences``).
    Input is converted to float32 for torch. Any number of classes is supported
    (one logit each); the paper's problem is binary.

    This is a scikit-learn estimator that builds a skorch net in ``fit`` rather
    than a subclass of skorch's ``NeuralNetClassifier``: its parameters are the
    paper's hyperparameters with plain names, so ``get_params``/``clone``/grid
    search see exactly these, and the estimator checks of scikit-learn apply.

    The input shape is known in ``fit`` before the net is built, so no
    ``InputShapeSetter`` re-creates the optimizer after the learning-rate scheduler
    attached to it (a skorch trap: the history would log a decaying rate while
    the optimizer's never changes).

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.nn import LSTMClassifier
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(size=(60, 10, 3))
    >>> y = (X[:, -3:, 0].mean(axis=1) > 0).astype(int)
    >>> clf = LSTMClassifier(hidden_sizes=(8,), max_epochs=3, random_state=0).fit(X, y)
    >>> clf.predict(X[:4]).shape
    (4,)
    >>> clf.predict_proba(X[:2]).shape
    (2, 2)
    >>> LSTMClassifier.paper().hidden_sizes
    (1100, 300)
    """

    _parameter_constraints = {
        "hidden_sizes": [tuple, list],
        "dropout": [Interval(Real, 0, 1, closed="left")],
        "n_batchnorm": [Interval(Integral, 0, 2, closed="both")],
        "l2": [Interval(Real, 0, None, closed="left")],
        "lr": [Interval(Real, 0, None, closed="neither")],
        "lr_decay": [Interval(Real, 0, 1, closed="right")],
        "batch_size": [Interval(Integral, 1, None, closed="left")],
        "max_epochs": [Interval(Integral, 1, None, closed="left")],
        "early_stopping": ["boolean"],
        "patience": [Interval(Integral, 1, None, closed="left")],
        "validation_fraction": [Interval(Real, 0, 1, closed="neither")],
        "class_weight": [StrOptions({"balanced"}), dict, None],
        "random_state": ["random_state"],
        "n_threads": [Interval(Integral, 1, None, closed="left"), None],
        "device": [str],
        "precision": [StrOptions(set(PRECISION_OPTIONS))],
        "verbose": ["verbose"],
        "callbacks": [list, None],
    }

    #: Also what :meth:`from_fitted_state` reads (``net_`` it builds from the arrays).
    _fitted_attributes = {
        **SEQUENCE_INPUT,
        "classes_": Fitted("labels"),
        "n_iter_": Fitted("int", minimum=0),
        "net_": Fitted("object", stored=False),
    }

    def __init__(
        self,
        hidden_sizes=(32,),
        dropout=0.2,
        n_batchnorm=0,
        l2=0.0,
        lr=1e-3,
        lr_decay=1.0,
        batch_size=64,
        max_epochs=20,
        early_stopping=True,
        patience=3,
        validation_fraction=0.1,
        class_weight=None,
        random_state=None,
        n_threads=None,
        device="cpu",
        precision="float32",
        verbose=0,
        callbacks=None,
    ):
        self.hidden_sizes = hidden_sizes
        self.dropout = dropout
        self.n_batchnorm = n_batchnorm
        self.l2 = l2
        self.lr = lr
        self.lr_decay = lr_decay
        self.batch_size = batch_size
        self.max_epochs = max_epochs
        self.early_stopping = early_stopping
        self.patience = patience
        self.validation_fraction = validation_fraction
        self.class_weight = class_weight
        self.random_state = random_state
        self.n_threads = n_threads
        self.device = device
        self.precision = precision
        self.verbose = verbose
        self.callbacks = callbacks

    @classmethod
    def paper(cls, **overrides):
        """The paper's final network (:data:`PAPER_PARAMS`), with optional overrides.

        Parameters
        ----------
        **overrides : dict
            Constructor parameters replacing the paper's values (e.g.
            ``random_state``, ``n_threads``).

        Returns
        -------
        clf : LSTMClassifier
            Unfitted: two LSTM layers of 1100 and 300 units, dropout 0.2, one batch
            norm between them, L2 0.001, lr 1e-4 decayed by 0.99 per epoch, batch
            size 128, early stopping with patience 3.

        Examples
        --------
        >>> LSTMClassifier.paper(random_state=0).lr
        0.0001
        """
        return cls(**{**PAPER_PARAMS, **overrides})

    @classmethod
    def fit_batched(cls, members, Xs, ys, X_valid=None, y_valid=None):
        """Fit several clones at once, as one batched network: the batched-members protocol.

        :class:`~skcam.ensemble.BalancedEnsembleClassifier` with
        ``member_training="batched"`` trains its members through this class method of
        its member's class; any estimator class may offer one with this signature.
        Here it is :func:`skcam.nn.fit_batched`: equal to fitting each member on its
        own data, to float rounding.

        Parameters
        ----------
        members : list of LSTMClassifier
            Unfitted clones, identical but for ``random_state``; fitted in place.
        Xs, ys : list of array-like
            Each member's training windows and labels.
        X_valid, y_valid : array-like, default=None
            One fixed validation set for early stopping, shared by all members.

        Returns
        -------
        members : list of LSTMClassifier
            The same objects, fitted.

        Examples
        --------
        >>> import numpy as np
        >>> rng = np.random.default_rng(0)
        >>> Xs = [rng.normal(size=(40, 8, 2)) for _ in range(2)]
        >>> ys = [(X[:, -1, 0] > 0).astype(int) for X in Xs]
        >>> members = [LSTMClassifier(hidden_sizes=(4,), max_epochs=2, random_state=s)
        ...            for s in range(2)]
        >>> [m.n_iter_ for m in LSTMClassifier.fit_batched(members, Xs, ys)]
        [2, 2]
        """
        return fit_batched(members, Xs, ys, X_valid=X_valid, y_valid=y_valid)

    @property
    def module_(self):
        """The fitted :class:`~skcam.nn.LSTMNetwork` (a :class:`torch.nn.Module`).

        It maps float32 windows ``(n, n_timesteps, n_channels)`` to logits
        ``(n, n_classes)``; same object as ``net_.module_``.
        """
        check_is_fitted(self)
        return self.net_.module_

    def get_fitted_state(self):
        """The fitted classifier as plain data: JSON-able values and numpy arrays.

        :meth:`from_fitted_state` rebuilds a classifier predicting identically
        from it; :func:`skcam.persistence.save_model` stores it without pickle.

        Returns
        -------
        state : dict
            ``"params"``: ``get_params(deep=False)`` as JSON values (tuples become
            lists); ``"attributes"``: the fitted attributes ``classes_``,
            ``n_features_in_``, ``n_channels_in_``, ``n_iter_`` and the training
            ``history`` as JSON values; ``"arrays"``: the network's ``state_dict``
            as float numpy arrays keyed by parameter name.

        Raises
        ------
        ValueError
            When a parameter is not plain data (a RandomState instance as
            ``random_state``, skorch objects in ``callbacks``).

        Examples
        --------
        >>> import json
        >>> import numpy as np
        >>> rng = np.random.default_rng(0)
        >>> X, y = rng.normal(size=(40, 6, 2)), np.arange(40) % 2
        >>> clf = LSTMClassifier(hidden_sizes=(4,), max_epochs=2, random_state=0).fit(X, y)
        >>> state = clf.get_fitted_state()
        >>> _ = json.dumps([state["params"], state["attributes"]])  # plain data
        >>> clone = LSTMClassifier.from_fitted_state(state)
        >>> bool(np.array_equal(clone.predict_proba(X), clf.predict_proba(X)))
        True
        """
        check_is_fitted(self)
        if self.callbacks:
            raise ValueError("Cannot export the fitted state of an LSTMClassifier with "
                             "callbacks (skorch objects are not plain data); set callbacks=None.")
        if not (self.random_state is None or isinstance(self.random_state, Integral)):
            raise ValueError(f"Cannot export random_state={self.random_state!r}: only an "
                             "int or None is plain data.")
        classes = np.asarray(self.classes_)
        if classes.dtype.kind not in "biufUO":
            raise ValueError(f"Cannot export classes_ of dtype {classes.dtype}.")
        return export_state(self)

    @classmethod
    def from_fitted_state(cls, state):
        """A fitted classifier rebuilt from :meth:`get_fitted_state`'s plain data.

        Everything is checked before the network is allocated: parameters against
        their constraints, attributes against their types, and the shape of every
        array against the network the parameters describe (computed on torch's
        ``meta`` device, which allocates nothing), so a hostile state cannot make
        torch allocate more than the arrays it brings.

        Parameters
        ----------
        state : dict
            ``{"params": ..., "attributes": ..., "arrays": ...}`` as returned by
            :meth:`get_fitted_state`.

        Returns
        -------
        clf : LSTMClassifier
            Fitted, predicting identically to the classifier that gave ``state``.

        Raises
        ------
        ValueError
            For a malformed state: unknown or invalid parameters, missing or
            ill-typed attributes, missing, extra, mis-shaped or non-finite arrays.

        Examples
        --------
        >>> import numpy as np
        >>> rng = np.random.default_rng(0)
        >>> X, y = rng.normal(size=(40, 6, 2)), np.arange(40) % 2
        >>> clf = LSTMClassifier(hidden_sizes=(4,), max_epochs=2, random_state=0).fit(X, y)
        >>> LSTMClassifier.from_fitted_state(clf.get_fitted_state()).n_channels_in_
        2
        """
        from skorch.history import History

        params, attributes, arrays = split_state(cls, state)
        if params.get("callbacks"):
            raise ValueError("The fitted state must not hold callbacks.")
        clf = cls(**params)
        try:
            clf._validate_params()
            sizes = clf._check_hidden_sizes()
        except (ValueError, TypeError) as exc:
            raise ValueError(f"Invalid parameters in the fitted state: {exc}") from exc
        attributes = state_attributes(cls, attributes)
        n_features, n_channels = attributes["n_features_in_"], attributes["n_channels_in_"]
        n_iter, classes, history = (attributes["n_iter_"], attributes["classes_"],
                                    attributes["history"])
        # The shapes the parameters imply, without allocating (meta device).
        with torch.device("meta"):
            expected = LSTMNetwork(n_channels, sizes, clf.dropout, clf.n_batchnorm,
                                   len(classes)).state_dict()
        weights = state_weights(arrays, expected)

        # fork_rng: initialize() draws random weights; leave the caller's torch RNG alone.
        with torch.random.fork_rng(devices=[]):
            net = clf._build_net(n_channels, len(classes), train_split=None, shuffle_seed=0,
                                 for_inference=True)
            net.initialize()
        net.module_.load_state_dict(weights, strict=True)
        net.history = History(history)
        clf.classes_ = classes
        clf.n_features_in_ = n_features
        clf.n_channels_in_ = n_channels
        clf.net_ = net
        clf.n_iter_ = n_iter
        return clf

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.three_d_array = True
        return tags

    def _check_hidden_sizes(self):
        sizes = tuple(self.hidden_sizes)
        if len(sizes) not in (1, 2) or not all(
            isinstance(h, Integral) and not isinstance(h, bool) and h >= 1 for h in sizes
        ):
            raise ValueError(
                f"hidden_sizes must be a tuple of 1 or 2 positive ints; got {self.hidden_sizes!r}."
            )
        return tuple(int(h) for h in sizes)

    def _class_weights(self, y_enc):
        """Per-class weights of the training loss (None: unweighted)."""
        if self.class_weight is None:
            return None
        n_classes = len(self.classes_)
        if self.class_weight == "balanced":
            counts = np.bincount(y_enc, minlength=n_classes)
            return len(y_enc) / (n_classes * counts)
        unknown = [c for c in self.class_weight if c not in set(self.classes_.tolist())]
        if unknown:
            raise ValueError(
                f"class_weight names classes {unknown} absent from y (classes: "
                f"{self.classes_.tolist()})."
            )
        return np.array([float(self.class_weight.get(c, 1.0)) for c in self.classes_.tolist()])

    def _build_net(self, n_channels, n_classes, train_split, shuffle_seed, weights=None,
                   for_inference=False):
        callbacks = [copy.deepcopy(cb) for cb in (self.callbacks or [])]
        if self.lr_decay != 1.0:
            callbacks.append(("lr_scheduler", LRScheduler(
                policy=torch.optim.lr_scheduler.ExponentialLR, gamma=self.lr_decay,
            )))
        if train_split is not None:
            # threshold=0: "the loss did not decrease", as in the paper (skorch's default
            # ignores relative improvements below 1e-4).
            callbacks.append(("early_stopping", EarlyStopping(
                monitor="valid_loss", patience=self.patience, threshold=0.0,
                load_best=True, sink=print if self.verbose else noop,
            )))
        generator = torch.Generator().manual_seed(shuffle_seed)
        device = resolve_device(self.device)
        precision = resolve_precision(self.precision, device, for_inference=for_inference)
        extra = {} if precision == "float32" else {"precision": precision}
        if device.startswith("cuda"):  # page-locked batches: asynchronous host-to-device copies
            extra.update(iterator_train__pin_memory=True, iterator_valid__pin_memory=True)
        net_class = _PenalisedNet if precision == "float32" else _MixedPrecisionNet
        return net_class(
            module=LSTMNetwork,
            module__n_channels=n_channels,
            module__hidden_sizes=tuple(int(h) for h in self.hidden_sizes),  # checked in fit
            module__dropout=self.dropout,
            module__n_batchnorm=self.n_batchnorm,
            module__n_classes=n_classes,
            criterion=torch.nn.CrossEntropyLoss,
            **({} if weights is None else {
                "criterion__weight": torch.as_tensor(weights, dtype=torch.float32)}),
            optimizer=torch.optim.Adam,
            lr=self.lr,
            l2=self.l2,
            batch_size=self.batch_size,
            max_epochs=self.max_epochs,
            train_split=train_split,
            callbacks=callbacks,
            classes=list(range(n_classes)),
            iterator_train__shuffle=True,
            iterator_train__generator=generator,
            device=device,
            verbose=self.verbose,
            **extra,
        )

    def _prepare_fit(self, X, y, X_valid, y_valid):
        """Everything ``fit`` computes before training (also replayed by ``fit_batched``).

        Returns the float32 windows, encoded labels, torch and shuffle seeds, skorch's
        ``train_split``, the fixed validation data ``(X, y)`` or None, and the class
        weights of the training loss (None: unweighted).
        """
        self._check_hidden_sizes()
        X, y = validate_sequences(self, X, y, reset=True)
        check_classification_targets(y)
        encoder = LabelEncoder().fit(y)
        self.classes_ = encoder.classes_
        if len(self.classes_) < 2:
            raise ValueError(
                f"{type(self).__name__} needs samples of at least 2 classes; got 1 class "
                f"({np.asarray(self.classes_[0]).tolist()!r})."
            )
        y_enc = encoder.transform(y).astype(np.int64)
        # separate streams for init/dropout, shuffling and the split (all mt19937 otherwise)
        torch_seed, shuffle_seed, split_seed = (
            int(s) for s in check_random_state(self.random_state).randint(MAX_SEED, size=3)
        )

        train_split = valid = None
        if (X_valid is None) != (y_valid is None):
            raise ValueError("Pass both X_valid and y_valid, or neither.")
        if self.early_stopping and X_valid is not None:
            X_valid = validate_sequences(self, X_valid, reset=False)
            unknown = np.setdiff1d(np.asarray(y_valid), self.classes_)
            if unknown.size:
                raise ValueError(f"y_valid has classes {unknown.tolist()} absent from y.")
            valid = (np.ascontiguousarray(X_valid, dtype=np.float32),
                     encoder.transform(np.asarray(y_valid)).astype(np.int64))
            train_split = predefined_split(Dataset(*valid))
        elif self.early_stopping:
            if _stratified_split_feasible(y_enc, self.validation_fraction):
                train_split = ValidSplit(
                    self.validation_fraction, stratified=True, random_state=split_seed
                )
            else:
                warnings.warn(
                    f"Too few windows per class to hold out a stratified validation_fraction="
                    f"{self.validation_fraction} for early stopping; training on all "
                    f"{len(y_enc)} windows for max_epochs={self.max_epochs} epochs instead.",
                    UserWarning, stacklevel=4,  # past fit and _fit_context to the caller
                )
        # RNNs need float32; a value finite in float64 may not be
        X = np.ascontiguousarray(check_finite_in_dtype(X, np.float32, axis_name="window"))
        return X, y_enc, torch_seed, shuffle_seed, train_split, valid, self._class_weights(y_enc)

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y, X_valid=None, y_valid=None):
        """Train the network.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
            Training windows.
        y : array-like of shape (n_windows,)
            Class labels (at least two classes).
        X_valid, y_valid : array-like, default=None
            A fixed validation set for early stopping, instead of the random
            ``validation_fraction`` split: all of ``X`` is then trained on.
            :class:`~skcam.ensemble.BalancedEnsembleClassifier` passes one balanced
            set, drawn once, to every member (the paper's design). Ignored without
            ``early_stopping``.

        Returns
        -------
        self : LSTMClassifier
            The fitted classifier.
        """
        X, y_enc, torch_seed, shuffle_seed, train_split, _, weights = self._prepare_fit(
            X, y, X_valid, y_valid)

        # fork_rng: seed init and dropout without touching the caller's torch random state
        fork_devices = [] if not resolve_device(self.device).startswith("cuda") else None
        with torch_threads(self.n_threads), torch.random.fork_rng(devices=fork_devices):
            torch.manual_seed(torch_seed)
            self.net_ = self._build_net(X.shape[2], len(self.classes_), train_split, shuffle_seed,
                                        weights)
            self.net_.fit(X, y_enc)
        self.n_iter_ = len(self.net_.history)
        return self

    def predict_proba(self, X):
        """Class probabilities (softmax of the network's logits).

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
            Windows.

        Returns
        -------
        proba : ndarray of shape (n_windows, n_classes)
            Probability of each class, in the order of ``classes_``.
        """
        X = self._windows(X)
        with torch_threads(self.n_threads):
            proba = self.net_.predict_proba(X).astype(np.float64)
        if not np.isfinite(proba).all():  # finite float32 input can still overflow inside
            bad = int(np.flatnonzero(~np.isfinite(proba).all(axis=1))[0])
            raise ValueError(
                f"The network gives non-finite probabilities for window {bad} (max |x| = "
                f"{float(np.abs(X[bad]).max()):g}): its values overflow float32 inside the "
                "network. Check the input's units and preprocessing."
            )
        return proba / proba.sum(axis=1, keepdims=True)  # sum to 1 in float64

    def predict(self, X):
        """Predicted class of each window.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
            Windows.

        Returns
        -------
        y_pred : ndarray of shape (n_windows,)
            The most probable class, from ``classes_``.
        """
        proba = self.predict_proba(X)  # checks fitted before classes_ is read
        return self.classes_[np.argmax(proba, axis=1)]

    def _windows(self, X):
        """``X`` checked against the fit and finite in float32, the network's dtype."""
        check_is_fitted(self)
        X = validate_sequences(self, X, reset=False)
        return check_finite_in_dtype(X, np.float32, axis_name="window")

    def _logits(self, X):
        """The network's logits in float64, (n_windows, n_classes)."""
        X = self._windows(X)
        with torch_threads(self.n_threads):
            logits = self.net_.forward(X, training=False)
        return logits.detach().cpu().numpy().astype(np.float64)

    def predict_log_proba(self, X):
        """Log class probabilities: the log-softmax of the logits (finite, unlike log(0)).

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
            Windows.

        Returns
        -------
        log_proba : ndarray of shape (n_windows, n_classes)
            Log-probability of each class, in the order of ``classes_``.
        """
        return log_softmax(self._logits(X), axis=1)

    def decision_function(self, X):
        """The network's logits: their difference for two classes.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels) or (n_windows, n_timesteps)
            Windows.

        Returns
        -------
        score : ndarray of shape (n_windows,) or (n_windows, n_classes)
            Two classes: ``logit[1] - logit[0]``, the log-odds of ``classes_[1]``
            (positive where :meth:`predict` gives ``classes_[1]``). More classes: the
            logits, in the order of ``classes_``.
        """
        logits = self._logits(X)
        return logits[:, 1] - logits[:, 0] if logits.shape[1] == 2 else logits


def fit_batched(classifiers, Xs, ys, X_valid=None, y_valid=None):
    """Train LSTMClassifier members of one architecture together, as one batched network.

    The members' weights are stacked into a :class:`StackedLSTMNetwork`, so one
    forward/backward pass per mini-batch trains all of them; each member still
    sees only its own data, in its own shuffled order, with its own
    initialisation, dropout masks, validation split, learning-rate schedule and
    early stopping. A member that stops early is frozen at its best epoch and
    leaves the batch (the others train on without it). The result equals
    fitting each classifier on its own data (``clf.fit(X, y)``), to float
    rounding: the same random streams are replayed per member (see Notes).

    Parameters
    ----------
    classifiers : list of LSTMClassifier
        Unfitted members with identical parameters except ``random_state``. They
        are fitted in place.
    Xs : list of array-like of shape (n_windows, n_timesteps, n_channels)
        Each member's training windows; all members need the same shape, the
        same number of classes and (with early stopping) all or none of them a
        validation split, as the members of a
        :class:`~skcam.ensemble.BalancedEnsembleClassifier` have.
    ys : list of array-like of shape (n_windows,)
        Each member's labels.
    X_valid, y_valid : array-like, default=None
        One fixed validation set for early stopping, shared by all members: each
        member is trained as by ``clf.fit(X, y, X_valid=X_valid, y_valid=y_valid)``
        (all of its ``X`` is trained on). None: each member's own random
        ``validation_fraction`` split.

    Returns
    -------
    classifiers : list of LSTMClassifier
        The same objects, fitted: ordinary LSTMClassifiers whose ``net_`` holds
        the member's trained weights and a skorch ``History`` of its epochs.

    Raises
    ------
    ValueError
        If a member is not an LSTMClassifier, parameters other than
        ``random_state`` differ, extra skorch ``callbacks`` are set, or the
        members' data differ in shape.

    See Also
    --------
    skcam.ensemble.BalancedEnsembleClassifier : ``member_training="batched"``
        trains its members through this function.

    Notes
    -----
    **Equal to sequential training.** Each member's seeds are drawn from its
    ``random_state`` as :meth:`LSTMClassifier.fit` draws them; its network is
    built and initialised by the same code under the same torch seed; its
    validation set is the same (the fixed ``X_valid``, or the same
    :class:`skorch.dataset.ValidSplit`), and so are its class weights; its
    training order is drawn by the same shuffled ``DataLoader`` on its own
    generator; its dropout masks come from a :class:`torch.Generator` holding the
    global random state the sequential fit would have at that point (on CUDA:
    the CUDA generator's), including the seed each validation ``DataLoader``
    draws from it. Adam's update is element-wise, so stacked parameters get the
    members' own updates. What differs is float rounding: the hand-written
    batched LSTM sums in another order than ``nn.LSTM``'s fused kernel
    (differences of about 1e-6 per step that training can grow), and an epoch's
    ``dur`` in the history is the batched epoch's time, shared by all members.
    skorch's optimizer state is not kept in ``net_.optimizer_`` (it is fresh), so
    ``warm_start``/``partial_fit`` continuation differs from a sequential fit.

    **Speed.** On the CPU ``nn.LSTM``'s fused kernel is faster than this batched
    products path (see ``benchmarks/bench_batched.py``); batching pays on GPUs,
    where members trained one after another leave the device idle.

    **Devices.** Data go to the device once; per epoch, one copy of the members'
    shuffled index order goes to it and one read-back of the epoch's losses comes
    from it (early stopping needs them); nothing crosses per mini-batch, except
    float16's loss-scale check. With ``precision="float16"`` one
    :class:`torch.amp.GradScaler` serves all members, so an overflow in one
    member skips that step for all of them; bfloat16 needs no scaling.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.nn import LSTMClassifier, fit_batched
    >>> rng = np.random.default_rng(0)
    >>> Xs = [rng.normal(size=(40, 8, 2)) for _ in range(3)]
    >>> ys = [(X[:, -1, 0] > 0).astype(int) for X in Xs]
    >>> members = [LSTMClassifier(hidden_sizes=(4,), max_epochs=2, random_state=s)
    ...            for s in range(3)]
    >>> fitted = fit_batched(members, Xs, ys)
    >>> alone = LSTMClassifier(hidden_sizes=(4,), max_epochs=2, random_state=1).fit(Xs[1], ys[1])
    >>> bool(np.allclose(fitted[1].predict_proba(Xs[1]), alone.predict_proba(Xs[1]), atol=1e-5))
    True
    """
    classifiers = list(classifiers)
    for clf in classifiers:
        if type(clf) is not LSTMClassifier:
            raise ValueError(
                f"Batched training trains LSTMClassifier members only; got "
                f"{type(clf).__name__}. Use member_training='sequential' for other members."
            )
    return train_batched(classifiers, Xs, ys, X_valid=X_valid, y_valid=y_valid)
