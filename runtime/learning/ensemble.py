"""The ``ensemble`` learner: a cross-validated blend of several model families, for measured tables.

No single family wins on real systems (measured on six, ``benchmarks/learning_realsystems.py`` and
``docs/learning.md``): boosting does best overall, the forest on Berkeley DB Java, the Gaussian process on x264
and Berkeley DB C, a smoothing GP and a line plus trees on LLVM, the polynomial on small samples. So every family
is fitted and scored by 5-fold cross-validated mean relative error, the seven best of the ten are refitted on all
samples and blended with weights ``1 / cv_error ** 2`` (normalised): on few samples the CV errors are too noisy to
trust one family, and averaging good families of different kinds cancels part of each one's error. Measurements
that are all positive are modelled on the log scale (performance varies multiplicatively across options, and
relative error is what is scored); the blend is then ``exp(sum w_i * log_model_i)``. With any zero or negative
measurement, everything is on the measured scale.

The families (all deterministic for a seed):

- ``polynomial``: the relaxed lasso over every option and pair (``sparse``'s basis pursuit is left out: its linear
  programs cost seconds per fit on 20 options, six fits per family, and tables are not sums of non-negative parts);
- ``boost-shallow``: gradient boosting, 500 trees of depth 2, learning rate 0.04, row subsample 0.7;
- ``boost-deep``: gradient boosting, 300 trees of depth 5, learning rate 0.04;
- ``forest``: a random forest of 100 trees; ``extra-trees``: 200 extremely randomised trees, half the options
  tried at each split;
- ``gp`` and ``gp-linear``: a Gaussian process with an automatic-relevance RBF kernel and white noise, and the same
  plus a dot-product kernel, hyperparameters by marginal likelihood (the better of two starts); ``gp-smooth``: the
  first started from a noise level of 0.1, where the likelihood finds the smoothing optimum;
- ``networks``: the average of five small ReLU networks with a strong weight penalty;
- ``linear-trees``: a ridge regression on the options plus extra-trees on its residuals.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from arcus.runtime.learning.dense import KernelModel, NetworkModel
from arcus.runtime.learning.features import bits, config_ids, pairwise_terms, to_polynomial
from arcus.runtime.learning.lasso import fit_lasso
from arcus.runtime.learning.predictor import CartModel, ExpModel, Model, SumModel
from arcus.runtime.learning.threads import single_threaded

__all__ = ["FAMILIES", "fit_ensemble", "score_families"]

FOLDS = 5
#: How many of the best families are blended, and the power of the inverse CV error that weights them.
BLEND = 7
SHARPNESS = 2

#: ``(0/1 matrix, targets, seed) -> fitted estimator with predict(matrix)``
Fit = Callable[[npt.NDArray[np.float64], npt.NDArray[np.float64], int], Any]


def _boost(depth: int, trees: int, subsample: float) -> Fit:
    def fit(x: npt.NDArray[np.float64], z: npt.NDArray[np.float64], seed: int) -> Any:
        from sklearn.ensemble import GradientBoostingRegressor

        return GradientBoostingRegressor(
            n_estimators=trees, learning_rate=0.04, max_depth=depth, subsample=subsample, random_state=seed
        ).fit(x, z)

    return fit


def _forest(x: npt.NDArray[np.float64], z: npt.NDArray[np.float64], seed: int) -> Any:
    from sklearn.ensemble import RandomForestRegressor

    return RandomForestRegressor(100, random_state=seed).fit(x, z)


def _extra_trees(x: npt.NDArray[np.float64], z: npt.NDArray[np.float64], seed: int) -> Any:
    from sklearn.ensemble import ExtraTreesRegressor

    return ExtraTreesRegressor(200, max_features=0.5, random_state=seed).fit(x, z)


def _standardise(z: npt.NDArray[np.float64]) -> tuple[float, float]:
    """Return the mean and standard deviation a family fits ``(z - mean) / sd`` with (sd 1 for constant targets).

    The model forms carry both back as ``offset`` and ``scale``.
    """
    return float(z.mean()), float(z.std()) or 1.0


class _Gp:
    """A GP on standardised targets (so the posterior mean is ``mean + sd * K @ alpha`` from public attributes).

    The marginal likelihood has several optima: one in which white noise explains everything and the GP predicts
    about the mean, one that interpolates every sample, one that smooths. Started from length scales of 3 and
    noise 0.001 alone, the GP fell into the first on LLVM (6 % error at 55 samples, where a straight line makes
    2.7 %). So the hyperparameters are optimised from each of ``starts`` (length scale of every option, noise
    level; deterministic, where scikit-learn's own restarts draw from the bounds, 1e-5 to 1e5) and the fit with
    the greatest marginal likelihood is kept. With a few dozen samples the likelihood often prefers interpolating
    where smoothing predicts better, so the smoothing start is a family of its own, and cross-validation judges.
    """

    def __init__(
        self,
        x: npt.NDArray[np.float64],
        z: npt.NDArray[np.float64],
        seed: int,
        *,
        linear: bool,
        starts: tuple[tuple[float, float], ...],
    ) -> None:
        import warnings

        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, DotProduct, WhiteKernel

        self.mean, self.sd = _standardise(z)
        fits = []
        with warnings.catch_warnings():
            # A length scale at its bound (an option with no influence) is a result, not a failure.
            warnings.simplefilter("ignore", ConvergenceWarning)
            for length, noise in starts:
                rbf = ConstantKernel() * RBF(np.full(x.shape[1], length))
                kernel = (rbf + DotProduct() if linear else rbf) + WhiteKernel(noise)
                fits.append(GaussianProcessRegressor(kernel, random_state=seed).fit(x, (z - self.mean) / self.sd))
        self.gp = max(fits, key=lambda gp: float(gp.log_marginal_likelihood_value_))

    def predict(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return np.asarray(self.mean + self.sd * self.gp.predict(x), dtype=np.float64)


class _Nets:
    """Five small ReLU networks (two hidden layers of 64) on standardised targets, averaged.

    scikit-learn's ``MLPRegressor`` with L-BFGS, a strong weight penalty (``alpha = 1``) and at most 150
    iterations (stopping early is as accurate as 2,000 iterations on LLVM and SQLite, and 3-12 times faster): on a
    few dozen samples one network's fit depends on its initial weights, the average of five much less.
    """

    NETS = 5

    def __init__(self, x: npt.NDArray[np.float64], z: npt.NDArray[np.float64], seed: int) -> None:
        import warnings

        from sklearn.exceptions import ConvergenceWarning
        from sklearn.neural_network import MLPRegressor

        self.mean, self.sd = _standardise(z)
        target = (z - self.mean) / self.sd
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            self.nets = [
                MLPRegressor(
                    hidden_layer_sizes=(64, 64), alpha=1.0, solver="lbfgs", max_iter=150, random_state=seed + k
                ).fit(x, target)
                for k in range(self.NETS)
            ]

    def predict(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return np.asarray(self.mean + self.sd * np.mean([n.predict(x) for n in self.nets], axis=0), dtype=np.float64)


class _Poly:
    """The polynomial family on 0/1 rows: the relaxed lasso over every option and pair."""

    def __init__(self, x: npt.NDArray[np.float64], z: npt.NDArray[np.float64], seed: int) -> None:
        options = tuple(f"o{i}" for i in range(x.shape[1]))
        self.model = fit_lasso(config_ids(x), z, options, seed)

    def predict(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return self.model.predict(config_ids(x))


class _LinearTrees:
    """A ridge regression on the options, and extremely randomised trees on what it leaves.

    Trees spend their splits on main effects a line fits in one coefficient each; with the line taken out first
    they model only the interactions (on LLVM, mostly additive: 2.06 % at 55 samples, the trees alone 2.19 %).
    """

    def __init__(self, x: npt.NDArray[np.float64], z: npt.NDArray[np.float64], seed: int) -> None:
        from sklearn.linear_model import RidgeCV

        self.line = RidgeCV(alphas=np.logspace(-3, 2, 20)).fit(x, z)
        self.trees = _extra_trees(x, z - self.line.predict(x), seed)

    def predict(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return np.asarray(self.line.predict(x) + self.trees.predict(x), dtype=np.float64)


#: The GPs' starts, (length scale of every option, noise level): interpolating or smoothing, the likelier kept.
_GP_STARTS = ((1.0, 1e-3), (3.0, 1e-3))
_GP_SMOOTH_STARTS = ((3.0, 0.1),)

#: Each family's fit, the same on either scale (the caller passes log or measured values).
FAMILIES: dict[str, Fit] = {
    "polynomial": _Poly,
    "boost-shallow": _boost(2, 500, 0.7),
    "boost-deep": _boost(5, 300, 1.0),
    "forest": _forest,
    "extra-trees": _extra_trees,
    "gp": lambda x, z, s: _Gp(x, z, s, linear=False, starts=_GP_STARTS),
    "gp-linear": lambda x, z, s: _Gp(x, z, s, linear=True, starts=_GP_STARTS),
    "gp-smooth": lambda x, z, s: _Gp(x, z, s, linear=False, starts=_GP_SMOOTH_STARTS),
    "networks": _Nets,
    "linear-trees": _LinearTrees,
}


def _relative_error(y: npt.NDArray[np.float64], p: npt.NDArray[np.float64]) -> float:
    """Mean relative error over the non-zero measurements (the absolute error's mean when all are zero)."""
    nz = y != 0.0
    if not nz.any():
        return float(np.mean(np.abs(p - y)))
    return float(np.mean(np.abs(p[nz] - y[nz]) / np.abs(y[nz])))


def _load_native_libraries() -> None:
    """Load the BLAS and OpenMP libraries the families use (scipy and scikit-learn bring their own), so that
    :func:`single_threaded` limits them: a thread-pool limit reaches only the libraries loaded when it is set."""
    import scipy.optimize  # noqa: F401
    import sklearn.ensemble
    import sklearn.gaussian_process
    import sklearn.neural_network  # noqa: F401


def score_families(
    configs: npt.NDArray[np.int64], y: npt.NDArray[np.float64], n_options: int, seed: int
) -> tuple[bool, dict[str, float]]:
    """Return whether the log scale is used, and each family's cross-validated mean relative error."""
    y = np.asarray(y, dtype=np.float64)
    log = bool(np.all(y > 0.0))
    _load_native_libraries()
    with single_threaded():
        return log, _scores(bits(configs, n_options), y, log, seed)


def _scores(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64], log: bool, seed: int) -> dict[str, float]:
    from sklearn.model_selection import KFold

    z = np.log(y) if log else y
    scores: dict[str, float] = {}
    folds = list(KFold(min(FOLDS, len(y)), shuffle=True, random_state=seed).split(x))
    for name, fit in FAMILIES.items():
        errors = []
        for train, test in folds:
            p = fit(x[train], z[train], seed).predict(x[test])
            errors.append(_relative_error(y[test], np.exp(p) if log else p))
        scores[name] = float(np.mean(errors))
    return scores


def _to_model(estimator: Any, options: tuple[str, ...]) -> Model:
    """Turn a fitted family estimator into one of Arcus's model forms."""
    from sklearn.ensemble import ExtraTreesRegressor, GradientBoostingRegressor, RandomForestRegressor

    if isinstance(estimator, _Poly):
        return dataclasses.replace(estimator.model, options=options)
    if isinstance(estimator, GradientBoostingRegressor):
        trees = [CartModel.from_sklearn(t.tree_, options) for t in estimator.estimators_[:, 0]]
        rate = float(estimator.learning_rate)
        # The constant the boosting starts from: the prediction of all-off minus what the trees add to it.
        offset = float(estimator.predict(np.zeros((1, len(options))))[0]) - rate * sum(
            float(t.predict(np.zeros((1, len(options))))[0]) for t in estimator.estimators_[:, 0]
        )
        return SumModel(options, offset, (rate,) * len(trees), tuple(trees))
    if isinstance(estimator, RandomForestRegressor | ExtraTreesRegressor):
        trees = [CartModel.from_sklearn(t.tree_, options) for t in estimator.estimators_]
        return SumModel(options, 0.0, (1.0 / len(trees),) * len(trees), tuple(trees))
    if isinstance(estimator, _Gp):
        return _kernel(estimator, options)
    if isinstance(estimator, _LinearTrees):
        mains = pairwise_terms(len(options), interactions=False)
        line = to_polynomial(options, mains, float(estimator.line.intercept_), estimator.line.coef_)
        return SumModel(options, 0.0, (1.0, 1.0), (line, _to_model(estimator.trees, options)))
    if isinstance(estimator, _Nets):
        nets = tuple(_network(n, options, estimator.mean, estimator.sd) for n in estimator.nets)
        return SumModel(options, 0.0, (1.0 / len(nets),) * len(nets), nets)
    raise TypeError(f"no model form for {type(estimator).__name__}")


def _network(net: Any, options: tuple[str, ...], offset: float, scale: float) -> NetworkModel:
    layers = tuple(
        (tuple(tuple(float(v) for v in row) for row in w), tuple(float(v) for v in b))
        for w, b in zip(net.coefs_, net.intercepts_, strict=True)
    )
    return NetworkModel(options, layers, str(net.activation), offset, scale)


def _kernel(estimator: _Gp, options: tuple[str, ...]) -> KernelModel:
    gp = estimator.gp
    params = gp.kernel_.get_params()
    if "k1__k1__k1__constant_value" in params:  # (C * RBF + DotProduct) + White
        amplitude = params["k1__k1__k1__constant_value"]
        length = params["k1__k1__k2__length_scale"]
        bias, slope = float(params["k1__k2__sigma_0"]) ** 2, 1.0
    else:  # C * RBF + White
        amplitude = params["k1__k1__constant_value"]
        length = params["k1__k2__length_scale"]
        bias = slope = 0.0
    n = len(options)
    return KernelModel(
        options,
        tuple(int(p) for p in config_ids(gp.X_train_)),
        tuple(float(a) for a in np.ravel(gp.alpha_)),
        tuple(float(v) for v in np.broadcast_to(np.asarray(length, dtype=np.float64), (n,))),
        float(amplitude),
        bias,
        slope,
        estimator.mean,
        estimator.sd,
    )


def fit_ensemble(
    configs: npt.NDArray[np.int64], y: npt.NDArray[np.float64], options: tuple[str, ...], seed: int = 0
) -> Model:
    """Score every family by cross-validation, refit the best seven on all samples and blend them.

    Fewer than 6 samples are too few to cross-validate the families: the polynomial family alone is fitted.
    """
    _load_native_libraries()
    with single_threaded():  # BLAS threads on matrices this small: 5-12 times the CPU (GP, networks), no faster
        return _fit_ensemble(np.asarray(configs, dtype=np.int64), np.asarray(y, dtype=np.float64), options, seed)


def _fit_ensemble(
    configs: npt.NDArray[np.int64], y: npt.NDArray[np.float64], options: tuple[str, ...], seed: int
) -> Model:
    log = bool(np.all(y > 0.0))
    x = bits(configs, len(options))
    z = np.log(y) if log else y
    if len(y) < 6:
        single = _to_model(_Poly(x, z, seed), options)
        return ExpModel(single) if log else single
    scores = _scores(x, y, log, seed)
    best = sorted(scores, key=lambda k: (scores[k], k))[:BLEND]
    if scores[best[0]] == 0.0:
        best = best[:1]
    weights = np.asarray([1.0 / scores[k] ** SHARPNESS if scores[k] > 0 else 1.0 for k in best])
    weights /= weights.sum()
    parts = tuple(_to_model(FAMILIES[k](x, z, seed), options) for k in best)
    blend: Model = parts[0] if len(parts) == 1 else SumModel(options, 0.0, tuple(float(w) for w in weights), parts)
    return ExpModel(blend) if log else blend
