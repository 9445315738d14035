"""`BalancedEnsembleClassifier`: members trained on all minority samples and a majority subset."""

import math
from numbers import Integral, Real

import numpy as np
from imblearn.under_sampling import RandomUnderSampler
from joblib import Parallel, delayed, effective_n_jobs
from sklearn.base import BaseEstimator, ClassifierMixin, _fit_context, clone
from sklearn.utils import check_random_state, get_tags
from sklearn.utils._param_validation import HasMethods, Interval, StrOptions
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from ..nn import LSTMClassifier, fit_batched

__all__ = ["BalancedEnsembleClassifier"]

_MAX_SEED = np.iinfo(np.int32).max


def _set_member_params(estimator, seed, single_thread):
    """Give every ``random_state`` of ``estimator`` (nested ones too) its own seed.

    Like sklearn's private ``_set_random_states``: seeds are drawn from ``seed`` in
    sorted parameter order, so a member is reproducible from its seed. With
    ``single_thread``, every ``n_threads`` left at None is set to 1, so parallel
    members do not oversubscribe the cores with torch threads.
    """
    rng = np.random.RandomState(seed)
    params = estimator.get_params(deep=True)
    new = {}
    for key in sorted(params):
        if key == "random_state" or key.endswith("__random_state"):
            new[key] = int(rng.randint(_MAX_SEED))
        elif single_thread and (key == "n_threads" or key.endswith("__n_threads")):
            if params[key] is None:
                new[key] = 1
    if new:
        estimator.set_params(**new)
    return estimator


def _fit_member(estimator, X, y):
    try:
        return estimator.fit(X, y)
    except ValueError as exc:
        if X.ndim == 3 and not get_tags(estimator).input_tags.three_d_array:
            raise ValueError(
                f"{type(estimator).__name__} could not be fitted on 3-D windows of shape "
                f"{X.shape}: it takes 2-D input. Use a sequence model (skcam.nn.LSTMClassifier) "
                f"or put a step that turns each window into a feature vector in front of it "
                f"(e.g. a Pipeline starting with FunctionTransformer(lambda X: X.reshape(len(X), "
                f"-1)) or window summary features)."
            ) from exc
        raise


def _member_outputs(estimator, X, classes, need_proba):
    """A member's encoded predictions and, if needed, its probabilities."""
    if isinstance(estimator, LSTMClassifier):
        # its predict is the argmax of predict_proba: one forward pass instead of two
        proba = estimator.predict_proba(X)
        return np.argmax(proba, axis=1), proba
    y_pred = np.searchsorted(classes, estimator.predict(X))
    proba = estimator.predict_proba(X) if need_proba else None
    return y_pred, proba


class BalancedEnsembleClassifier(ClassifierMixin, BaseEstimator):
    """Ensemble of classifiers, each trained on all minority samples and a majority subset.

    Each member is a clone of ``estimator`` trained on every sample of the
    smallest class and its own random subset of each other class, of equal size by
    default (the paper's design against the class imbalance). Members vote.

    Parameters
    ----------
    estimator : estimator object, default=None
        The member classifier, cloned for each member. None means
        ``LSTMClassifier()`` (skorch LSTM, 3-D windows), the paper's member; any
        sklearn classifier works on 2-D input.
    n_estimators : int, default=15
        Number of members (the paper's ensemble size).
    voting : {"hard", "soft"}, default="hard"
        "hard": majority vote of the members' predicted classes (the paper's
        choice; averaging did worse there). "soft": argmax of the mean of the
        members' ``predict_proba``.
    sampling : {"independent", "disjoint"}, default="independent"
        "independent": each member's majority subset is drawn independently
        (subsets may overlap). "disjoint": the majority samples are partitioned, so
        no majority sample is seen by two members; ``fit`` raises a ValueError when
        a class has fewer than ``n_estimators`` times its per-member size.
    majority_per_member : "auto", int or float, default="auto"
        Samples drawn from each non-minority class per member. "auto": as many as
        the minority class has (balanced members). An int: that many. A float: that
        multiple of the minority count (rounded up). Capped at the class size.
    random_state : int, RandomState instance or None, default=None
        Seeds the undersampling and gives each member its own seed: every
        ``random_state`` parameter of a member (nested ones too) is set from it,
        overriding the estimator's own value so that members differ.
    n_jobs : int or None, default=None
        Members fitted (and predicting) in parallel with joblib; None means 1.
        When more than one job runs, a member's ``n_threads`` left at None is set
        to 1, so parallel torch fits do not oversubscribe the cores. Use joblib's
        default process-based backend with torch members: torch's thread count is
        process-wide.
    verbose : int, default=0
        joblib's verbosity.
    member_training : {"sequential", "batched"}, default="sequential"
        "sequential": each member is fitted on its own (``n_jobs`` of them in
        parallel). "batched": all members are trained together as one batched
        network (:func:`skcam.nn.fit_batched`), which equals sequential training
        to float rounding; it needs :class:`~skcam.nn.LSTMClassifier` members and
        ignores ``n_jobs``. It is for GPUs (``LSTMClassifier(device="auto")``); on
        the CPU it measured slower than sequential members. See :ref:`gpu`.

    Attributes
    ----------
    estimators_ : list of estimators
        The fitted members.
    estimators_samples_ : list of ndarray
        Sorted indices (into the training ``X``) of each member's training samples.
    classes_ : ndarray of shape (n_classes,)
        Class labels.
    class_counts_ : ndarray of shape (n_classes,)
        Training samples per class.
    minority_class_ : object
        The class every member sees in full (the smallest; the first on ties).
    n_features_in_ : int
        ``X.shape[1]`` seen in ``fit``: features for 2-D input, time steps for
        3-D windows.

    See Also
    --------
    skcam.nn.LSTMClassifier : The paper's member network.
    imblearn.ensemble.BalancedBaggingClassifier : Bootstraps, then undersamples;
        rejects 3-D input.

    Notes
    -----
    **Tie rule (hard voting).** With an even number of members, several classes
    or :meth:`staged_predict`, votes can tie. A tie goes to the tied class with
    the highest mean member probability (soft voting among the tied classes: the
    vote carries no preference there, the members' confidence does); if the
    members have no ``predict_proba`` or these tie too, to the tied class with the
    fewest training samples (the minority class, whose detection is the point of
    balancing), then to the first in ``classes_``. ``predict_proba`` gives the
    vote fractions, so on an exact tie it shows the tie (e.g. 0.5/0.5) that
    ``predict`` resolves. With the default 15 members and two classes no tie can
    occur.

    **Sampling.** imbalanced-learn's samplers reject 3-D ``X``, so the sample
    *indices* are undersampled: :class:`~imblearn.under_sampling.RandomUnderSampler`
    runs on an index column and its ``sample_indices_`` slice ``X``. In disjoint
    mode it draws each member from the majority samples no earlier member took.
    Any number of classes is supported: every class is undersampled to the
    per-member size except the smallest.

    **3-D input.** ``X`` keeps its dimensionality: 2-D goes to the members as is,
    3-D windows go to sequence models. A member that rejects 3-D windows raises
    an informative ValueError (no silent flattening: flattening discards the time
    structure and is a modelling choice; put it in a Pipeline as the member).

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.tree import DecisionTreeClassifier
    >>> from skcam.ensemble import BalancedEnsembleClassifier
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(size=(300, 4))
    >>> y = (X[:, 0] > 1.2).astype(int)  # about 12 % positives
    >>> ens = BalancedEnsembleClassifier(DecisionTreeClassifier(), n_estimators=5,
    ...                                  random_state=0).fit(X, y)
    >>> n_pos = (y == 1).sum()
    >>> all(len(idx) == 2 * n_pos for idx in ens.estimators_samples_)
    True
    >>> ens.predict_members(X[:3]).shape
    (5, 3)
    >>> [round(float(np.mean(p == y)), 2) > 0.8 for p in ens.staged_predict(X)]
    [True, True, True, True, True]
    """

    _parameter_constraints = {
        "estimator": [HasMethods(["fit", "predict"]), None],
        "n_estimators": [Interval(Integral, 1, None, closed="left")],
        "voting": [StrOptions({"hard", "soft"})],
        "sampling": [StrOptions({"independent", "disjoint"})],
        "majority_per_member": [
            StrOptions({"auto"}),
            Interval(Integral, 1, None, closed="left"),
            Interval(Real, 0, None, closed="neither"),
        ],
        "random_state": ["random_state"],
        "n_jobs": [Integral, None],
        "verbose": ["verbose"],
        "member_training": [StrOptions({"sequential", "batched"})],
    }

    def __init__(
        self,
        estimator=None,
        n_estimators=15,
        voting="hard",
        sampling="independent",
        majority_per_member="auto",
        random_state=None,
        n_jobs=None,
        verbose=0,
        member_training="sequential",
    ):
        self.estimator = estimator
        self.n_estimators = n_estimators
        self.voting = voting
        self.sampling = sampling
        self.majority_per_member = majority_per_member
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.verbose = verbose
        self.member_training = member_training

    def _get_estimator(self):
        return LSTMClassifier() if self.estimator is None else self.estimator

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        member_tags = get_tags(self._get_estimator()).input_tags
        tags.input_tags.three_d_array = member_tags.three_d_array
        tags.input_tags.allow_nan = member_tags.allow_nan
        tags.input_tags.sparse = False
        return tags

    def _per_member_sizes(self, counts, minority):
        """Samples per member of each class (the minority class: all of it)."""
        n_min = counts[minority]
        if self.majority_per_member == "auto":
            target = n_min
        elif isinstance(self.majority_per_member, Integral):
            target = int(self.majority_per_member)
        else:
            target = max(1, math.ceil(self.majority_per_member * n_min))
        sizes = np.minimum(counts, target)
        sizes[minority] = n_min
        return sizes

    def _draw_samples(self, y_enc, sizes, minority, seeds):
        """Index arrays, one per member, drawn with RandomUnderSampler on an index column."""
        n = len(y_enc)
        if self.sampling == "independent":
            samples = []
            strategy = dict(enumerate(sizes.tolist()))
            index_column = np.arange(n).reshape(-1, 1)
            for seed in seeds:
                sampler = RandomUnderSampler(sampling_strategy=strategy, random_state=seed)
                sampler.fit_resample(index_column, y_enc)
                samples.append(np.sort(sampler.sample_indices_))
            return samples

        counts = np.bincount(y_enc, minlength=len(sizes))
        for c, (size, count) in enumerate(zip(sizes, counts, strict=True)):
            if c != minority and self.n_estimators * size > count:
                raise ValueError(
                    f"sampling='disjoint' needs n_estimators * per-member size = "
                    f"{self.n_estimators} * {size} = {self.n_estimators * size} samples of class "
                    f"{np.asarray(self.classes_[c]).tolist()!r}, which has {count}. Use fewer "
                    f"members, a smaller majority_per_member, or sampling='independent'."
                )
        pool = np.arange(n)  # minority samples + majority samples not yet taken
        samples = []
        for seed in seeds:
            strategy = dict(enumerate(sizes.tolist()))
            sampler = RandomUnderSampler(sampling_strategy=strategy, random_state=seed)
            sampler.fit_resample(pool.reshape(-1, 1), y_enc[pool])
            chosen = pool[sampler.sample_indices_]
            samples.append(np.sort(chosen))
            taken = chosen[y_enc[chosen] != minority]
            pool = np.setdiff1d(pool, taken, assume_unique=True)
        return samples

    @_fit_context(prefer_skip_nested_validation=False)
    def fit(self, X, y):
        """Fit the members, each on all minority samples and its own majority subset.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Training data: 2-D for classical members, 3-D windows for sequence
            members such as :class:`~skcam.nn.LSTMClassifier` (which also reads
            2-D input as one channel).
        y : array-like of shape (n_samples,)
            Class labels (at least two classes).

        Returns
        -------
        self : BalancedEnsembleClassifier
            The fitted ensemble.
        """
        estimator = self._get_estimator()
        allow_nan = get_tags(estimator).input_tags.allow_nan
        X, y = validate_data(self, X, y, allow_nd=True, ensure_all_finite=not allow_nan)
        check_classification_targets(y)
        self.classes_, y_enc = np.unique(y, return_inverse=True)
        if len(self.classes_) < 2:
            raise ValueError(
                f"{type(self).__name__} needs samples of at least 2 classes; got 1 class "
                f"({np.asarray(self.classes_[0]).tolist()!r})."
            )
        if self.voting == "soft" and not hasattr(estimator, "predict_proba"):
            raise ValueError(
                f"voting='soft' needs members with predict_proba; "
                f"{type(estimator).__name__} has none."
            )
        self.class_counts_ = np.bincount(y_enc)
        minority = int(np.argmin(self.class_counts_))
        self.minority_class_ = self.classes_[minority]
        sizes = self._per_member_sizes(self.class_counts_, minority)

        rng = check_random_state(self.random_state)
        sampler_seeds = rng.randint(_MAX_SEED, size=self.n_estimators)
        member_seeds = rng.randint(_MAX_SEED, size=self.n_estimators)
        self.estimators_samples_ = self._draw_samples(y_enc, sizes, minority, sampler_seeds)

        single_thread = effective_n_jobs(self.n_jobs) > 1
        members = [
            _set_member_params(clone(estimator), int(seed), single_thread)
            for seed in member_seeds
        ]
        if self.member_training == "batched":
            if type(estimator) is not LSTMClassifier:
                raise ValueError(
                    f"member_training='batched' needs LSTMClassifier members; got "
                    f"{type(estimator).__name__}. Use member_training='sequential'."
                )
            idx = self.estimators_samples_
            self.estimators_ = fit_batched(members, [X[i] for i in idx], [y[i] for i in idx])
            return self
        self.estimators_ = Parallel(n_jobs=self.n_jobs, verbose=self.verbose)(
            delayed(_fit_member)(member, X[idx], y[idx])
            for member, idx in zip(members, self.estimators_samples_, strict=True)
        )
        return self

    def _outputs(self, X):
        """Members' encoded predictions (n_members, n) and probabilities (or None)."""
        check_is_fitted(self)
        allow_nan = get_tags(self._get_estimator()).input_tags.allow_nan
        X = validate_data(self, X, reset=False, allow_nd=True, ensure_all_finite=not allow_nan)
        members = self.estimators_
        need_proba = self.voting == "soft" or hasattr(members[0], "predict_proba")
        outputs = Parallel(n_jobs=self.n_jobs, verbose=self.verbose)(
            delayed(_member_outputs)(m, X, self.classes_, need_proba) for m in members
        )
        votes = np.stack([v for v, _ in outputs])
        proba = np.stack([p for _, p in outputs]) if need_proba else None
        return votes, proba

    def _hard_winner(self, counts, mean_proba):
        """Index of the winning class per sample, with the documented tie rule."""
        best = counts == counts.max(axis=1, keepdims=True)
        if mean_proba is not None:
            masked = np.where(best, mean_proba, -np.inf)
            best &= masked == masked.max(axis=1, keepdims=True)
        preference = np.argsort(self.class_counts_, kind="stable")  # minority first
        return preference[np.argmax(best[:, preference], axis=1)]

    def _combine(self, counts, sum_proba, k):
        """``(winner index, proba)`` of k members from their vote counts and summed probas."""
        mean_proba = None if sum_proba is None else sum_proba / k
        if self.voting == "soft":
            return np.argmax(mean_proba, axis=1), mean_proba
        return self._hard_winner(counts, mean_proba), counts / k

    def _staged(self, X):
        """Yield ``(winner index, proba)`` for the first k = 1..n_estimators members."""
        votes, proba = self._outputs(X)
        one_hot = votes[:, :, np.newaxis] == np.arange(len(self.classes_))
        counts = np.cumsum(one_hot, axis=0)
        sum_proba = None if proba is None else np.cumsum(proba, axis=0)
        for k in range(len(votes)):
            yield self._combine(counts[k], None if sum_proba is None else sum_proba[k], k + 1)

    def _final(self, X):
        votes, proba = self._outputs(X)
        counts = (votes[:, :, np.newaxis] == np.arange(len(self.classes_))).sum(axis=0)
        return self._combine(counts, None if proba is None else proba.sum(axis=0), len(votes))

    def predict(self, X):
        """Ensemble prediction: majority vote (hard) or mean probability (soft).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Samples.

        Returns
        -------
        y_pred : ndarray of shape (n_samples,)
            Predicted classes; hard-vote ties follow the rule in the Notes.
        """
        winner, _ = self._final(X)
        return self.classes_[winner]

    def predict_proba(self, X):
        """Fraction of member votes per class (hard) or mean member probability (soft).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Samples.

        Returns
        -------
        proba : ndarray of shape (n_samples, n_classes)
            Rows sum to 1, columns in the order of ``classes_``.
        """
        _, proba = self._final(X)
        return proba

    def predict_members(self, X):
        """Each member's predicted classes.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Samples.

        Returns
        -------
        y_members : ndarray of shape (n_estimators, n_samples)
            Row ``i`` holds member ``i``'s predictions.
        """
        votes, _ = self._outputs(X)
        return self.classes_[votes]

    def staged_predict(self, X):
        """Ensemble predictions of the first k members, for k = 1 .. n_estimators.

        The "accuracy vs ensemble size" curve: members are evaluated once and
        combined cumulatively, with the same voting and tie rule as :meth:`predict`.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Samples.

        Yields
        ------
        y_pred : ndarray of shape (n_samples,)
            Predictions of the ensemble of the first k members.
        """
        for winner, _ in self._staged(X):
            yield self.classes_[winner]

    def staged_predict_proba(self, X):
        """:meth:`predict_proba` of the first k members, for k = 1 .. n_estimators.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Samples.

        Yields
        ------
        proba : ndarray of shape (n_samples, n_classes)
            Vote fractions (hard) or mean probabilities (soft) of the first k members.
        """
        for _, proba in self._staged(X):
            yield proba
