"""Loaders of the CP1 formats: map, power models, options, mission specs."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import pytest

from arcus.runtime.domain import cp1
from arcus.runtime.domain.envmap import load_map, parse_map
from arcus.runtime.domain.options import CP1_OPTIONS, DEFAULT_CONFIG, config_to_bits, option_names_on
from arcus.runtime.domain.power import PolynomialModel, load_model, parse_cp1_model
from arcus.runtime.domain.spec import load_spec, parse_spec
from arcus.runtime.errors import InputError


class TestMap:
    def test_cp1_map_has_its_graph(self, cp1_reference: Path) -> None:
        """CP1's map loads as 12 waypoints, 12 undirected edges of 171 m in all, and four stations."""
        env = load_map(cp1_reference / "maps" / "cp1_map.json")
        assert len(env.waypoints) == 12
        assert len(env.edges) == 12
        assert sum(env.edges.values()) == pytest.approx(170.88, abs=0.01)
        assert set(env.stations) == {"l3", "l6", "l10", "l9"}

    def test_shipped_map_is_the_reference_map(self, cp1_reference: Path) -> None:
        """The map shipped in the package is CP1's, unchanged."""
        shipped = (cp1.data_dir() / "cp1_map.json").read_bytes()
        assert shipped == (cp1_reference / "maps" / "cp1_map.json").read_bytes()

    def test_edge_lengths_are_euclidean(self) -> None:
        """An edge's length is the Euclidean distance between its waypoints."""
        env = cp1.default_map()
        a, b = env.waypoints["l1"], env.waypoints["l2"]
        assert env.length("l1", "l2") == pytest.approx(math.hypot(a.x - b.x, a.y - b.y))
        assert env.length("l2", "l1") == env.length("l1", "l2")

    def test_shortest_path_through_targets(self) -> None:
        """The route through targets is the shortest path of each leg, in order."""
        env = cp1.default_map()
        legs = env.path_through("l1", ["l2", "l4"])
        assert legs == [["l1", "l2"], ["l2", "l3", "l4"]]

    def test_blocked_edge_reroutes(self) -> None:
        """Removing an edge makes the shortest path go around it."""
        env = cp1.default_map().without_edges([("l3", "l4")])
        path = env.shortest_path("l3", "l4")
        assert path is not None
        assert ("l3", "l4") not in itertools.pairwise(path)

    def test_unknown_neighbour_is_named(self) -> None:
        """A connected-to naming an unknown waypoint is refused, naming the field."""
        data = {"map": [{"node-id": "a", "coords": {"x": 0, "y": 0}, "connected-to": ["zz"]}]}
        with pytest.raises(InputError, match=r"map\[0\]\.connected-to: unknown waypoint 'zz'"):
            parse_map(data, "m.json")

    def test_bad_json_names_the_line(self, tmp_path: Path) -> None:
        """A map file that is not JSON is refused with the file and the line."""
        path = tmp_path / "bad.json"
        path.write_text('{"map": [\n  {"node-id": }\n]}')
        with pytest.raises(InputError, match=r"bad\.json: line 2"):
            load_map(path)


class TestOptions:
    def test_option_names_match_conf_json(self, cp1_reference: Path) -> None:
        """The option names, in bit order, are CP1's conf.json keys in order."""
        conf = json.loads((cp1_reference / "config" / "conf.json").read_text())
        assert tuple(conf) == CP1_OPTIONS

    def test_default_configuration(self) -> None:
        """The default configuration has o0-o9 off and o10-o19 on."""
        bits = config_to_bits(DEFAULT_CONFIG)
        assert bits == (False,) * 10 + (True,) * 10
        assert option_names_on(DEFAULT_CONFIG)[0] == "sound"


class TestPowerModels:
    def test_all_cp1_models_parse(self, cp1_reference: Path) -> None:
        """Every CP1 power model parses, with all-on at about 100 W (as the data's README says)."""
        all_on = (1 << 20) - 1
        for n in range(100):
            model = load_model(cp1_reference / "power_models" / f"model{n}")
            assert 99.7 <= model.value(all_on) <= 100.3, n
            assert len(model.terms) == 20 + n + 1

    def test_model0_default_configuration(self) -> None:
        """Model 0 in the default configuration sums the o10-o19 terms and its o15*o6 pair is off."""
        model = cp1.power_model(0)
        expected = 7.96 + 2.65 + 0.88 + 7.08 + 1.77 + 0.00 + 3.54 + 7.08 + 7.96 + 2.65
        assert model.value(DEFAULT_CONFIG) == pytest.approx(expected)

    def test_vectorised_prediction_equals_scalar(self) -> None:
        """predict over an array gives the same values as value() one by one."""
        model = cp1.power_model(42)
        ids = [0, 1, DEFAULT_CONFIG, (1 << 20) - 1, 123456]
        assert list(model.predict(ids)) == pytest.approx([model.value(i) for i in ids])

    def test_json_round_trip(self) -> None:
        """A model written in Arcus JSON reads back equal."""
        model = cp1.power_model(7)
        assert PolynomialModel.from_json(model.to_json()) == model

    def test_cp1_text_error_names_the_column(self) -> None:
        """A term that does not parse is named by its column."""
        with pytest.raises(InputError, match="column 12: unknown option 'x3'"):
            parse_cp1_model("1.0 * o1 + 2.0 * x3", "m")

    def test_json_unknown_option_and_non_finite(self) -> None:
        """A term with an unknown option, or a non-finite coefficient, is refused naming the field."""
        base = {"options": ["a", "b"], "intercept": 0.0}
        with pytest.raises(InputError, match=r"terms\[0\]\.options: unknown option 'c'"):
            PolynomialModel.from_json({**base, "terms": [{"options": ["c"], "coef": 1.0}]})
        with pytest.raises(InputError, match=r"terms\[0\]\.coef"):
            PolynomialModel.from_json({**base, "terms": [{"options": ["a"], "coef": float("inf")}]})


class TestSpecs:
    def test_both_forms_read(self, cp1_reference: Path) -> None:
        """A /ready response and a RoboTest spec both read, with perturbations kept."""
        ready = load_spec(cp1_reference / "test_specs" / "test-ready.json")
        assert ready.start == "l1"
        assert ready.targets == ("l2", "l4", "l2", "l5", "l8")
        robotest = load_spec(cp1_reference / "test_specs" / "c_M71_B100_1T_EasyP.json")
        assert (robotest.level, robotest.power_model, robotest.start) == ("c", 71, "l6")
        assert robotest.perturbation["nPerturbations"] == 4

    def test_round_trip(self) -> None:
        """A spec written with to_json reads back equal."""
        spec = cp1.default_spec()
        assert parse_spec(spec.to_json()) == spec

    @pytest.mark.parametrize(
        ("start", "targets", "message"),
        [
            ("l99", ["l2"], "start-loc: unknown waypoint 'l99'"),
            ("l1", [], "target-locs: the target list is empty"),
            ("l1", ["l1", "l2"], r"target-locs\[0\]: equals the start"),
            ("l1", ["l2", "l2"], r"target-locs\[1\]: repeats the previous target"),
            ("l1", ["l2", "q"], r"target-locs\[1\]: unknown waypoint 'q'"),
        ],
    )
    def test_cp1_checks(self, start: str, targets: list[str], message: str) -> None:
        """CP1's own checks refuse the spec, naming the field."""
        spec = parse_spec({"start-loc": start, "target-locs": targets}, "s.json")
        with pytest.raises(InputError, match=message):
            spec.check_against(cp1.default_map(), "s.json")

    def test_unknown_level(self) -> None:
        """A level other than a-d is refused."""
        with pytest.raises(InputError, match="level: unknown level 'z'"):
            parse_spec({"start-loc": "l1", "target-locs": ["l2"], "level": "z"})
