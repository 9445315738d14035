"""`BalancedEnsembleClassifier`: members trained on all minority samples and a majority subset."""

import inspect
import math
from numbers import Integral, Real

import numpy as np
from imblearn.under_sampling import RandomUnderSampler
from joblib import Parallel, delayed, effective_n_jobs
from sklearn.base import BaseEstimator, ClassifierMixin, _fit_context, clone
from sklearn.pipeline import Pipeline
from sklearn.utils import check_random_state, get_tags
from sklearn.utils._param_validation import HasMethods, Interval, StrOptions
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from ..nn import LSTMClassifier  # the default member only (estimator=None)
from ..utils import FEATURE_NAMES_IN, MAX_SEED, Fitted, check_layout, check_window_length

__all__ = ["BalancedEnsembleClassifier"]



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
            new[key] = int(rng.randint(MAX_SEED))
        elif single_thread and (key == "n_threads" or key.endswith("__n_threads")):
            if params[key] is None:
                new[key] = 1
    if new:
        estimator.set_params(**new)
    return estimator


def _final_step(estimator):
    """The estimator whose ``fit`` would take a validation set: a Pipeline's last step."""
    return estimator.steps[-1][1] if isinstance(estimator, Pipeline) else estimator


def _takes_validation(estimator):
    final = _final_step(estimator)
    if final is None or isinstance(final, str):  # "passthrough"
        return False
    try:
        return "X_valid" in inspect.signature(final.fit).parameters
    except (TypeError, ValueError):  # pragma: no cover - builtins without a signature
        return False


def _fit_pipeline_with_validation(pipeline, X, y, X_valid, y_valid):
    """``pipeline.fit(X, y)``, its last step given the validation set as its steps see it.

    A Pipeline cannot route ``X_valid`` through its own steps (a fit parameter reaches
    a step untransformed), so the steps before the last are fitted here on the member's
    training samples, in place, as ``Pipeline.fit`` fits them, and the validation set
    is transformed by them before the last step's ``fit`` receives it.
    """
    Xt, Xv = X, X_valid
    for _, step in pipeline.steps[:-1]:
        if step is None or isinstance(step, str):  # "passthrough"
            continue
        Xt = step.fit_transform(Xt, y)
        Xv = step.transform(Xv)
    pipeline.steps[-1][1].fit(Xt, y, X_valid=Xv, y_valid=y_valid)
    return pipeline


def _fit_member(estimator, X, y, fit_params):
    try:
        if isinstance(estimator, Pipeline) and fit_params:
            return _fit_pipeline_with_validation(estimator, X, y, **fit_params)
        return estimator.fit(X, y, **fit_params)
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


def _member_proba(estimator, X, classes):
    """A member's class probabilities; one-hot votes for a member without ``predict_proba``.

    Every member is trained on samples of every class (the minority in full, the others
    undersampled), so its ``classes_`` are the ensemble's, in the same order.
    """
    if hasattr(estimator, "predict_proba"):
        return np.asarray(estimator.predict_proba(X), dtype=np.float64)
    votes = np.searchsorted(classes, estimator.predict(X))
    return (votes[:, np.newaxis] == np.arange(len(classes))).astype(np.float64)


def _one_per_class(counts, state):
    return None if len(counts) == len(state.get("classes_", ())) else "one count per class"


def _one_per_sample_set(members, state):
    if members and len(members) == len(state.get("estimators_samples_", ())):
        return None
    return "a non-empty list with one member per entry of estimators_samples_"


class BalancedEnsembleClassifier(ClassifierMixin, BaseEstimator):
    """Ensemble of classifiers, each trained on all minority samples and a majority subset.

    Each member is a clone of ``estimator`` trained on every sample of the
    smallest class and its own random subset of each other class, of equal size by
    default (the paper's design against the class imbalance). Members vote
    (:meth:`predict`); :meth:`predict_proba` is their mean probability.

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
        Members fitted (and predicting) in parallel with joblib; None means 1, -1 all
        CPUs (joblib's convention); 0 is refused.
        When more than one job runs, a member's ``n_threads`` left at None is set
        to 1, so parallel torch fits do not oversubscribe the cores. Use joblib's
        default process-based backend with torch members: torch's thread count is
        process-wide.
    verbose : int, default=0
        joblib's verbosity.
    validation : {"shared", "member"}, default="shared"
        For members whose ``fit`` takes a fixed validation set (``X_valid``,
        ``y_valid``, as :class:`~skcam.nn.LSTMClassifier` for early stopping), or
        Pipelines whose last step's does (the steps before it are fitted on the
        member's samples and transform the validation set on its way to the last
        step, since a Pipeline cannot route it through its steps itself):
        ``"shared"`` draws ONE balanced validation set from the training data
        before the members are drawn and gives it to every member (the paper:
        ``validation_fraction`` of the minority samples of each group passed as
        ``groups`` to ``fit``, e.g. each recording, and as many samples of each
        other class from the same group; without ``groups``, a stratified random
        draw over all samples); these samples train no member. ``"member"``: each
        member holds out its own random split (the member's own option). Members
        whose ``fit`` takes no validation set ignore this.
    validation_fraction : float, default=0.15
        Fraction of the minority samples (per group) in the shared validation set.
    member_training : {"sequential", "batched"}, default="sequential"
        "sequential": each member is fitted on its own (``n_jobs`` of them in
        parallel). "batched": all members are trained together as one batched
        network through the member class's ``fit_batched(members, Xs, ys,
        **fit_params)`` class method (:meth:`skcam.nn.LSTMClassifier.fit_batched`,
        which equals sequential training to float rounding); it needs members whose
        class offers that method and ignores ``n_jobs``. It is for GPUs
        (``LSTMClassifier(device="auto")``); on the CPU it measured slower than
        sequential members. See :ref:`gpu`.

    Attributes
    ----------
    estimators_ : list of estimators
        The fitted members.
    estimators_samples_ : list of ndarray
        Sorted indices (into the training ``X``) of each member's training samples.
    validation_samples_ : ndarray
        Sorted indices of the shared validation set (empty when none was drawn).
    classes_ : ndarray of shape (n_classes,)
        Class labels.
    class_counts_ : ndarray of shape (n_classes,)
        Training samples per class.
    minority_class_ : object
        The class every member sees in full (the smallest; the first on ties).
    n_features_in_ : int
        ``X.shape[1]`` seen in ``fit``: features for 2-D input, time steps for
        3-D windows.
    n_channels_in_ : int
        Channels per time step, only for 3-D windows. A window with the time and
        channel axes swapped (aeon's layout) is refused with a message naming
        the axes (:func:`skcam.utils.check_layout`).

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
    balancing), then to the first in ``classes_``. :meth:`predict_votes` gives the
    vote fractions, so on an exact tie it shows the tie (e.g. 0.5/0.5) that
    ``predict`` resolves. With the default 15 members and two classes no tie can
    occur.

    **Probabilities.** :meth:`predict_proba` is the mean member probability
    whatever ``voting`` (imbalanced-learn's and scikit-learn's bagging semantics):
    a member contributes its ``predict_proba``, or a one-hot row of its vote when it
    has none. A member's vote is the argmax of its probabilities. All outputs come
    from one rule, :meth:`combine`, applied to :meth:`predict_members_proba`.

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
        # joblib's meaning: a positive count, or -1, -2, ... (all CPUs, all but one, ...);
        # 0 has none, and joblib said so only when the members were fitted
        "n_jobs": [Interval(Integral, 1, None, closed="left"),
                   Interval(Integral, None, -1, closed="right"), None],
        "verbose": ["verbose"],
        "validation": [StrOptions({"shared", "member"})],
        "validation_fraction": [Interval(Real, 0, 1, closed="neither")],
        "member_training": [StrOptions({"sequential", "batched"})],
    }

    _fitted_attributes = {
        "n_features_in_": Fitted("int", minimum=1),
        "n_channels_in_": Fitted("int", minimum=1, optional=True),  # 3-D input only
        "feature_names_in_": FEATURE_NAMES_IN,
        "classes_": Fitted("labels"),
        "class_counts_": Fitted("array", dtype="iu", shape=(None,), minimum=0,
                                check=_one_per_class),
        "minority_class_": Fitted("label"),
        "validation_samples_": Fitted("array", dtype="iu", shape=(None,), minimum=0),
        "estimators_samples_": Fitted("index_arrays"),
        "estimators_": Fitted("estimators", check=_one_per_sample_set),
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
        validation="shared",
        validation_fraction=0.15,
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
        self.validation = validation
        self.validation_fraction = validation_fraction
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

    def _draw_validation(self, y_enc, groups, minority, rng):
        """Indices of the shared balanced validation set (empty if too few samples)."""
        n_classes = int(y_enc.max()) + 1
        groups = np.zeros(len(y_enc)) if groups is None else groups
        chosen = []
        for g in np.unique(groups):
            in_group = np.flatnonzero(groups == g)
            n_min = int(round(self.validation_fraction * np.sum(y_enc[in_group] == minority)))
            if n_min == 0:
                continue
            for c in range(n_classes):
                pool = in_group[y_enc[in_group] == c]
                chosen.append(rng.choice(pool, min(n_min, pool.size), replace=False))
        valid = np.sort(np.concatenate(chosen)) if chosen else np.array([], dtype=int)
        remaining = np.bincount(np.delete(y_enc, valid), minlength=n_classes)
        if valid.size and (np.bincount(y_enc[valid], minlength=n_classes).min() == 0
                           or remaining.min() < 2):
            return np.array([], dtype=int)  # too small: members fall back to their own split
        return valid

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
    def fit(self, X, y, groups=None):
        """Fit the members, each on all minority samples and its own majority subset.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Training data: 2-D for classical members, 3-D windows for sequence
            members such as :class:`~skcam.nn.LSTMClassifier` (which also reads
            2-D input as one channel).
        y : array-like of shape (n_samples,)
            Class labels (at least two classes).
        groups : array-like of shape (n_samples,), default=None
            Recording (or surgeon) of each sample: the shared validation set takes
            ``validation_fraction`` of each group's minority samples. In a
            Pipeline: ``pipe.fit(X, y, <step name>__groups=groups)``.

        Returns
        -------
        self : BalancedEnsembleClassifier
            The fitted ensemble.
        """
        estimator = self._get_estimator()
        allow_nan = get_tags(estimator).input_tags.allow_nan
        check_layout(self, X, reset=True)
        X, y = validate_data(self, X, y, allow_nd=True, ensure_all_finite=not allow_nan)
        if X.ndim == 3:
            self.n_channels_in_ = X.shape[2]
        elif hasattr(self, "n_channels_in_"):
            del self.n_channels_in_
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
        if groups is not None:
            groups = np.asarray(groups)
            if groups.shape != (len(y),):
                raise ValueError(
                    f"groups must have one entry per sample, shape ({len(y)},); "
                    f"got {groups.shape}."
                )

        rng = check_random_state(self.random_state)
        sampler_seeds = rng.randint(MAX_SEED, size=self.n_estimators)
        member_seeds = rng.randint(MAX_SEED, size=self.n_estimators)
        valid_rng = np.random.RandomState(rng.randint(MAX_SEED))
        # a Pipeline member shares it too: its last step gets it through the steps
        takes_valid = _takes_validation(estimator)
        self.validation_samples_ = (
            self._draw_validation(y_enc, groups, minority, valid_rng)
            if self.validation == "shared" and takes_valid else np.array([], dtype=int)
        )
        pool = np.setdiff1d(np.arange(len(y_enc)), self.validation_samples_)
        sizes = self._per_member_sizes(np.bincount(y_enc[pool], minlength=len(self.classes_)),
                                       minority)
        self.estimators_samples_ = [
            pool[idx] for idx in self._draw_samples(y_enc[pool], sizes, minority, sampler_seeds)
        ]
        fit_params = {}
        if self.validation_samples_.size:
            fit_params = {"X_valid": X[self.validation_samples_],
                          "y_valid": y[self.validation_samples_]}

        single_thread = effective_n_jobs(self.n_jobs) > 1
        members = [
            _set_member_params(clone(estimator), int(seed), single_thread)
            for seed in member_seeds
        ]
        if self.member_training == "batched":
            # the protocol: the member's class fits several clones at once
            fit_together = getattr(type(estimator), "fit_batched", None)
            if not callable(fit_together):
                raise ValueError(
                    f"member_training='batched' needs members whose class fits several "
                    f"clones at once (a class method fit_batched(members, Xs, ys, **fit_params),"
                    f" as skcam.nn.LSTMClassifier has); {type(estimator).__name__} has none. "
                    "Use member_training='sequential'."
                )
            idx = self.estimators_samples_
            self.estimators_ = list(fit_together(
                members, [X[i] for i in idx], [y[i] for i in idx], **fit_params
            ))
            return self
        self.estimators_ = Parallel(n_jobs=self.n_jobs, verbose=self.verbose)(
            delayed(_fit_member)(member, X[idx], y[idx], fit_params)
            for member, idx in zip(members, self.estimators_samples_, strict=True)
        )
        return self

    def predict_members_proba(self, X):
        """Each member's class probabilities: the input of :meth:`combine`.

        A member without ``predict_proba`` contributes its vote as a one-hot row.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Samples.

        Returns
        -------
        member_proba : ndarray of shape (n_estimators, n_samples, n_classes)
            Row ``i`` holds member ``i``'s probabilities, columns in the order of
            ``classes_``.
        """
        check_is_fitted(self)
        allow_nan = get_tags(self._get_estimator()).input_tags.allow_nan
        check_layout(self, X, reset=False)
        if hasattr(self, "n_channels_in_"):  # fitted on 3-D windows: axis 1 is time steps
            check_window_length(self, X, min_ndim=3)
        X = validate_data(self, X, reset=False, allow_nd=True, ensure_all_finite=not allow_nan)
        probas = Parallel(n_jobs=self.n_jobs, verbose=self.verbose)(
            delayed(_member_proba)(m, X, self.classes_) for m in self.estimators_
        )
        return np.stack(probas)

    def _hard_winner(self, counts, mean_proba):
        """Index of the winning class per sample, with the documented tie rule."""
        best = counts == counts.max(axis=1, keepdims=True)
        masked = np.where(best, mean_proba, -np.inf)
        best &= masked == masked.max(axis=1, keepdims=True)
        preference = np.argsort(self.class_counts_, kind="stable")  # minority first
        return preference[np.argmax(best[:, preference], axis=1)]

    def combine(self, member_proba, *, output="proba"):
        """The ensemble's combine rule: members' probabilities to the ensemble's output.

        Every prediction method of the ensemble (and any compiled or streaming
        runtime that evaluates the members itself) goes through this one rule:

        * ``"proba"``: the mean member probability, whatever ``voting`` (the
          semantics of imbalanced-learn's and scikit-learn's bagging ensembles);
        * ``"votes"``: the fraction of members whose most probable class (argmax of
          their probabilities, first class on a tie) is each class;
        * ``"predict"``: the class ``voting`` picks: the majority vote with the tie
          rule of the Notes (``"hard"``), or the argmax of the mean probability
          (``"soft"``).

        Parameters
        ----------
        member_proba : array-like of shape (n_members, n_samples, n_classes)
            Probabilities of any number of members (e.g. the first k, for an ensemble
            of k), columns in the order of ``classes_``, as
            :meth:`predict_members_proba` returns them.
        output : {"proba", "votes", "predict"}, default="proba"
            What to return.

        Returns
        -------
        combined : ndarray of shape (n_samples, n_classes) or (n_samples,)
            Mean probabilities or vote fractions (rows sum to 1), or class labels
            from ``classes_`` for ``"predict"``.

        Examples
        --------
        >>> import numpy as np
        >>> from sklearn.tree import DecisionTreeClassifier
        >>> from skcam.ensemble import BalancedEnsembleClassifier
        >>> X = np.arange(20.0).reshape(-1, 1)
        >>> ens = BalancedEnsembleClassifier(DecisionTreeClassifier(), n_estimators=3,
        ...                                  random_state=0).fit(X, X[:, 0] > 14)
        >>> P = np.array([[[0.6, 0.4]], [[0.2, 0.8]], [[0.45, 0.55]]])  # 3 members, 1 sample
        >>> ens.combine(P).round(2).tolist()
        [[0.42, 0.58]]
        >>> ens.combine(P, output="votes").round(2).tolist()
        [[0.33, 0.67]]
        >>> ens.combine(P, output="predict").tolist()
        [True]
        """
        check_is_fitted(self)
        if output not in ("proba", "votes", "predict"):
            raise ValueError(
                f"output must be 'proba', 'votes' or 'predict'; got {output!r}."
            )
        P = np.asarray(member_proba, dtype=np.float64)
        n_classes = len(self.classes_)
        if P.ndim != 3 or P.shape[0] < 1 or P.shape[2] != n_classes:
            raise ValueError(
                f"member_proba must have shape (n_members >= 1, n_samples, n_classes="
                f"{n_classes}); got {P.shape}."
            )
        mean_proba = P.mean(axis=0)
        if output == "proba":
            return mean_proba
        if output == "predict" and self.voting == "soft":
            return self.classes_[np.argmax(mean_proba, axis=1)]
        votes = np.argmax(P, axis=2)
        counts = (votes[:, :, np.newaxis] == np.arange(n_classes)).sum(axis=0)
        if output == "votes":
            return counts / P.shape[0]
        return self.classes_[self._hard_winner(counts, mean_proba)]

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
        return self.combine(self.predict_members_proba(X), output="predict")

    def predict_proba(self, X):
        """Mean member probability per class, whatever ``voting``.

        imbalanced-learn's semantics: a calibrated-as-the-members score with as many
        distinct values as the members give, not the coarse vote fractions (those
        are :meth:`predict_votes`). With ``voting="hard"``, :meth:`predict` follows
        the vote, so on a few samples it can differ from the argmax of this.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Samples.

        Returns
        -------
        proba : ndarray of shape (n_samples, n_classes)
            Rows sum to 1, columns in the order of ``classes_``.
        """
        return self.combine(self.predict_members_proba(X), output="proba")

    def predict_log_proba(self, X):
        """Logarithm of :meth:`predict_proba` (``-inf`` where a probability is 0).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Samples.

        Returns
        -------
        log_proba : ndarray of shape (n_samples, n_classes)
            Columns in the order of ``classes_``.
        """
        with np.errstate(divide="ignore"):
            return np.log(self.predict_proba(X))

    def decision_function(self, X):
        """Log-odds of the mean member probability: a score that ranks as :meth:`predict_proba`.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Samples.

        Returns
        -------
        score : ndarray of shape (n_samples,) or (n_samples, n_classes)
            Two classes: ``log(p1) - log(p0)`` of the mean probabilities (positive
            favours ``classes_[1]``), probabilities clipped to ``[1e-15, 1 - 1e-15]``
            so the score stays finite. More classes: the log of the mean
            probabilities, clipped the same way.
        """
        log_proba = np.log(np.clip(self.predict_proba(X), 1e-15, 1 - 1e-15))
        if len(self.classes_) == 2:
            return log_proba[:, 1] - log_proba[:, 0]
        return log_proba

    def predict_votes(self, X):
        """Fraction of members voting for each class (the hard vote's tally).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Samples.

        Returns
        -------
        votes : ndarray of shape (n_samples, n_classes)
            Rows sum to 1, multiples of ``1 / n_estimators``; columns in the order of
            ``classes_``. On an exact tie (e.g. 0.5/0.5) :meth:`predict` follows the
            tie rule of the Notes.
        """
        return self.combine(self.predict_members_proba(X), output="votes")

    def predict_members(self, X):
        """Each member's vote: the most probable class of its probabilities.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Samples.

        Returns
        -------
        y_members : ndarray of shape (n_estimators, n_samples)
            Row ``i`` holds member ``i``'s vote.
        """
        return self.classes_[np.argmax(self.predict_members_proba(X), axis=2)]

    def _staged(self, X, output):
        member_proba = self.predict_members_proba(X)
        for k in range(1, len(member_proba) + 1):
            yield self.combine(member_proba[:k], output=output)

    def staged_predict(self, X):
        """Ensemble predictions of the first k members, for k = 1 .. n_estimators.

        The "accuracy vs ensemble size" curve: members are evaluated once and
        combined with :meth:`combine`, with the same voting and tie rule as
        :meth:`predict`.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Samples.

        Yields
        ------
        y_pred : ndarray of shape (n_samples,)
            Predictions of the ensemble of the first k members.
        """
        yield from self._staged(X, "predict")

    def staged_predict_proba(self, X):
        """:meth:`predict_proba` of the first k members, for k = 1 .. n_estimators.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_samples, n_timesteps, n_channels)
            Samples.

        Yields
        ------
        proba : ndarray of shape (n_samples, n_classes)
            Mean probabilities of the first k members.
        """
        yield from self._staged(X, "proba")
