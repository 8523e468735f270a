"""``arcus learn``, ``arcus pareto``, ``arcus predict`` and ``arcus models generate``.

Heavy imports (numpy, statsmodels, scikit-learn) happen inside the handlers so ``arcus --help`` stays fast.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from arcus.runtime.cli.argtypes import finite_float

if TYPE_CHECKING:
    from collections.abc import Callable
    from concurrent.futures import Future, ThreadPoolExecutor

    from arcus.runtime.domain.power import PolynomialModel
    from arcus.runtime.learning.oracle import ModelOracle, TableOracle
    from arcus.runtime.learning.predictor import Predictor
    from arcus.runtime.learning.runner import LearnResult

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the learning subcommands to the ``arcus`` parser."""
    learn = sub.add_parser(
        "learn",
        help="learn power and speed models from a hidden truth under a query budget",
        description="Measure at most BUDGET configurations of a hidden truth and learn a model of each target.",
    )
    truth = learn.add_mutually_exclusive_group(required=True)
    truth.add_argument("--power-model", metavar="REF", help="CP1 power model number (0-99) or a model file")
    truth.add_argument("--data", metavar="FILE.csv", help="a table of measured configurations (perf_datasets)")
    learn.add_argument(
        "--speed-model",
        metavar="REF",
        help="shipped speed model number (0-99) or a model file (default: the number of --power-model)",
    )
    learn.add_argument("--budget", type=int, required=True, help="most configurations to measure (at least 2)")
    learn.add_argument("--seed", type=int, default=0, help="seeds sampling, noise and the learner (default 0)")
    learn.add_argument(
        "--learner",
        help="shrunk, sparse, ensemble, lasso, stepwise, stepwise-flat or cart (default: shrunk, ensemble for --data)",
    )
    learn.add_argument(
        "--sampler",
        help="uniform, random, pairwise, designed or ioptimal (default: the learner's own; the default learner's "
        "is ioptimal from budget 50 to 99)",
    )
    learn.add_argument("--noise", type=finite_float, default=0.0, help="relative measurement noise sigma (default 0)")
    _outputs(learn, _learn, "write the learned models here (JSON bundle)", "print the result as one JSON object")

    pareto = sub.add_parser(
        "pareto",
        help="the exact Pareto front of learned (or true) power and speed models",
        description="Enumerate every configuration and keep the Pareto-optimal ones (CP1 config_list.json form).",
    )
    pareto.add_argument("model", nargs="?", help="a learned bundle from `arcus learn`")
    pareto.add_argument("--power-model", metavar="REF", help="instead of a bundle: a power model (number or file)")
    pareto.add_argument("--speed-model", metavar="REF", help="instead of a bundle: a speed model (number or file)")
    pareto.add_argument(
        "--objectives",
        choices=["energy-time", "power-speed"],
        default="energy-time",
        help="energy-time: minimise P/v and 1/v (the planner's, default); power-speed: min P, max v",
    )
    _outputs(pareto, _pareto, "write the front here", "print the front as one JSON object")

    predict = sub.add_parser(
        "predict",
        help="print a learned model's prediction for each configuration in a CSV",
        description="CONFIGS.csv has a header: a `config` column of ids, or one 0/1 column per option.",
    )
    predict.add_argument("model", help="a learned bundle, a model JSON file or a CP1 text model")
    predict.add_argument("configs", help="CSV of configurations")
    predict.add_argument("--target", help="which model of a bundle (default: every one, as CSV columns)")
    predict.add_argument("--json", action="store_true", help="print one JSON object per configuration (JSON lines)")
    predict.set_defaults(handler=_predict)

    models = sub.add_parser("models", help="synthetic ground-truth models")
    msub = models.add_subparsers(
        dest="models_command", required=True, parser_class=sub._parser_class, help="what to do with models"
    )  # exit 2 on usage errors
    generate = msub.add_parser(
        "generate",
        help="write seeded synthetic power (easy/medium/hard) and speed models",
        description="Write COUNT power and/or speed models in Arcus JSON, and index.json of classes.",
    )
    generate.add_argument("--count", type=int, default=100, help="how many of each (default 100)")
    generate.add_argument("--seed", type=int, default=1, help="generator seed (default 1)")
    generate.add_argument(
        "--kind", choices=["both", "power", "speed"], default="both", help="which models to write (default both)"
    )
    generate.add_argument("-o", "--output", metavar="DIR", required=True, help="folder to write into")
    generate.set_defaults(handler=_generate)


def _outputs(
    parser: argparse.ArgumentParser, handler: Callable[[argparse.Namespace], int], output: str, as_json: str
) -> None:
    """Give a subcommand its ``-o/--output FILE`` and ``--json`` options (helped by ``output`` and ``as_json``) and
    its handler."""
    parser.add_argument("-o", "--output", metavar="FILE", help=output)
    parser.add_argument("--json", action="store_true", help=as_json)
    parser.set_defaults(handler=handler)


def _speed_ref(ref: str) -> PolynomialModel:
    from arcus.runtime.domain.power import load_model
    from arcus.runtime.learning.generate import shipped_speed_model

    return shipped_speed_model(int(ref)) if ref.isdigit() else load_model(ref)


def _describe(name: str, model: Predictor) -> list[str]:
    from arcus.runtime.domain.power import PolynomialModel
    from arcus.runtime.learning.dense import KernelModel, NetworkModel
    from arcus.runtime.learning.predictor import CartModel, ExpModel, SumModel

    if isinstance(model, PolynomialModel):
        lines = [f"{name}: {len(model.terms)} terms, intercept {model.intercept:.4f}"]
        for t in model.terms:
            lines.append(f"  {t.coef:+10.4f}  {' * '.join(model.options[i] for i in t.indices)}")
        return lines
    if isinstance(model, CartModel):
        leaves = sum(1 for v in model.left if v == -1)
        used = ", ".join(model.options[i] for i in model.used())
        return [f"{name}: regression tree, {len(model.left)} nodes, {leaves} leaves, splits on {used or 'nothing'}"]
    if isinstance(model, ExpModel):
        inner = _describe(name, model.inner)
        return [f"{name}: exp of (fitted on the log scale)", *("  " + line for line in inner)]
    if isinstance(model, SumModel):
        if all(isinstance(p, CartModel) for p in model.parts):
            return [f"{name}: {len(model.parts)} trees, offset {model.offset:.4f}"]
        if all(isinstance(p, NetworkModel) for p in model.parts):
            return [f"{name}: average of {len(model.parts)} neural networks"]
        if all(w == 1.0 for w in model.weights):  # e.g. a line plus trees fitted to its residuals
            lines = [f"{name}: sum of {len(model.parts)}, offset {model.offset:.4f}"]
            for k, part in enumerate(model.parts, 1):
                lines.extend("  " + line for line in _describe(f"part {k}", part))
            return lines
        lines = [f"{name}: blend of {len(model.parts)}"]
        for w, part in zip(model.weights, model.parts, strict=True):
            lines.extend("  " + line for line in _describe(f"weight {w:.3f}", part))
        return lines
    if isinstance(model, KernelModel):
        shortest = sorted(range(len(model.options)), key=lambda i: model.length[i])[:5]
        relevant = ", ".join(model.options[i] for i in shortest)
        return [f"{name}: Gaussian process over {len(model.points)} points; most relevant options {relevant}"]
    if isinstance(model, NetworkModel):
        hidden = " x ".join(str(len(b)) for _, b in model.layers[:-1]) or "no"
        return [f"{name}: neural network, {hidden} hidden {model.activation} units"]
    return [f"{name}: {type(model).__name__}"]


def _judged_truth(power: PolynomialModel, speed: PolynomialModel) -> tuple[dict[str, Any], dict[str, Any], Any]:
    """The truth's values on every configuration, their ranks and its front, by target."""
    from arcus.runtime.learning.metrics import RankedTruth
    from arcus.runtime.learning.pareto import pareto_front
    from arcus.runtime.learning.space import space_values

    values = {"power": space_values(power), "speed": space_values(speed)}
    ranked = {name: RankedTruth(v) for name, v in values.items()}
    return values, ranked, pareto_front(power, speed, values=(values["power"], values["speed"]))


def _learn(args: argparse.Namespace) -> int:
    from concurrent.futures import ThreadPoolExecutor

    from arcus.runtime.learning.bundle import write_bundle
    from arcus.runtime.learning.learners import default_learner
    from arcus.runtime.learning.oracle import TableOracle
    from arcus.runtime.learning.predictor import predictor_to_json
    from arcus.runtime.learning.runner import learn
    from arcus.runtime.progress import stage

    shown = not getattr(args, "quiet", 0)  # -q: no progress lines either
    learner_name = args.learner or default_learner(table=bool(args.data))
    meta: dict[str, object] = {"learner": learner_name, "budget": args.budget, "seed": args.seed}
    oracle, meta["truth"], truths = _oracle(args)
    pool = truth_job = None
    if truths is not None and len(truths[0].options) <= 20:
        # The truth's side of the accuracy report (its values over the whole space, their ranks, its front) does
        # not depend on what is learned: a second thread computes it while the first learns. Its sorts and
        # array passes release the GIL, the learner's linear programs hold it.
        pool = ThreadPoolExecutor(2)
        truth_job = pool.submit(_judged_truth, *truths)
    with stage(f"arcus learn: measuring {oracle.remaining} configurations, fitting {learner_name}", enabled=shown):
        result = learn(oracle, learner_name, args.sampler, args.seed)
    meta.update({"sampler": result.sampler, "noise": args.noise, "queries": oracle.used})
    report: dict[str, Any] = {**meta, "models": {n: predictor_to_json(m) for n, m in result.models.items()}}
    text = [
        f"learned {', '.join(result.models)} with {result.learner} from {oracle.used} measurements "
        f"({result.sampler} sample, seed {args.seed})"
    ]
    for name, model in result.models.items():
        text.extend(_describe(name, model))
    if isinstance(oracle, TableOracle):
        _judge_table(oracle, result, report, text, shown=shown)
    else:
        assert truths is not None
        with stage("arcus learn: judging the models and their front", enabled=shown):
            parts = _judge_models(truths, result, args.seed, report, pool=pool, truth_job=truth_job)
        text.append("accuracy: " + "; ".join(parts))
    if args.output:
        write_bundle(args.output, result.models, meta)
        text.append(f"wrote {args.output}")
        report["output"] = args.output
    print(json.dumps(report, indent=2, default=float) if args.json else "\n".join(text))
    return 0


def _oracle(
    args: argparse.Namespace,
) -> tuple[ModelOracle | TableOracle, dict[str, Any], tuple[PolynomialModel, PolynomialModel] | None]:
    """What ``arcus learn`` measures: a table's rows or the true models, what to say of it, and the true models."""
    from arcus.runtime.domain.cp1 import power_model
    from arcus.runtime.errors import InputError
    from arcus.runtime.learning.oracle import ModelOracle, TableOracle, load_table

    if args.data:
        if args.speed_model:
            raise InputError("learn", "--speed-model", "a table has one measured target; drop --speed-model")
        table = load_table(args.data)
        return TableOracle(table, args.budget, args.noise, args.seed), {"data": args.data}, None
    power = power_model(args.power_model)
    speed_ref = args.speed_model or (args.power_model if args.power_model.isdigit() else None)
    if speed_ref is None:
        raise InputError("learn", "--speed-model", "give a speed model (a file, or a shipped number 0-99)")
    speed = _speed_ref(speed_ref)
    oracle = ModelOracle(power, speed, args.budget, args.noise, args.seed)
    return oracle, {"power_model": args.power_model, "speed_model": speed_ref}, (power, speed)


def _judge_table(
    oracle: TableOracle, result: LearnResult, report: dict[str, Any], text: list[str], *, shown: bool
) -> None:
    """A table's model judged on the rows it did not measure (MRE and rank correlation)."""
    import numpy as np

    from arcus.runtime.learning.metrics import mre, spearman
    from arcus.runtime.progress import stage

    rest = np.setdiff1d(oracle.table.configs, result.configs)
    model = result.models["perf"]
    if rest.size:
        truth = oracle.table.values[np.searchsorted(oracle.table.configs, rest)]
        with stage(f"arcus learn: predicting the {rest.size} unmeasured rows", enabled=shown):
            pred = model.predict(rest)
        error, rho = mre(truth, pred), spearman(truth, pred)
        report["accuracy"] = {"rows": int(rest.size), "mre": error, "spearman": rho}
        text.append(f"accuracy on the {rest.size} unmeasured rows: MRE {error:.2f} %, spearman {rho:.4f}")


def _judge_models(
    truths: tuple[PolynomialModel, PolynomialModel],
    result: LearnResult,
    seed: int,
    report: dict[str, Any],
    *,
    pool: ThreadPoolExecutor | None,
    truth_job: Future[tuple[dict[str, Any], dict[str, Any], Any]] | None,
) -> list[str]:
    """The learned power and speed models judged against the true ones, and their front; the report's parts."""
    import numpy as np

    from arcus.runtime.learning.metrics import Accuracy, front_quality, mape
    from arcus.runtime.learning.pareto import pareto_front
    from arcus.runtime.learning.space import space_values

    power, speed = truths
    parts = []
    by_name = {"power": power, "speed": speed}
    if truth_job is not None:
        assert pool is not None
        # Each learned model's value on the whole space once, for the accuracy and the front; the two
        # rankings (sorts of 2^20 values, which release the GIL) side by side.
        truth_values, ranked, true_front = truth_job.result()
        learned_values = {n: space_values(result.models[n]) for n in by_name}
        rhos = dict(zip(by_name, pool.map(lambda n: ranked[n].spearman(learned_values[n]), by_name), strict=True))
        pool.shutdown()
    for name, truth_model in by_name.items():
        if truth_job is not None:
            acc = Accuracy(rhos[name], mape(truth_values[name], learned_values[name]))
        else:
            from arcus.runtime.learning.metrics import evaluation_configs

            acc = Accuracy.of(truth_model, result.models[name], evaluation_configs(len(power.options), seed))
        parts.append(f"{name} spearman {acc.spearman:.4f} MAPE {acc.mape:.2f} %")
        report.setdefault("accuracy", {})[name] = {"spearman": acc.spearman, "mape": acc.mape}
    if truth_job is not None:
        exact = all(np.array_equal(learned_values[n], truth_values[n]) for n in by_name)
        # Models equal to their truths on every configuration (most at budget 100) have its front.
        front = (
            true_front
            if exact
            else pareto_front(
                result.models["power"],
                result.models["speed"],
                values=(learned_values["power"], learned_values["speed"]),
            )
        )
        quality = front_quality(power, speed, front, true_front)
    else:
        front = pareto_front(result.models["power"], result.models["speed"])
        quality = front_quality(power, speed, front)
    parts.append(f"front recall {quality.recall:.2f} ({quality.learned_size} learned, {quality.true_size} true)")
    report["front"] = {"recall": quality.recall, "learned": quality.learned_size, "true": quality.true_size}
    return parts


def _pareto(args: argparse.Namespace) -> int:
    import time

    from arcus.runtime.domain.cp1 import power_model
    from arcus.runtime.errors import InputError
    from arcus.runtime.learning.bundle import load_bundle
    from arcus.runtime.learning.pareto import front_records, pareto_front

    if args.model:
        if args.power_model or args.speed_model:
            raise InputError("pareto", "--power-model", "give a bundle or --power-model/--speed-model, not both")
        models = load_bundle(args.model)
        missing = {"power", "speed"} - set(models)
        if missing:
            raise InputError(args.model, "models", f"needs power and speed models; missing {sorted(missing)}")
        power, speed = models["power"], models["speed"]
    else:
        if not args.power_model:
            raise InputError("pareto", "model", "give a learned bundle, or --power-model and --speed-model")
        power = power_model(args.power_model)
        speed_ref = args.speed_model or (args.power_model if args.power_model.isdigit() else None)
        if speed_ref is None:
            raise InputError("pareto", "--speed-model", "give a speed model (a file, or a shipped number 0-99)")
        speed = _speed_ref(speed_ref)
    started = time.perf_counter()
    front = pareto_front(power, speed, args.objectives)
    elapsed = time.perf_counter() - started
    records = front_records(front)
    if args.json:
        body = {"objectives": args.objectives, "enumerated": front.enumerated, "fixed_off": list(front.fixed_off)}
        print(json.dumps({**body, "configurations": records}, indent=1))
    else:
        _print_front(args.objectives, front, records, elapsed)
    if args.output:
        out: dict[str, object] = {"configurations": records}
        if front.fixed_off:
            out["fixed_off"] = list(front.fixed_off)
        Path(args.output).write_text(json.dumps(out, indent=1) + "\n")
        if not args.json:
            print(f"wrote {args.output}")
    return 0


def _print_front(objectives: str, front: Any, records: list[dict[str, object]], elapsed: float) -> None:
    print(f"front on {objectives}: {front.configs.size} of {front.enumerated:,} configurations ({elapsed:.2f} s)")
    if front.fixed_off:
        print(f"options held off (unused by the models): {', '.join(front.fixed_off)}")
    print(f"{'id':>4} {'J/m':>10} {'s/m':>8} {'W':>9} {'m/s':>7}  options on")
    for rec, e, t in zip(records, front.energy_per_m.tolist(), front.time_per_m.tolist(), strict=True):
        on = [k for k, v in rec["options"].items() if v]  # type: ignore[attr-defined]
        print(
            f"{rec['config_id']:>4} {e:>10.3f} {t:>8.3f} {rec['power_load_w']:>9.3f} {rec['speed']:>7.4f}  "
            f"{' '.join(on) or '(none)'}"
        )


def _predict(args: argparse.Namespace) -> int:
    from arcus.runtime.learning.bundle import load_bundle, load_predictor
    from arcus.runtime.learning.predictor import predictor_options
    from arcus.runtime.learning.tables import read_configs

    text = Path(args.model).read_text() if Path(args.model).is_file() else ""
    if args.target is None and '"arcus-learned"' in text:
        models = dict(load_bundle(args.model))
    else:
        models = {args.target or "value": load_predictor(args.model, args.target)}
    options = predictor_options(next(iter(models.values())))
    configs = read_configs(args.configs, options)
    values = [m.predict(configs) for m in models.values()]
    if args.json:
        for i, config in enumerate(configs.tolist()):
            entry = {"config": int(config)} | {name: float(v[i]) for name, v in zip(models, values, strict=True)}
            sys.stdout.write(json.dumps(entry) + "\n")
        return 0
    if len(models) > 1:
        print(",".join(models))
    out = sys.stdout
    for row in zip(*(v.tolist() for v in values), strict=True):
        out.write(",".join(repr(float(x)) for x in row) + "\n")
    return 0


def _generate(args: argparse.Namespace) -> int:
    from arcus.runtime.learning.generate import write_models

    index = write_models(Path(args.output), args.count, args.seed, args.kind)
    counts = ", ".join(f"{len(v)} {k}" for k, v in index.items()) if args.kind != "speed" else "speed only"
    print(f"wrote {args.count} model(s) of kind {args.kind} to {args.output} ({counts})")
    return 0
