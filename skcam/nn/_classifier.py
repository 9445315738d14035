"""`LSTMClassifier`: the paper's LSTM network as a scikit-learn classifier (skorch inside)."""

import copy
import math
import warnings
from contextlib import contextmanager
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

from ..utils import validate_sequences
from ._module import LSTMNetwork

__all__ = ["LSTMClassifier", "PAPER_PARAMS"]

_MAX_SEED = np.iinfo(np.int32).max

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


@contextmanager
def _torch_threads(n_threads):
    """Run the block with ``n_threads`` torch threads, then restore the previous count.

    torch's thread count is process-wide, so it is changed only for the duration
    of fit/predict: oversubscribed cores slow small torch operations 5-50x.
    """
    if n_threads is None:
        yield
        return
    previous = torch.get_num_threads()
    torch.set_num_threads(n_threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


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
        torch device.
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
        "verbose": ["verbose"],
        "callbacks": [list, None],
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

    def _build_net(self, n_channels, n_classes, train_split, shuffle_seed, weights=None):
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
        return _PenalisedNet(
            module=LSTMNetwork,
            module__n_channels=n_channels,
            module__hidden_sizes=self._check_hidden_sizes(),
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
            device=self.device,
            verbose=self.verbose,
        )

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
            int(s) for s in check_random_state(self.random_state).randint(_MAX_SEED, size=3)
        )

        train_split = None
        if (X_valid is None) != (y_valid is None):
            raise ValueError("Pass both X_valid and y_valid, or neither.")
        if self.early_stopping and X_valid is not None:
            X_valid = validate_sequences(self, X_valid, reset=False)
            unknown = np.setdiff1d(np.asarray(y_valid), self.classes_)
            if unknown.size:
                raise ValueError(f"y_valid has classes {unknown.tolist()} absent from y.")
            train_split = predefined_split(Dataset(
                np.ascontiguousarray(X_valid, dtype=np.float32),
                encoder.transform(np.asarray(y_valid)).astype(np.int64),
            ))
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
                    UserWarning, stacklevel=3,  # past _fit_context to the caller
                )
        X = np.ascontiguousarray(X, dtype=np.float32)  # RNNs need float32

        # fork_rng: seed init and dropout without touching the caller's torch random state
        fork_devices = [] if not str(self.device).startswith("cuda") else None
        with _torch_threads(self.n_threads), torch.random.fork_rng(devices=fork_devices):
            torch.manual_seed(torch_seed)
            self.net_ = self._build_net(X.shape[2], len(self.classes_), train_split, shuffle_seed,
                                        self._class_weights(y_enc))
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
        check_is_fitted(self)
        X = validate_sequences(self, X, reset=False)
        X = np.ascontiguousarray(X, dtype=np.float32)
        with _torch_threads(self.n_threads):
            proba = self.net_.predict_proba(X).astype(np.float64)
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

    def _logits(self, X):
        """The network's logits in float64, (n_windows, n_classes)."""
        check_is_fitted(self)
        X = validate_sequences(self, X, reset=False)
        X = np.ascontiguousarray(X, dtype=np.float32)
        with _torch_threads(self.n_threads):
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
